"""Configuration of ``method: resonant``: the scenario's ``estimator:`` block (keys in :class:`ResonantConfig`).

The resonator grid (:meth:`ResonantConfig.grid`) and the bank members (:meth:`ResonantConfig.members`)
follow from the keys by rules, not fits. Validation rules shared with the proposed method's
configuration: :func:`obm_estimation.config.finite_positive`, :func:`~obm_estimation.config.check_keys`.
"""
from __future__ import annotations

from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np

from ..config import check_keys, finite_positive


@dataclass(frozen=True)
class ResonantConfig:
    """Parameters of ``method: resonant`` (the scenario's estimator block; defaults are rules, not fits).

    ======================= ============ ======================================================
    key                     default      meaning
    ======================= ============ ======================================================
    omega_lo, omega_hi      1.0, 15.0    band of the resonator grid [rad/s] (ω_hi clipped to
                                         0.45 π/Δt); the default covers the rig's sea
                                         (Bretschneider 0.63–1.26 rad/s × G_w 1.5–3 × m 1–2)
    n_res                   16           number K of resonators (log-spaced)
    zeta                    0            damping ratio of each resonator; 0 = rule
                                         ζ = (r − 1)/2, r = (ω_hi/ω_lo)^{1/(K−1)} (half-power
                                         bands of neighbours touch)
    t_psd                   [6.4, 12.8]  periodogram windows [s] of the bank members
    t_avg                   [1.0, 4.0]   periodogram-average time constants [s] of the members
                                         (bank = every t_psd × t_avg pair)
    t_update                1.0          model update period [s]
    t_lik                   5.0          time constant of the members' running log-likelihood [s]
    bias_bw_ratio           0.05         gyro-bias tracking bandwidth ω_b / ω_lo [-]
    t_first                 3.0          first model fit after this time [s]
    ======================= ============ ======================================================
    """

    method: str = "resonant"
    omega_lo: float = 1.0
    omega_hi: float = 15.0
    n_res: int = 16
    zeta: float = 0.0
    t_psd: tuple = (6.4, 12.8)
    t_avg: tuple = (1.0, 4.0)
    t_update: float = 1.0
    t_lik: float = 5.0
    bias_bw_ratio: float = 0.05
    t_first: float = 3.0

    def __post_init__(self):
        if self.method != "resonant":
            raise ValueError(f"estimator.method must be 'resonant' for ResonantConfig (got {self.method!r})")
        for k in ("omega_lo", "omega_hi", "t_update", "t_lik", "bias_bw_ratio", "t_first"):
            object.__setattr__(self, k, finite_positive(k, getattr(self, k)))
        for k in ("t_psd", "t_avg"):
            v = getattr(self, k)
            vs = (v,) if isinstance(v, Real) and not isinstance(v, bool) else v
            if not isinstance(vs, (list, tuple)) or not vs or len(vs) > 4 or any(
                    isinstance(e, bool) or not isinstance(e, Real) or not (0.0 < float(e) < float("inf")) for e in vs):
                raise ValueError(f"estimator.{k} must be a number > 0 or a list of 1–4 numbers > 0 (got {v!r})")
            object.__setattr__(self, k, tuple(float(e) for e in vs))
        v = self.zeta
        if isinstance(v, bool) or not isinstance(v, Real) or not (0.0 <= float(v) < 1.0):
            raise ValueError(f"estimator.zeta must be a number in [0, 1) (0 = rule) (got {v!r})")
        object.__setattr__(self, "zeta", float(v))
        v = self.n_res
        if isinstance(v, bool) or not isinstance(v, Integral) or not (2 <= v <= 64):
            raise ValueError(f"estimator.n_res must be an integer in 2…64 (got {v!r})")
        object.__setattr__(self, "n_res", int(v))
        if not self.omega_hi > self.omega_lo:
            raise ValueError(f"estimator.omega_hi must be > omega_lo (got {self.omega_hi} <= {self.omega_lo})")

    @classmethod
    def from_dict(cls, cfg: dict | None) -> "ResonantConfig":
        """Build from a mapping; unknown keys raise ValueError naming the key and the allowed keys."""
        cfg = {} if cfg is None else dict(cfg)
        check_keys(cfg, cls, "resonant")
        return cls(**cfg)

    def grid(self, dt: float) -> tuple[np.ndarray, float]:
        """Resonator frequencies ω_i [rad/s] (K,) and damping ratio ζ at gyro period dt [s]."""
        hi = min(self.omega_hi, 0.45 * np.pi / dt)
        if not hi > self.omega_lo:
            raise ValueError(f"estimator.omega_lo = {self.omega_lo} rad/s is above 0.45 π/Δt = {hi:.3g} rad/s")
        w = np.geomspace(self.omega_lo, hi, self.n_res)
        r = (hi / self.omega_lo) ** (1.0 / (self.n_res - 1))
        zeta = self.zeta if self.zeta > 0.0 else 0.5 * (r - 1.0)
        return w, float(min(zeta, 0.9))

    def members(self) -> list[tuple[float, float]]:
        """(t_psd, t_avg) of each bank member."""
        return [(a, b) for a in self.t_psd for b in self.t_avg]
