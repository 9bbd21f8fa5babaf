"""Configuration of ``method: gravity_aided`` (the scenario's ``estimator:`` block; keys in
:class:`GravityAidedConfig`). Validation rules shared with the other methods:
:func:`obm_estimation.config.finite_positive`, :func:`~obm_estimation.config.check_keys`."""
from __future__ import annotations

from dataclasses import dataclass

from ..config import check_keys, finite_positive

PAYLOAD_MODES = ("estimate", "consider", "fixed")
BASE_MODELS = ("band", "jerk", "roll")
FRICTION_MODELS = ("none", "coulomb")
#: the most roll-moment bands (``omega_f`` a list: one EKF each)
MAX_ROLL_BANDS = 8
#: bounds of the tracked band centre ω̂_c [rad/s] (``omega_track_s`` > 0)
OMEGA_TRACK_MIN, OMEGA_TRACK_MAX = 1.0, 8.0
#: the largest change of ω̂_c per update (a factor; updates once per second)
OMEGA_TRACK_STEP = 1.2


@dataclass(frozen=True)
class GravityAidedConfig:
    """Parameters of ``method: gravity_aided`` (docs/estimation.md, section gravity-aided).

    ================= ========= ===============================================================
    key               default   meaning
    ================= ========= ===============================================================
    sigma_tau1        2e-6      torque the model does not know, joint 1, as white noise:
                                √S_τ1 [N m √s] (friction / torque-constant error go here)
    sigma_tau2        2e-7      the same for joint 2 [N m √s]
    base_model        band      ``band``: band-limited base acceleration (ω_c, ζ_c, σ_q̈b);
                                ``jerk``: white jerk of intensity sigma_jerk²
    omega_c           3.0       band model: corner frequency of q̈b [rad/s]
    zeta_c            0.15      band model: damping ratio (0.15: a narrow band around ω_c)
    omega_track_s     5.0       band model: ω_c tracked online, ω̂_c² = E[q̂̇b²] / E[(q̂b − E q̂b)²]
                                (exponential windows of this time constant [s] on the filter's own
                                q̂b, q̂̇b; updated once per second from t = this, clipped to
                                [OMEGA_TRACK_MIN, OMEGA_TRACK_MAX], at most ×/÷ OMEGA_TRACK_STEP
                                per update); 0 = ω_c fixed
    sigma_ddqb        0.7       band model: stationary σ of q̈b [rad/s²]
    sigma_jerk        1.0       jerk model: white jerk √S_j [rad/s³ √s]
    omega_0, zeta_0   2.236, 0.11  roll model: the hull's roll frequency [rad/s], damping ratio
    omega_f, zeta_f   3.0, 0.7  roll model: the roll moment's band [rad/s], damping ratio;
                                ``omega_f`` a list (at most 8): one EKF per band, combined by
                                likelihood (the wave's encounter frequency unknown, [GA-SHIP])
    sigma_f           1.0       roll model: stationary σ of the roll moment [rad/s²]
    sigma_f_track_s   0.0       roll model: σ_f from the gyro's variance ([GA-SEA]): once per
                                second from t = this, σ̂_f² = (E[y²] − σ_g²) / g, E over an
                                exponential window of this time constant [s], g the stationary
                                E[q̇b²] per unit σ_f² of the highest-weight band's linear model
                                (the sea's intensity unknown; ``sigma_f`` is the start); 0 = fixed
    cubic             0.0       roll model: the hull's cubic stiffness c [1/(rad² s²)],
                                q̈b = −ω_0² qb − c qb³ − 2 ζ_0 ω_0 q̇b + f ([7.29]: ships A 0,
                                B 200, C −30; the ship's righting curve, [GA-SHIP])
    bank_sigma_jerk   100.0     a second EKF with a white-jerk base model of this √S_j
                                [rad/s³ √s], combined by likelihood; 0 = one EKF
    payload           estimate  ``estimate`` (Δm2 a state), ``consider`` (Δm2 carried as
                                uncertainty, Schmidt–Kalman, not estimated), ``fixed`` (nominal)
    sigma_m2          6e-3      prior σ of Δm2 [kg] (widths 0…10 mm span ±1.05e-2 kg)
    sigma_m2_rate     1e-6      payload random walk [kg/√s] (the payload does not change in a run;
                                1e-7 lets the band member diverge on an A1 position_global run)
    m2_bias           0.0       the model's payload mass error [kg] (studies: a wrong payload)
    gyro_sigma        0.0       gyro noise σ per sample [rad/s]; 0 = the scenario's gyro σ
    noise_inflation   2.0       the filter's measurement σ (encoders res/√12, gyro σ) × this:
                                the quantisation error is not white (correlated over many
                                samples when the arm moves slowly), 1 = the white-noise model
    sigma_qb0         0.2       prior σ of the initial base angle [rad]
    friction          none      ``coulomb``: the joints' Coulomb friction levels F1, F2 as
                                states (torque −F_i tanh(q̇_i / friction_v)); ``none``
    sigma_friction0   2e-3      friction prior σ [N m] (both joints)
    sigma_friction_rate 1e-5    friction random walk [N m/√s]
    friction_v        0.01      smoothing velocity of the sign [rad/s]
    guard_nis         10.0      consistency guard: when the mean NIS over ``guard_window_s``
                                (the smallest over the bank's members) exceeds this many
                                times a consistent filter's (3 /
                                noise_inflation², 0.75 by default), the output is the gyro-only
                                method's estimate (``resonant`` with its defaults, run beside
                                the EKF) until the mean has stayed below 1.5×
                                the consistent one for ``guard_recover_s`` (doubled after every
                                further trip; guard.py); 0 = off
    guard_window_s    0.2       time constant of the guard's exponential NIS mean [s]
    guard_recover_s   1.0       how long the NIS mean must stay low to return to the arm after
                                the first trip [s]
    output_tau_s      0.0       the delivered q̂b through a first-order low pass of this time
                                constant [s] ([GA-LP]; q̂̇b, q̂̈b, σ_qb are the filter's own);
                                0 = the EKF's q̂b as it is. 0.02 helps position_global at sea
                                (ē −8…−13 %) and costs attitude_global +5…+42 % (the lag;
                                docs/estimation.md, "Output low pass")
    ================= ========= ===============================================================
    """

    method: str = "gravity_aided"
    sigma_tau1: float = 2e-6
    sigma_tau2: float = 2e-7
    base_model: str = "band"
    omega_c: float = 3.0
    zeta_c: float = 0.15
    omega_track_s: float = 5.0
    sigma_ddqb: float = 0.7
    sigma_jerk: float = 1.0
    omega_0: float = 2.236
    zeta_0: float = 0.11
    omega_f: float | tuple = 3.0
    zeta_f: float = 0.7
    sigma_f: float = 1.0
    sigma_f_track_s: float = 0.0
    cubic: float = 0.0
    bank_sigma_jerk: float = 100.0
    payload: str = "estimate"
    sigma_m2: float = 6e-3
    sigma_m2_rate: float = 1e-6
    m2_bias: float = 0.0
    gyro_sigma: float = 0.0
    noise_inflation: float = 2.0
    sigma_qb0: float = 0.2
    friction: str = "none"
    sigma_friction0: float = 2e-3
    sigma_friction_rate: float = 1e-5
    friction_v: float = 0.01
    guard_nis: float = 10.0
    guard_window_s: float = 0.2
    guard_recover_s: float = 1.0
    output_tau_s: float = 0.0

    def __post_init__(self):
        if self.method != "gravity_aided":
            raise ValueError(f"estimator.method must be 'gravity_aided' for GravityAidedConfig (got {self.method!r})")
        for k in ("sigma_tau1", "sigma_tau2", "sigma_jerk", "sigma_m2", "sigma_m2_rate", "sigma_qb0", "omega_c",
                  "zeta_c", "sigma_ddqb", "omega_0", "zeta_0", "zeta_f", "sigma_f",
                  "noise_inflation", "sigma_friction0", "sigma_friction_rate", "friction_v", "guard_window_s",
                  "guard_recover_s"):
            object.__setattr__(self, k, finite_positive(k, getattr(self, k)))
        v = self.omega_f
        ws = list(v) if isinstance(v, (list, tuple)) else [v]
        if not 1 <= len(ws) <= MAX_ROLL_BANDS:
            raise ValueError(f"estimator.omega_f must be a number or a list of 1 to {MAX_ROLL_BANDS} (got {v!r})")
        object.__setattr__(self, "omega_f", tuple(finite_positive("omega_f", w) for w in ws))
        v = self.omega_track_s
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0.0 <= v < float("inf")):
            raise ValueError(f"estimator.omega_track_s must be a finite number >= 0 (got {v!r})")
        object.__setattr__(self, "omega_track_s", float(v))
        for k in ("m2_bias", "gyro_sigma", "cubic"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v or abs(v) == float("inf"):
                raise ValueError(f"estimator.{k} must be a finite number (got {v!r})")
            object.__setattr__(self, k, float(v))
        v = self.bank_sigma_jerk
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0.0 <= v < float("inf")):
            raise ValueError(f"estimator.bank_sigma_jerk must be a finite number >= 0 (got {v!r})")
        object.__setattr__(self, "bank_sigma_jerk", float(v))
        v = self.sigma_f_track_s
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0.0 <= v < float("inf")):
            raise ValueError(f"estimator.sigma_f_track_s must be a finite number >= 0 (got {v!r})")
        object.__setattr__(self, "sigma_f_track_s", float(v))
        v = self.output_tau_s
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0.0 <= v < float("inf")):
            raise ValueError(f"estimator.output_tau_s must be a finite number >= 0 (got {v!r})")
        object.__setattr__(self, "output_tau_s", float(v))
        v = self.guard_nis
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0.0 <= v < float("inf")):
            raise ValueError(f"estimator.guard_nis must be a finite number >= 0 (got {v!r})")
        object.__setattr__(self, "guard_nis", float(v))
        if self.gyro_sigma < 0.0:
            raise ValueError(f"estimator.gyro_sigma must be >= 0 (got {self.gyro_sigma})")
        if self.base_model not in BASE_MODELS:
            raise ValueError(f"estimator.base_model must be one of {', '.join(BASE_MODELS)} (got {self.base_model!r})")
        if self.cubic and self.base_model != "roll":
            raise ValueError(f"estimator.cubic is the roll model's hull term (base_model: roll; got {self.base_model!r})")
        if self.friction not in FRICTION_MODELS:
            raise ValueError(f"estimator.friction must be one of {', '.join(FRICTION_MODELS)} (got {self.friction!r})")
        if self.payload not in PAYLOAD_MODES:
            raise ValueError(f"estimator.payload must be one of {', '.join(PAYLOAD_MODES)} (got {self.payload!r})")

    @classmethod
    def from_dict(cls, cfg: dict | None) -> "GravityAidedConfig":
        """Build from a mapping; unknown keys raise ValueError naming the key and the allowed keys."""
        cfg = {} if cfg is None else dict(cfg)
        check_keys(cfg, cls, "gravity_aided")
        return cls(**cfg)
