"""Sliding-mode control with rotating sliding surface and variable-gain integral (OBM_SPEC §9, chapter 6).

Per joint j (x ↔ joint 1, z ↔ joint 2), with the law's error sign e = q − r:

    s = ė + a(e) e + b(e) ∫e dt                                                  [6.3]–[6.4]
    a(e) = a_min + (a_max − a_min)/cosh(e/σa),  b(e) = b_min + (b_max − b_min)/cosh(e/σb)  [6.5]–[6.16]
    a′(e) = −(a_max − a_min) sinh(e/σa)/(σa cosh²(e/σa)),  b′(e) likewise
    v = −f − [a ė + a′(e) e ė + b e + b′(e) ė ∫e]                                 [6.19]
    γ = v − k sgn(s),   τ = M_n(q) γ                                               [6.17]

with f = −M_n⁻¹(C_n q̇ + D q̇ + G_n(q, qb)) built from the nominal model and the *measured* base angle in
every problem (§9 Note), so τ = C_n q̇ + D q̇ + G_n(q, qb) + M_n (γ + f) needs no matrix inverse.
On the nominal plant q̈ = f + γ, hence ṡ = −k sgn(s) − r̈: the reference acceleration is part of the
disturbance the switching gain dominates, k > |d − r̈| [6.21]–[6.22].

Discrete implementation (one sample of period Ts, encoder measurements only): ė is the backward
difference of e, ∫e the rectangular sum including the current sample (as the PID law), q̇ the
backward difference of the encoder angles (the Observation). The optional boundary layer replaces
sgn(s) by sat(s/φ) (``boundary_layer`` φ > 0; 0 = off, the law as printed).

SMC-I is the constant-gain case (a_min = a_max, b_min = b_max); it has its own kernel without the
gain functions, and for the comparison uses the maximal gains of a parameter set as constants.

Parameter sets are data: ``config/controllers/SMC-RSSI-<set>.yaml`` (sets ``nominal``, ``robust``
[Table 6.2] and ``example`` [Table 6.1]).

The discrete-time laws SMC-RSSI-implicit[-robust|-example] (:class:`ImplicitSmcLaw`, docs/smc.md
[D1]–[D11]) run the same surface and sets at any sampling period (the rig's 10 ms included): a ZOH
observer of (e, ė, d) from the encoder error, the implicit sign σ = proj_[−1,1](s/(μ k Ts)) (backward Euler
of ṡ ∈ −k Sgn s), and the control that puts the predicted s_{k+1} = s_k − k Ts σ with the gains at e_{k+1}
(Newton), the estimated disturbance cancelled.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numba as nb
import numpy as np
import yaml

from obm_plant.actuators import torque_limits
from obm_plant.dynamics import k_coriolis, k_gravity, k_mass
from obm_plant.paths import config_dir
from obm_plant.params import RigParams
from obm_plant.schema import SMC_PARAMETER_SETS

from .base import CompiledLaw, LawError, Observation, law_options, register_law

SET_NAMES = SMC_PARAMETER_SETS
#: law name -> the parameter set it runs (the names are the scenario schema's, obm_plant.schema.SMC_NAMES)
SMC_NAMES = {"SMC-RSSI": "nominal", "SMC-RSSI-robust": "robust", "SMC-RSSI-example": "example", "SMC-I": "nominal",
             "SMC-RSSI-implicit": "nominal", "SMC-RSSI-implicit-robust": "robust",
             "SMC-RSSI-implicit-example": "example"}
#: the discrete-time (implicit) laws among them (:class:`ImplicitSmcLaw`, docs/smc.md [D1]–[D9])
IMPLICIT_NAMES = ("SMC-RSSI-implicit", "SMC-RSSI-implicit-robust", "SMC-RSSI-implicit-example")
#: the observer bandwidth [rad/s] of the registered implicit laws: OBSERVER_BANDWIDTH at 0.18° encoders, growing
#: as (0.18°/resolution)^(1/3) (the Kalman scaling of a triple integrator with quantisation noise) up to
#: OBSERVER_BANDWIDTH_MAX (:func:`observer_bandwidth_for`; docs/smc.md, chosen by measurement)
OBSERVER_BANDWIDTH = 40.0
OBSERVER_BANDWIDTH_MAX = 150.0
#: μ of [D6] of the registered implicit laws (inside |s| ≤ μ k Ts the surface contracts by 1 − 1/μ per sample):
#: LAYER_MIN at 0.0018° encoders, growing as (resolution/0.0018°)^0.3 up to LAYER_MAX (:func:`layer_for`)
LAYER_MIN, LAYER_MAX = 2.0, 8.0
#: Newton iterations of the rotating surface's scalar equation [D7] (0: gains frozen at the prediction)
NEWTON_ITERATIONS = 3
#: ``reaching`` of :class:`ImplicitSmcLaw`: the implicit sign [D6] (the registered laws) or Gao's reaching law [D10]
REACHING = ("implicit", "gao")
JOINT_KEYS = ("a_min", "a_max", "sigma_a", "b_min", "b_max", "sigma_b", "k")
FILE_FORMAT = "obm-smc-parameters"


# ---------------------------------------------------------------- gains [6.5]–[6.16] (array functions)
def gain(e, lo: float, hi: float, sigma: float | None):
    """lo + (hi − lo)/cosh(e/σ) [6.5]; the constant ``hi`` where lo == hi (σ unused)."""
    e = np.asarray(e, dtype=float)
    if hi == lo:
        return np.full_like(e, hi)
    return lo + (hi - lo) / np.cosh(np.clip(e / sigma, -700.0, 700.0))


def dgain(e, lo: float, hi: float, sigma: float | None):
    """d/de of :func:`gain`: −(hi − lo) sinh(e/σ)/(σ cosh²(e/σ))."""
    e = np.asarray(e, dtype=float)
    if hi == lo:
        return np.zeros_like(e)
    x = np.clip(e / sigma, -700.0, 700.0)
    return -(hi - lo) * np.tanh(x) / (sigma * np.cosh(x))


@dataclass(frozen=True)
class JointGains:
    """Gains of one joint: a(e), b(e) [6.5]–[6.16] and the switching gain k [rad/s²]."""

    a_min: float
    a_max: float
    sigma_a: float | None
    b_min: float
    b_max: float
    sigma_b: float | None
    k: float

    def a(self, e):
        return gain(e, self.a_min, self.a_max, self.sigma_a)

    def b(self, e):
        return gain(e, self.b_min, self.b_max, self.sigma_b)

    def da(self, e):
        return dgain(e, self.a_min, self.a_max, self.sigma_a)

    def db(self, e):
        return dgain(e, self.b_min, self.b_max, self.sigma_b)

    def row(self) -> list[float]:
        """[a_min, a_max, σa, b_min, b_max, σb, k] for the kernels (σ = 1 where the gain is constant)."""
        return [self.a_min, self.a_max, self.sigma_a or 1.0, self.b_min, self.b_max, self.sigma_b or 1.0, self.k]


@dataclass(frozen=True)
class SmcParameters:
    """A parameter set: per-joint gains, its name and the file it came from."""

    set: str
    joints: tuple
    path: str = ""

    def constant(self) -> "SmcParameters":
        """The maximal gains as constants (SMC-I of the comparison, §9)."""
        return replace(self, set=f"{self.set}-constant",
                       joints=tuple(replace(g, a_min=g.a_max, b_min=g.b_max) for g in self.joints))

    def with_joint(self, j: int, **changes) -> "SmcParameters":
        """A copy with joint j's gains changed (studies, tests); validated like a file."""
        joints = list(self.joints)
        joints[j] = _joint_gains({**joints[j].__dict__, **changes}, f"{self.set} joint {j + 1}")
        return replace(self, joints=tuple(joints))


def _joint_gains(d, where: str) -> JointGains:
    """Validate one joint's mapping; LawError naming the key and the allowed values."""
    if not isinstance(d, dict):
        raise LawError(f"SMC parameters {where}: expected a mapping with keys {', '.join(JOINT_KEYS)}")
    for key in d:
        if key not in JOINT_KEYS:
            raise LawError(f"SMC parameters {where}: key {key!r} is unknown; allowed: {', '.join(JOINT_KEYS)}")
    vals = {}
    for key in JOINT_KEYS:
        v = d.get(key)
        if key.startswith("sigma") and v is None:
            vals[key] = None
            continue
        if v is None:
            raise LawError(f"SMC parameters {where}: key {key!r} is missing; allowed: {', '.join(JOINT_KEYS)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise LawError(f"SMC parameters {where}: key {key!r} = {v!r} must be a finite number")
        vals[key] = float(v)
    for g in ("a", "b"):
        lo, hi, sig = vals[f"{g}_min"], vals[f"{g}_max"], vals[f"sigma_{g}"]
        if lo <= 0.0:
            raise LawError(f"SMC parameters {where}: key '{g}_min' = {lo:g} must be positive (a Hurwitz surface)")
        if lo > hi:
            raise LawError(f"SMC parameters {where}: key '{g}_min' = {lo:g} exceeds '{g}_max' = {hi:g}; "
                           f"allowed: 0 < {g}_min <= {g}_max")
        if sig is not None and sig <= 0.0:
            raise LawError(f"SMC parameters {where}: key 'sigma_{g}' = {sig:g} must be positive "
                           f"(or null where {g}_min = {g}_max)")
        if sig is None and lo != hi:
            raise LawError(f"SMC parameters {where}: key 'sigma_{g}' is missing; a positive width is needed "
                           f"where {g}_min < {g}_max")
    if vals["k"] <= 0.0:
        raise LawError(f"SMC parameters {where}: key 'k' = {vals['k']:g} must be positive (switching gain [rad/s^2])")
    return JointGains(**vals)


def parameter_set_path(spec: str) -> Path:
    """The file of a set name (nominal, robust, example) or a parameter-file path."""
    if spec in SET_NAMES:
        return config_dir() / "controllers" / f"SMC-RSSI-{spec}.yaml"
    path = Path(spec)
    if path.suffix in (".yaml", ".yml"):
        for cand in (path, config_dir() / path):
            if cand.is_file():
                return cand
    raise LawError(f"SMC parameter set {spec!r} is unknown; allowed: {', '.join(SET_NAMES)} "
                   "or the path of an obm-smc-parameters YAML file")


_PARSED: dict = {}     # (path, text) -> SmcParameters of files already read (the sets are immutable)


def load_parameter_set(spec: str = "nominal") -> SmcParameters:
    """Read and validate a parameter set (name or file); :class:`LawError` with one clear line otherwise."""
    path = parameter_set_path(str(spec))
    try:
        text = path.read_text()
    except OSError as exc:
        raise LawError(f"SMC parameter file {path}: cannot be read: {exc}") from None
    key = (str(path), text)
    if key not in _PARSED:
        if len(_PARSED) > 32:
            _PARSED.clear()
        _PARSED[key] = _parse_parameter_set(path, text)
    return _PARSED[key]


def _parse_parameter_set(path: Path, text: str) -> SmcParameters:
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise LawError(f"SMC parameter file {path}: cannot be read: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != FILE_FORMAT:
        raise LawError(f"SMC parameter file {path}: key 'format' must be {FILE_FORMAT!r}")
    joints = data.get("joints")
    if not isinstance(joints, list) or len(joints) != 2:
        raise LawError(f"SMC parameter file {path}: key 'joints' must be a list of two mappings (joint 1, joint 2)")
    name = str(data.get("set", path.stem))
    return SmcParameters(set=name, joints=tuple(_joint_gains(d, f"{name} joint {j + 1}") for j, d in enumerate(joints)),
                         path=str(path))


# ---------------------------------------------------------------- admissible sampling period
def linear_loop_matrix(a: float, b: float, Ts: float) -> np.ndarray:
    """Per-joint discrete loop of the equivalent control, linearised at e = 0 (nominal plant, k = 0).

    State z_k = [e_k, ė_k, e_{k−1}]: the plant ë = u is a double integrator under ZOH, the law applies
    u_k = −a (e_k − e_{k−1})/Ts − b e_k (a′(0) = b′(0) = 0, so the ∫e terms drop out).
    """
    h = Ts
    return np.array([[1.0 - b * h * h / 2 - a * h / 2, h, a * h / 2],
                     [-b * h - a, 1.0, a],
                     [1.0, 0.0, 0.0]])


def max_sampling_period(a: float, b: float) -> float:
    """The sampling period at which :func:`linear_loop_matrix` loses stability (spectral radius 1)."""
    rho = lambda h: float(np.max(np.abs(np.linalg.eigvals(linear_loop_matrix(a, b, h)))))   # noqa: E731
    lo, hi = 1e-7, 1e-4
    while rho(hi) < 1.0:
        lo, hi = hi, 2.0 * hi
        if hi > 10.0:
            return math.inf
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rho(mid) < 1.0 else (lo, mid)
    return lo


@functools.lru_cache(maxsize=64)
def sampling_period_limit(parameters: SmcParameters) -> float:
    """The longest sampling period both joints' linearised loops (gains a(0), b(0)) run at [s]."""
    return min(max_sampling_period(float(g.a(0.0)), float(g.b(0.0))) for g in parameters.joints)


def check_sampling_period(parameters: SmcParameters, Ts: float, name: str) -> None:
    limit = sampling_period_limit(parameters)
    if not (isinstance(Ts, (int, float)) and math.isfinite(Ts) and 0.0 < Ts < limit):
        raise LawError(f"scenario key 'Ts' = {Ts!r} s: {name} (set {parameters.set}) cannot run at it, its "
                       f"linearised loop is unstable; allowed: 0 < Ts < {limit:.4g} s")


# ---------------------------------------------------------------- kernels
@nb.njit(cache=True)
def _sech_tanh(x):
    if x > 350.0:
        return 0.0, 1.0
    if x < -350.0:
        return 0.0, -1.0
    return 1.0 / math.cosh(x), math.tanh(x)


@nb.njit(cache=True)
def _switch(s, phi):
    """sgn(s), or sat(s/φ) for a boundary layer φ > 0."""
    if phi > 0.0:
        y = s / phi
        return 1.0 if y > 1.0 else (-1.0 if y < -1.0 else y)
    return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)


@nb.njit(cache=True)
def _torque(p, q1, q2, dq1, dq2, qb, w1, w2):
    """τ = M_n (w − f) = C_n q̇ + D q̇ + G_n(q, qb) + M_n w, with w = γ + f."""
    M11, M12, M22 = k_mass(p, q2)
    c1, c2 = k_coriolis(p, q2, dq1, dq2)
    g1, g2 = k_gravity(p, q1, q2, qb)
    return c1 + p[8] * dq1 + g1 + M11 * w1 + M12 * w2, c2 + p[9] * dq2 + g2 + M12 * w1 + M22 * w2


@nb.njit(cache=True)
def _rssi_joint(g, j, st, e, Ts, phi):
    """γ + f of joint j ([6.17], [6.19]); updates st = [∫e1, ∫e2, e_prev1, e_prev2, s1, s2]."""
    de = (e - st[2 + j]) / Ts
    st[2 + j] = e
    I = st[j] + e * Ts
    st[j] = I
    a_min, a_max, sa, b_min, b_max, sb, k = g[j, 0], g[j, 1], g[j, 2], g[j, 3], g[j, 4], g[j, 5], g[j, 6]
    ha, ta = _sech_tanh(e / sa)                  # no constant-gain shortcut: SMC-I is the other code path
    a = a_min + (a_max - a_min) * ha
    da = -(a_max - a_min) * ta * ha / sa
    hb, tb = _sech_tanh(e / sb)
    b = b_min + (b_max - b_min) * hb
    db = -(b_max - b_min) * tb * hb / sb
    s = de + a * e + b * I
    st[4 + j] = s
    return -(a * de + da * e * de + b * e + db * de * I) - k * _switch(s, phi)


@nb.njit(cache=True)
def k_smc_rssi_step(p, g, st, q1, q2, dq1, dq2, qb, e1, e2, Ts, phi):
    """One SMC-RSSI sample; e = q − r. Returns (τ1, τ2) unsaturated [N m]."""
    w1 = _rssi_joint(g, 0, st, e1, Ts, phi)
    w2 = _rssi_joint(g, 1, st, e2, Ts, phi)
    return _torque(p, q1, q2, dq1, dq2, qb, w1, w2)


@nb.njit(cache=True)
def _smci_joint(g, j, st, e, Ts, phi):
    """Constant gains g[j] = (a, b, k): γ + f = −(a ė + b e) − k sgn(s)."""
    de = (e - st[2 + j]) / Ts
    st[2 + j] = e
    I = st[j] + e * Ts
    st[j] = I
    a, b, k = g[j, 0], g[j, 1], g[j, 2]
    s = de + a * e + b * I
    st[4 + j] = s
    return -(a * de + b * e) - k * _switch(s, phi)


@nb.njit(cache=True)
def k_smc_i_step(p, g, st, q1, q2, dq1, dq2, qb, e1, e2, Ts, phi):
    """One SMC-I sample (constant gains); e = q − r. Returns (τ1, τ2) unsaturated [N m]."""
    w1 = _smci_joint(g, 0, st, e1, Ts, phi)
    w2 = _smci_joint(g, 1, st, e2, Ts, phi)
    return _torque(p, q1, q2, dq1, dq2, qb, w1, w2)


# ---------------------------------------------------------------- the law
class SmcLaw:
    """SMC-RSSI (or, with ``constant=True``, SMC-I with the set's maximal gains) for the rig.

    Parameters
    ----------
    parameters : SmcParameters
        Gains per joint (:func:`load_parameter_set`).
    params : RigParams
        Nominal parameters (M_n, C_n, D, G_n of f).
    constant : bool
        SMC-I: a = a_max, b = b_max as constants, computed by the constant-gain kernel.
    boundary_layer : float
        φ ≥ 0; sgn(s) → sat(s/φ) for φ > 0 (0: off).
    name : str
        Law name (reported in the metrics).
    Ts : float, optional
        Loop sampling period; checked against :func:`sampling_period_limit` unless ``check_Ts`` is False.
    """

    def __init__(self, parameters: SmcParameters, params: RigParams, *, constant: bool = False,
                 boundary_layer: float = 0.0, name: str | None = None, Ts: float | None = None,
                 check_Ts: bool = True):
        self.name = name or ("SMC-I" if constant else "SMC-RSSI")
        self.constant = bool(constant)
        self.parameters = parameters.constant() if constant else parameters
        if isinstance(boundary_layer, bool) or not isinstance(boundary_layer, (int, float)) \
                or not math.isfinite(boundary_layer) or boundary_layer < 0.0:
            raise LawError(f"controller key 'boundary_layer' = {boundary_layer!r} must be a number >= 0 "
                           "(0 = off: sgn(s); phi > 0: sat(s/phi))")
        self.phi = float(boundary_layer)
        if Ts is not None and check_Ts:
            check_sampling_period(self.parameters, Ts, self.name)
        self._p = params.packed()
        if self.constant:
            self._g = np.array([[g.a_max, g.b_max, g.k] for g in self.parameters.joints])
            self._kernel = k_smc_i_step
        else:
            self._g = np.array([g.row() for g in self.parameters.joints])
            self._kernel = k_smc_rssi_step
        self._st = np.zeros(6)           # ∫e1, ∫e2, e_prev1, e_prev2, s1, s2
        self._entry = False              # the next sample is a switch's entry on the surface

    @property
    def s(self) -> np.ndarray:
        """Sliding variables (s1, s2) of the last sample."""
        return self._st[4:6].copy()

    @property
    def integral(self) -> np.ndarray:
        return self._st[0:2].copy()

    def reset(self, obs: Observation, tau0=None) -> None:
        """Restart on the surface: ∫e such that s = 0 at this sample (bumpless start or switch).

        The law's first output is then the equivalent control M_n v, which continues any law that held
        the plant at the operating point. On a switch from another law (``tau0`` given: its torque is
        not needed otherwise) the switching term of that first sample is taken as 0: s is zero there
        by construction but computed to a rounding level whose sign is arbitrary, and the set-valued
        sgn(0) ∈ [−1, 1] [6.17] contains the equivalent control's 0; the printed law's full k·sgn(s)
        would otherwise step the torque by k M_n on the first sample (docs/smc.md, reset / swap).
        A run's start (``tau0`` None) keeps the printed law's sgn. ė at this sample is taken as
        q̇ − ṙ (the previous error is set to match it).
        """
        e = -np.asarray(obs.e, dtype=float)
        de = np.asarray(obs.dq, dtype=float) - np.asarray(obs.dr, dtype=float)
        for j, g in enumerate(self.parameters.joints):
            self._st[2 + j] = e[j] - de[j] * obs.Ts
            self._st[j] = -(de[j] + float(g.a(e[j])) * e[j]) / float(g.b(e[j])) - e[j] * obs.Ts
            self._st[4 + j] = 0.0
        self._entry = tau0 is not None

    def step(self, obs: Observation) -> np.ndarray:
        (q1, q2), (dq1, dq2), (e1, e2) = obs.q.tolist(), obs.dq.tolist(), obs.e.tolist()   # floats unbox fastest
        phi = self.phi
        if self._entry:                   # sat(s/∞) = 0: the switching term is off for this one sample
            phi, self._entry = math.inf, False
        t1, t2 = self._kernel(self._p, self._g, self._st, q1, q2, dq1, dq2, obs.qb, -e1, -e2, obs.Ts, phi)
        return np.array((t1, t2))

    def compiled_state(self) -> CompiledLaw | None:
        """Gains, φ and a copy of the state for the compiled engine (None for a subclass)."""
        if type(self) is not SmcLaw:
            return None
        return CompiledLaw("smc_i" if self.constant else "smc_rssi", p=self._p, gains=self._g, state=self._st.copy(),
                           phi=self.phi)


# ---------------------------------------------------------------- the discrete-time (implicit) law
@nb.njit(cache=True)
def _implicit_joint(g, j, st, e, r, Ts):
    """u_k of joint j by [D1]–[D7] (docs/smc.md).

    ``st`` = [∫e (2), ê (2), s (2), u_prev (2), σ (2), v̂ (2), d̂ (2), r_prev (2), Δr_prev (2), jumped (2)]; g[j] = (a_min, a_max, σa,
    b_min, b_max, σb, k, τ_max, reaching (0 implicit [D6], 1 Gao [D10]), μ (the projection's boundary
    μ k Ts [D6]; 1 = the implicit law), L_e, L_v, L_d (observer gains [D1]), Newton iterations [D7],
    the innovation beyond which a reading is a jump [D1a] [rad]).
    """
    u_prev, dh = st[6 + j], st[12 + j]
    # [D1a] a reference increment that differs from the last smooth one by more than the jump threshold (a
    # step of r: an inverse-kinematics branch) moves the estimate with it; below it, it is part of d
    inc = r - st[14 + j]
    jump = inc - st[16 + j]
    st[14 + j] = r
    e0 = st[2 + j]
    if abs(jump) > g[j, 14] and st[18 + j] == 0.0:            # (never twice in a row: a lasting change is
        e0 -= jump                                             # a new slope, taken as smooth)
        st[18 + j] = 1.0
    else:
        st[16 + j] = inc
        st[18 + j] = 0.0
    # [D1] observer (ê, v̂, d̂) of ë = u + d from the error reading e = q − r
    em = e0 + Ts * st[10 + j] + 0.5 * Ts * Ts * (u_prev + dh)
    vm = st[10 + j] + Ts * (u_prev + dh)
    res = e - em
    eh = em + g[j, 10] * res
    v = vm + g[j, 11] * res
    d = dh + g[j, 12] * res
    st[2 + j], st[10 + j], st[12 + j] = eh, v, d
    I = st[j] + eh * Ts                                        # [D2]
    st[j] = I
    a_min, a_max, sa, b_min, b_max, sb, k = g[j, 0], g[j, 1], g[j, 2], g[j, 3], g[j, 4], g[j, 5], g[j, 6]
    ha, ta = _sech_tanh(eh / sa)
    hb, tb = _sech_tanh(eh / sb)
    s = v + (a_min + (a_max - a_min) * ha) * eh + (b_min + (b_max - b_min) * hb) * I      # [D3]
    st[4 + j] = s
    ep = eh + Ts * v                                           # [D4] e_{k+1} at u + d̂ = 0
    kT = k * Ts
    if g[j, 8] == 0.0:                                         # [D6] σ = proj_[-1,1](s/(μ k Ts))
        y = s / (g[j, 9] * kT)
        sig = 1.0 if y > 1.0 else (-1.0 if y < -1.0 else y)
    else:                                                      # [D10] Gao: σ = sgn(s)
        sig = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    st[8 + j] = sig
    target = s - kT * sig                                      # s_{k+1} of [D6]
    # [D5] s_{k+1} = G(x) with x = e_{k+1} = ep + Ts²/2 (u + d̂), the gains at x (the surface rotates);
    # start from the gains frozen at ep, then Newton on G(x) = target [D7]
    ha, ta = _sech_tanh(ep / sa)
    hb, tb = _sech_tanh(ep / sb)
    ap = a_min + (a_max - a_min) * ha
    bp = b_min + (b_max - b_min) * hb
    s0 = v + ap * ep + bp * (I + Ts * ep)
    beta = Ts + 0.5 * Ts * Ts * (ap + bp * Ts)
    x = ep + 0.5 * Ts * Ts * (target - s0) / beta
    for _ in range(int(g[j, 13])):
        ha, ta = _sech_tanh(x / sa)
        hb, tb = _sech_tanh(x / sb)
        ax = a_min + (a_max - a_min) * ha
        bx = b_min + (b_max - b_min) * hb
        dax = -(a_max - a_min) * ta * ha / sa
        dbx = -(b_max - b_min) * tb * hb / sb
        G = v + 2.0 * (x - ep) / Ts + ax * x + bx * (I + Ts * x) - target
        dG = 2.0 / Ts + ax + dax * x + dbx * (I + Ts * x) + bx * Ts
        if dG < 1.0 / Ts:                                      # keep the step bounded where G flattens
            dG = 1.0 / Ts
        x -= G / dG
    return 2.0 * (x - ep) / (Ts * Ts) - d                      # [D7]


@nb.njit(cache=True)
def k_smc_rssi_implicit_step(p, g, st, q1, q2, dq1, dq2, qb, e1, e2, Ts):
    """One sample of the discrete-time SMC-RSSI [D1]–[D9]; e = q − r. Returns (τ1, τ2) unsaturated [N m].

    The acceleration remembered for [D1] is that of the *applied* torque (±g[j, 7] limits, [D9])."""
    w1 = _implicit_joint(g, 0, st, e1, q1 - e1, Ts)
    w2 = _implicit_joint(g, 1, st, e2, q2 - e2, Ts)
    t1, t2 = _torque(p, q1, q2, dq1, dq2, qb, w1, w2)          # [D8]
    m1, m2 = g[0, 7], g[1, 7]
    d1 = min(max(t1, -m1), m1) - t1
    d2 = min(max(t2, -m2), m2) - t2
    if d1 != 0.0 or d2 != 0.0:                                 # [D9] u + M_n⁻¹ (sat τ − τ)
        M11, M12, M22 = k_mass(p, q2)
        det = M11 * M22 - M12 * M12
        w1 += (M22 * d1 - M12 * d2) / det
        w2 += (M11 * d2 - M12 * d1) / det
    st[6], st[7] = w1, w2
    return t1, t2


def observer_gains(Ts: float, omega: float, disturbance: bool = True) -> np.ndarray:
    """Gains (L_e, L_v, L_d) of the current-form observer [D1] of ë = u + d (ZOH, d constant) from encoder
    readings: the estimation error obeys ε_k = (I − L C) A ε_{k−1}, whose poles are all placed at
    z = exp(−ω Ts) (Ackermann on the pair (A, C A)); ``omega`` = inf places them at 0 (deadbeat: finite
    differences). Without ``disturbance`` the 2-state model (e, v) and L_d = 0.
    """
    A = np.array([[1.0, Ts, 0.5 * Ts * Ts], [0.0, 1.0, Ts], [0.0, 0.0, 1.0]])
    n = 3 if disturbance else 2
    A = A[:n, :n]
    C = np.eye(1, n)
    z = 0.0 if math.isinf(omega) else math.exp(-omega * Ts)
    phi = np.linalg.matrix_power(A - z * np.eye(n), n)         # (A − z I)^n, the desired polynomial at A
    Cp = C @ A
    O = np.vstack([Cp @ np.linalg.matrix_power(A, i) for i in range(n)])
    L = phi @ np.linalg.solve(O, np.eye(n)[:, -1])
    return np.concatenate([L, np.zeros(3 - n)])


def observer_bandwidth_for(resolution: float) -> float:
    """The registered laws' observer bandwidth [rad/s] for an encoder quantum ``resolution`` [rad] (0: none)."""
    if resolution <= 0.0:
        return OBSERVER_BANDWIDTH_MAX
    return min(OBSERVER_BANDWIDTH_MAX, OBSERVER_BANDWIDTH * (math.radians(0.18) / resolution) ** (1.0 / 3.0))


def layer_for(resolution: float) -> float:
    """The registered laws' μ of [D6] for an encoder quantum ``resolution`` [rad] (0: none)."""
    ratio = resolution / math.radians(0.0018)
    return min(LAYER_MAX, max(LAYER_MIN, LAYER_MIN * ratio ** 0.3)) if ratio > 0.0 else LAYER_MIN


def jump_threshold(resolution: float, Ts: float, k: float) -> float:
    """The change of the reference increment [rad] beyond which [D1a] takes it as a jump of r: 4 encoder
    quanta (the readings in r) plus a velocity change of 10 rad/s within one period (more than any filtered
    step or base motion gives; an inverse-kinematics branch switch is a jump of 0.1–0.3 rad). ``k`` unused."""
    return 4.0 * resolution + 10.0 * Ts


def implicit_loop_matrix(a: float, b: float, Ts: float, L=None, layer: float = 1.0) -> np.ndarray:
    """Per-joint closed loop of the implicit law linearised at e = 0: nominal plant ë = u under ZOH,
    constant gains a, b, inside the boundary |s| ≤ μ k Ts where [D6]–[D7] are linear
    (u = ((1 − 1/μ) s − s̃)/β − d̂), observer gains ``L`` (default: :func:`observer_gains` at the registered
    bandwidth).

    State z_k = [e_k, ε_k, ê_{k−1}, v̂_{k−1}, d̂_{k−1}, I_{k−1}, u_{k−1}] (ε the true error velocity). Built
    column by column from the law's equations [D1]–[D7] (a linear map), not from a closed form.
    """
    L = observer_gains(Ts, OBSERVER_BANDWIDTH_MAX) if L is None else np.asarray(L, dtype=float)

    def step(z):
        e, eps, eh, vh, dh, I, u_prev = z
        em = eh + Ts * vh + 0.5 * Ts * Ts * (u_prev + dh)
        vm = vh + Ts * (u_prev + dh)
        r = e - em
        eh, vh, dh = em + L[0] * r, vm + L[1] * r, dh + L[2] * r
        I = I + Ts * eh
        s = vh + a * eh + b * I
        ep = eh + Ts * vh
        s0 = vh + a * ep + b * (I + Ts * ep)
        u = ((1.0 - 1.0 / layer) * s - s0) / (Ts + 0.5 * Ts * Ts * (a + b * Ts)) - dh
        return np.array([e + Ts * eps + 0.5 * Ts * Ts * u, eps + Ts * u, eh, vh, dh, I, u])
    return np.column_stack([step(col) for col in np.eye(7)])


def implicit_spectral_radius(parameters: SmcParameters, Ts: float, L=None, layer: float = 1.0) -> float:
    """max over both joints of the spectral radius of :func:`implicit_loop_matrix` at the gains a(0), b(0)."""
    return max(float(np.max(np.abs(np.linalg.eigvals(implicit_loop_matrix(float(g.a(0.0)), float(g.b(0.0)), Ts,
                                                                            L, layer)))))
               for g in parameters.joints)


class ImplicitSmcLaw:
    """Discrete-time SMC-RSSI: the implicit (backward-Euler) sign on the rotating surface [D1]–[D9].

    Parameters
    ----------
    parameters : SmcParameters
        Gains per joint (:func:`load_parameter_set`), the same sets as the explicit law.
    params : RigParams
        Nominal parameters (M_n, C_n, D, G_n).
    tau_max : array_like
        Torque limits [N m] of the loop (the applied acceleration of [D9]); ``inf`` = none.
    reaching : {"implicit", "gao"}
        σ_k of [D6] (the projection) or Gao's explicit reaching law [D10] (a study variant).
    observer_bandwidth : float, optional
        ω of the observer [D1] [rad/s] (all poles at exp(−ω Ts)); default :func:`observer_bandwidth_for`
        of ``encoder_resolution``; ``inf`` = deadbeat (finite differences).
    disturbance : bool
        Estimate and cancel the unmodelled acceleration d (the 3-state observer); False: 2 states, d̂ = 0.
    layer : float, optional
        μ ≥ 1 of [D6]: σ = proj(s/(μ k Ts)); 1 = the implicit sign proper (deadbeat inside k Ts); default
        :func:`layer_for` of ``encoder_resolution``.
    newton : int
        Newton iterations of the rotating surface's equation [D7] (0: gains frozen at the prediction).
    encoder_resolution : float
        Encoder quantum [rad] (the observer bandwidth and the reference-jump threshold [D1a]).
    name : str
        Law name (reported in the metrics).
    Ts : float, optional
        Sampling period; refused where the linearised loop (:func:`implicit_loop_matrix`) is not stable.
    """

    def __init__(self, parameters: SmcParameters, params: RigParams, *, tau_max=(math.inf, math.inf),
                 reaching: str = "implicit", observer_bandwidth: float | None = None,
                 disturbance: bool = True, layer: float | None = None, newton: int = NEWTON_ITERATIONS,
                 encoder_resolution: float = 0.0, name: str | None = None, Ts: float | None = None):
        if reaching not in REACHING:
            raise LawError(f"reaching {reaching!r} is unknown; allowed: {', '.join(REACHING)}")
        if observer_bandwidth is None:
            observer_bandwidth = observer_bandwidth_for(float(encoder_resolution))
        if layer is None:
            layer = layer_for(float(encoder_resolution))
        if not observer_bandwidth > 0.0:
            raise LawError(f"observer_bandwidth {observer_bandwidth!r} must be > 0 rad/s (inf: deadbeat)")
        if not layer >= 1.0:
            raise LawError(f"layer {layer!r} must be >= 1 (1: the implicit projection)")
        self.observer_bandwidth, self.disturbance, self.layer = float(observer_bandwidth), bool(disturbance), float(layer)
        self._Ts = None
        self.name = name or "SMC-RSSI-implicit"
        self.constant = False
        self.phi = 0.0
        self.reaching = reaching
        self.parameters = parameters
        if Ts is not None:
            if not (isinstance(Ts, (int, float)) and math.isfinite(Ts) and Ts > 0.0):
                raise LawError(f"scenario key 'Ts' = {Ts!r} s: must be a positive number of seconds")
            rho = implicit_spectral_radius(parameters, float(Ts),
                                           observer_gains(float(Ts), float(observer_bandwidth), bool(disturbance)),
                                           float(layer))
            if not rho < 1.0:
                raise LawError(f"scenario key 'Ts' = {Ts!r} s: {self.name} (set {parameters.set}) cannot run at "
                               f"it, its linearised loop has spectral radius {rho:.4g} >= 1")
        self.tau_max = np.asarray(tau_max, dtype=float)
        self._p = params.packed()
        self._g = np.array([g.row() + [float(m), float(REACHING.index(reaching)), self.layer, 0.0, 0.0, 0.0]
                            for g, m in zip(parameters.joints, self.tau_max)])
        self._g = np.column_stack([self._g, np.full(2, float(int(newton))), np.zeros(2)])
        self.encoder_resolution = float(encoder_resolution)
        self.newton = int(newton)
        if Ts is not None:
            self._set_Ts(float(Ts))
        self._st = np.zeros(20)      # ∫e, ê, s, u_prev, σ, v̂, d̂, r_prev, Δr_prev, jumped (two joints each)

    @property
    def s(self) -> np.ndarray:
        """Sliding variables (s1, s2) [D3] of the last sample."""
        return self._st[4:6].copy()

    @property
    def sigma(self) -> np.ndarray:
        """σ_k ∈ [−1, 1] [D6] of the last sample (the switching control is −k Ts σ / β)."""
        return self._st[8:10].copy()

    @property
    def integral(self) -> np.ndarray:
        return self._st[0:2].copy()

    @property
    def disturbance_estimate(self) -> np.ndarray:
        """d̂ (two joints) [rad/s²] of the observer [D1] after the last sample."""
        return self._st[12:14].copy()

    def _set_Ts(self, Ts: float) -> None:
        if Ts != self._Ts:
            self._g[:, 10:13] = observer_gains(Ts, self.observer_bandwidth, self.disturbance)
            self._g[:, 14] = [jump_threshold(self.encoder_resolution, Ts, g.k) for g in self.parameters.joints]
            self._Ts = Ts

    def reset(self, obs: Observation, tau0=None) -> None:
        """Restart on the surface (as :meth:`SmcLaw.reset`). With ``tau0`` (the torque applied so far, a
        bumpless switch) the acceleration it gives on the nominal model, u0 = M_n⁻¹(τ0 − C_n q̇ − D q̇ − G_n),
        is the previous control and the velocity estimate is ZOH-exact, v = q̇ − ṙ + Ts/2 u0; without it
        u0 = 0. The observer's previous estimate is chosen so that this sample's innovation is zero
        (estimate (e, v, 0)), the previous reference so that no jump is seen, and ∫e so that s = 0."""
        self._set_Ts(float(obs.Ts))
        Ts = obs.Ts
        q, dq = np.asarray(obs.q, dtype=float), np.asarray(obs.dq, dtype=float)
        r, dr = np.asarray(obs.r, dtype=float), np.asarray(obs.dr, dtype=float)
        e, de = q - r, dq - dr
        u0 = np.zeros(2)
        if tau0 is not None:
            p = self._p
            M11, M12, M22 = k_mass(p, float(q[1]))
            c1, c2 = k_coriolis(p, float(q[1]), float(dq[0]), float(dq[1]))
            g1, g2 = k_gravity(p, float(q[0]), float(q[1]), float(obs.qb))
            n1 = float(tau0[0]) - (c1 + p[8] * dq[0] + g1)
            n2 = float(tau0[1]) - (c2 + p[9] * dq[1] + g2)
            det = M11 * M22 - M12 * M12
            u0 = np.array([(M22 * n1 - M12 * n2) / det, (M11 * n2 - M12 * n1) / det])
            if not np.all(np.isfinite(u0)):
                u0 = np.zeros(2)
        st = self._st
        st[:] = 0.0
        for j, g in enumerate(self.parameters.joints):
            v = de[j] + 0.5 * Ts * u0[j]
            v_prev = v - Ts * u0[j]
            st[6 + j] = u0[j]
            st[10 + j] = v_prev
            st[2 + j] = e[j] - Ts * v_prev - 0.5 * Ts * Ts * u0[j]
            st[14 + j], st[16 + j] = r[j] - Ts * dr[j], Ts * dr[j]
            st[j] = -(v + float(g.a(e[j])) * e[j]) / float(g.b(e[j])) - e[j] * Ts

    def step(self, obs: Observation) -> np.ndarray:
        if obs.Ts != self._Ts:
            self._set_Ts(float(obs.Ts))
        (q1, q2), (dq1, dq2), (e1, e2) = obs.q.tolist(), obs.dq.tolist(), obs.e.tolist()
        t1, t2 = k_smc_rssi_implicit_step(self._p, self._g, self._st, q1, q2, dq1, dq2, obs.qb, -e1, -e2, obs.Ts)
        return np.array((t1, t2))

    def compiled_state(self) -> CompiledLaw | None:
        """Gains (with τ_max and the reaching mode) and a copy of the state for the compiled engine."""
        if type(self) is not ImplicitSmcLaw:
            return None
        return CompiledLaw("smc_rssi_implicit", p=self._p, gains=self._g, state=self._st.copy())


def smc_factory(name, scenario, params):
    """``factory(name, scenario, params)`` for the registry: SMC-RSSI[-robust|-example], SMC-I and the
    discrete-time SMC-RSSI-implicit[-robust|-example] (:class:`ImplicitSmcLaw`, the scenario's torque limits).

    The validated block (:func:`~.base.law_options`, schema ``SMCController``): ``boundary_layer``
    (φ ≥ 0, default 0 = off) and ``parameters`` (a parameter set name or file overriding the one the
    name implies).
    """
    if name not in SMC_NAMES:
        raise LawError(f"SMC controller {name!r} is unknown; allowed: {', '.join(SMC_NAMES)}")
    opts = law_options(name, scenario)
    parameters = load_parameter_set(opts.parameters or SMC_NAMES[name])
    Ts = getattr(scenario, "Ts", None) if scenario is not None else None
    if name in IMPLICIT_NAMES:
        if opts.boundary_layer:
            raise LawError(f"controller key 'boundary_layer' = {opts.boundary_layer!r}: {name} has no boundary "
                           "layer (its sign is implicit [D6]); allowed: 0")
        scale = getattr(scenario, "torque_limit_scale", 1.0) if scenario is not None else 1.0
        res = math.radians(getattr(scenario, "encoder_resolution_deg", 0.0)) if scenario is not None else 0.0
        return ImplicitSmcLaw(parameters, params, tau_max=torque_limits(params, scale), encoder_resolution=res,
                              name=name, Ts=Ts)
    return SmcLaw(parameters, params, constant=(name == "SMC-I"), boundary_layer=opts.boundary_layer,
                  name=name, Ts=Ts)


for _n in SMC_NAMES:
    register_law(_n, smc_factory)
