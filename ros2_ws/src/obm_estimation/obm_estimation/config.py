"""Estimator configuration: the scenario's ``estimator:`` block (OBM_SPEC §10, Table 7.3).

Keys (defaults = Table 7.3 of the monograph unless marked):

=============== ======= =========================================================================
key             default meaning
=============== ======= =========================================================================
t_fft           11.2    FFT window length T_FFT [s]
dt_fft          22.4    model rebuild period Δt_FFT [s]
n_modes         5       number of dominant modes n
n_hinf          10      number N of H∞ filters (bank size N + 1 with the Kalman filter)
detect_pfa      0.05    (not in the monograph) probability that a window of pure gyro noise (base
                        at rest) is taken as having a dominant mode; sets the FFT detection
                        threshold (see :mod:`obm_estimation.fft_model`)
comp_fade_s     0.0     (not in the monograph) when the drift compensation first switches on, fade
                        the subtracted moving mean in linearly over this time [s] instead of at
                        once (0 = the spec's switch, which steps q̂b by the start-up drift;
                        a few seconds are advisable in closed loop)
=============== ======= =========================================================================

The sampling period Δt is not a key: it is the gyro rate given to :func:`make_estimator`.
The block may also carry ``method: proposed`` (this method, the default) or ``method: resonant``
(:mod:`obm_estimation.resonant`, whose own keys are in :class:`~obm_estimation.resonant.ResonantConfig`);
``make_estimator`` strips ``method`` before building this config. :func:`finite_positive` and
:func:`check_keys` are the validation rules both configurations share.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from numbers import Integral, Real


def finite_positive(key: str, v) -> float:
    """``v`` as a float when it is a finite real number > 0 (not a bool); else ValueError naming estimator.<key>."""
    if isinstance(v, bool) or not isinstance(v, Real) or not (0.0 < float(v) < float("inf")):
        raise ValueError(f"estimator.{key} must be a finite number > 0 (got {v!r})")
    return float(v)


def check_keys(cfg, cls, method: str | None = None) -> None:
    """ValueError naming the first key of ``cfg`` that is not a field of dataclass ``cls``, and the allowed keys
    (``method``: the estimator method the keys belong to, named in the message)."""
    allowed = [f.name for f in fields(cls)]
    where = "" if method is None else f" for method {method!r}"
    for k in cfg:
        if k not in allowed:
            raise ValueError(f"estimator: unknown key {k!r}{where}; allowed keys: {', '.join(allowed)}")


@dataclass(frozen=True)
class EstimatorConfig:
    """Validated estimator parameters (see module docstring for units and meaning)."""

    t_fft: float = 11.2
    dt_fft: float = 22.4
    n_modes: int = 5
    n_hinf: int = 10
    detect_pfa: float = 0.05
    comp_fade_s: float = 0.0

    def __post_init__(self):
        for k in ("t_fft", "dt_fft", "detect_pfa"):
            object.__setattr__(self, k, finite_positive(k, getattr(self, k)))
        v = self.comp_fade_s
        if isinstance(v, bool) or not isinstance(v, Real) or not (0.0 <= float(v) < float("inf")):
            raise ValueError(f"estimator.comp_fade_s must be a finite number >= 0 (got {v!r})")
        object.__setattr__(self, "comp_fade_s", float(v))
        for k in ("n_modes", "n_hinf"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, Integral) or v < 1:
                raise ValueError(f"estimator.{k} must be an integer >= 1 (got {v!r})")
            object.__setattr__(self, k, int(v))
        if not self.detect_pfa < 1.0:
            raise ValueError(f"estimator.detect_pfa must be in (0, 1) (got {self.detect_pfa!r})")
        if self.n_hinf + 1 > 62:
            raise ValueError("estimator.n_hinf must be <= 61 (selection bitmask)")

    @classmethod
    def from_dict(cls, cfg: dict | None) -> "EstimatorConfig":
        """Build from a mapping; unknown keys raise ValueError naming the key and the allowed keys."""
        cfg = {} if cfg is None else cfg
        if not isinstance(cfg, dict):
            raise ValueError(f"estimator block must be a mapping (got {type(cfg).__name__})")
        check_keys(cfg, cls)
        return cls(**cfg)

    def samples(self, dt: float) -> tuple[int, int]:
        """(N_w, M): window length round(T_FFT/Δt) and rebuild period round(Δt_FFT/Δt) in samples."""
        if not (dt > 0.0):
            raise ValueError(f"sampling period dt must be > 0 (got {dt!r})")
        Nw, M = int(round(self.t_fft / dt)), int(round(self.dt_fft / dt))
        if Nw < 2 * self.n_modes + 1:
            raise ValueError(f"estimator.t_fft = {self.t_fft} s gives {Nw} samples at dt = {dt} s; "
                             f"{2 * self.n_modes + 1} are needed for n_modes = {self.n_modes}")
        return Nw, max(M, 1)
