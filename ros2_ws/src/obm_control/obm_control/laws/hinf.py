"""H∞ control law K11…K23 (and the μ-synthesis K1b1…K2b3, K1b1red…K2b3red): nonlinear state
feedback + linear state feedback + discrete H∞ controller.

    τ = C_n(q, q̇) q̇ + G_n(q, qb) + D q̇ + M_n(q) u                               [4.32]
    u_i = −F1 q_i − F2 q̇_i + ū_i                                                   [4.62]
    ū = diag(K, K) e,  e = r − q                                                   [4.89]
    ū = K e  (one 2×2 controller for the μ-synthesis designs, design file key "mimo": true)

K is the discrete per-joint controller of a design file (config/controllers/Kij.json,
see :mod:`obm_control.design.designfile`).  For the attitude-local problem the gravity
compensator is G_l(q) = G_n(q, 0) [4.38] (no base sensor).  q are encoder angles and
q̇ backward differences (the Observation).  The step is a single Numba kernel on
precomputed matrices (a few µs).
"""
from __future__ import annotations

from pathlib import Path

import numba as nb
import numpy as np

from obm_plant.dynamics import k_coriolis, k_gravity, k_mass
from obm_plant.paths import config_dir
from obm_plant.params import RigParams
from obm_plant.schema import HINF_NAMES, MU_NAMES  # noqa: F401  (the scenario schema's names: H∞, μ-synthesis §7.5)

from ..design.designfile import ControllerDesign, DesignFileError, load_design
from .base import CompiledLaw, LawError, Observation, law_options, register_law


@nb.njit(cache=True)
def k_feedback_torque(p, F1, F2, q1, q2, dq1, dq2, qb, ub1, ub2, local):
    """τ of the nonlinear state feedback [4.32] (§7.1) around the H∞ output ū: per joint the virtual input
    u = −F1 q − F2 q̇ + ū, and τ = C(q, q̇) q̇ + G(q, qb) + D q̇ + M(q) u (qb = 0 in local coordinates).
    One definition for the runtime laws and the compiled campaign driver."""
    u1 = -F1 * q1 - F2 * dq1 + ub1
    u2 = -F1 * q2 - F2 * dq2 + ub2
    M11, M12, M22 = k_mass(p, q2)
    c1, c2 = k_coriolis(p, q2, dq1, dq2)
    g1, g2 = k_gravity(p, q1, q2, 0.0 if local else qb)
    tau1 = c1 + g1 + p[8] * dq1 + M11 * u1 + M12 * u2
    tau2 = c2 + g2 + p[9] * dq2 + M12 * u1 + M22 * u2
    return tau1, tau2


@nb.njit(cache=True)
def k_hinf_step(p, Ad, Bd, Cd, Dd, x, xn, F1, F2, q1, q2, dq1, dq2, qb, e1, e2, local):
    """One sample of [4.32] + [4.62] + diag(K, K); updates the controller state x (2×n) in place.

    ``xn`` is a scratch (n,) buffer.  Returns (τ1, τ2) unsaturated [N m].
    """
    n = Ad.shape[0]
    ub = np.empty(2)
    for j in range(2):
        ej = e1 if j == 0 else e2
        acc = Dd[0, 0] * ej
        for i in range(n):
            acc += Cd[0, i] * x[j, i]
        ub[j] = acc
        for i in range(n):
            s = Bd[i, 0] * ej
            for k in range(n):
                s += Ad[i, k] * x[j, k]
            xn[i] = s
        for i in range(n):
            x[j, i] = xn[i]
    return k_feedback_torque(p, F1, F2, q1, q2, dq1, dq2, qb, ub[0], ub[1], local)


@nb.njit(cache=True)
def k_hinf_step_mimo(p, Ad, Bd, Cd, Dd, x, xn, F1, F2, q1, q2, dq1, dq2, qb, e1, e2, local):
    """As :func:`k_hinf_step` with one 2×2 controller: ū = Cd x + Dd e, x ← Ad x + Bd e."""
    n = Ad.shape[0]
    ub = np.empty(2)
    for j in range(2):
        acc = Dd[j, 0] * e1 + Dd[j, 1] * e2
        for i in range(n):
            acc += Cd[j, i] * x[i]
        ub[j] = acc
    for i in range(n):
        s = Bd[i, 0] * e1 + Bd[i, 1] * e2
        for k in range(n):
            s += Ad[i, k] * x[k]
        xn[i] = s
    for i in range(n):
        x[i] = xn[i]
    return k_feedback_torque(p, F1, F2, q1, q2, dq1, dq2, qb, ub[0], ub[1], local)


class HinfLaw:
    """Runtime H∞ law for one design file.

    Parameters
    ----------
    design : ControllerDesign or path
        Loaded design or the path of a design file.
    params : RigParams
        Nominal parameters (M_n, C_n, G_n, D of [4.32]).
    local : bool
        Use the attitude-local gravity compensator G_l(q) = G_n(q, 0) [4.38].
    Ts : float, optional
        Loop sampling period; must equal the design's.
    """

    def __init__(self, design, params: RigParams, local: bool = False, Ts: float | None = None):
        if not isinstance(design, ControllerDesign):
            design = load_design(design, expected_Ts=Ts)
        elif Ts is not None and abs(design.Ts - Ts) > 1e-12 * Ts:
            raise DesignFileError(f"{design.path}: designed for Ts = {design.Ts} s, loop runs at {Ts} s")
        self.design = design
        self.name = design.name
        self.local = bool(local)
        self._p = params.packed()
        self._Ad, self._Bd = np.ascontiguousarray(design.Ad), np.ascontiguousarray(design.Bd)
        self._Cd, self._Dd = np.ascontiguousarray(design.Cd), np.ascontiguousarray(design.Dd)
        self.F1, self.F2 = design.F
        n = design.order
        self.mimo = design.mimo
        self.x = np.zeros(n) if self.mimo else np.zeros((2, n))
        self._xn = np.zeros(n)
        self._kernel = k_hinf_step_mimo if self.mimo else k_hinf_step

    def reset(self, obs: Observation, tau0=None) -> None:
        """Zero controller state, or (with ``tau0``) the minimum-norm state whose first output
        ū reproduces the torque tau0 through [4.32] (bumpless switch)."""
        self.x[:] = 0.0
        if tau0 is None:
            return
        q, dq = np.asarray(obs.q, float), np.asarray(obs.dq, float)
        p = self._p
        M11, M12, M22 = k_mass(p, q[1])
        c = np.array(k_coriolis(p, q[1], dq[0], dq[1]))
        g = np.array(k_gravity(p, q[0], q[1], 0.0 if self.local else obs.qb))
        Mn = np.array([[M11, M12], [M12, M22]])
        u = np.linalg.solve(Mn, np.asarray(tau0, float) - c - g - p[8:10] * dq)
        ub = u + self.F1 * q + self.F2 * dq
        Cp = np.linalg.pinv(self._Cd)
        if self.mimo:
            self.x[:] = Cp @ (ub - self._Dd @ np.asarray(obs.e, float))
            return
        for j in range(2):
            self.x[j] = (Cp @ (ub[j] - self._Dd[0, 0] * obs.e[j])[None]).ravel()

    def step(self, obs: Observation) -> np.ndarray:
        q, dq, e = obs.q, obs.dq, obs.e
        t1, t2 = self._kernel(self._p, self._Ad, self._Bd, self._Cd, self._Dd, self.x, self._xn,
                             self.F1, self.F2, q[0], q[1], dq[0], dq[1], obs.qb, e[0], e[1], self.local)
        return np.array((t1, t2))

    def compiled_state(self) -> CompiledLaw | None:
        """Matrices, gains and a copy of the controller state for the compiled engine (None for a subclass)."""
        if type(self) is not HinfLaw:
            return None
        common = dict(p=self._p, Ad=self._Ad, Bd=self._Bd, Cd=self._Cd, Dd=self._Dd, F1=float(self.F1),
                      F2=float(self.F2), local=self.local)
        if self.mimo:
            return CompiledLaw("hinf_mimo", state=self.x.copy(), **common)
        return CompiledLaw("hinf", state2=self.x.copy(), **common)


def design_path(name: str, directory=None) -> Path:
    """config/controllers/<name>.json (or in ``directory``)."""
    return Path(directory or config_dir() / "controllers") / f"{name}.json"


def hinf_factory(name, scenario, params):
    """``factory(name, scenario, params)`` for the law registry: K11…K23.

    The validated block (:func:`~.base.law_options`) may name another design file in ``design``
    (absolute, relative to the working directory or to config/); the problem
    'attitude_local' selects the G_l compensator [4.38].
    """
    if name not in HINF_NAMES:
        raise LawError(f"H-infinity controller {name!r} is unknown; allowed: {', '.join(HINF_NAMES)}")
    design = law_options(name, scenario).design
    if design:
        path = Path(design)
        if not path.is_absolute() and not path.exists():
            path = config_dir() / path                  # e.g. 'controllers/K22_alt.json'
    else:
        path = design_path(name)
    problem = getattr(scenario, "problem", "attitude_global") if scenario is not None else "attitude_global"
    Ts = getattr(scenario, "Ts", None) if scenario is not None else None
    try:
        return HinfLaw(path, params, local=(problem == "attitude_local"), Ts=Ts)
    except DesignFileError as exc:
        raise LawError(str(exc)) from None


for _n in HINF_NAMES:
    register_law(_n, hinf_factory)
