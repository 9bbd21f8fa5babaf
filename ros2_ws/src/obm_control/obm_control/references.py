"""References of the three control problems (OBM_SPEC §6, chapter 5).

Every step passes through the first-order low-pass filter 1/(T s + 1), T = 0.8 s, evaluated in closed
form (a sum of filtered steps), so the filtered reference and its derivatives are exact at any time.
Joint references are formed from the controller's measurements (encoder or estimated base angle,
encoder q1), as on the rig.

A scenario's ``reference: {kind: multisine}`` block (identification, issue 20 item 4) replaces the
steps of an attitude problem by :class:`Multisine` goals.
"""
from __future__ import annotations

import math

import numpy as np

from obm_plant.kinematics import inverse_kinematics
from obm_plant.params import RigParams

T_FILTER = 0.8   # s
D2R = math.pi / 180.0

# (time [s], value) steps per problem and channel; the filter starts from the initial value.
STEPS = {
    "attitude_local": ((0.0, ((10.0, 30.0 * D2R),)), (0.0, ((10.0, 60.0 * D2R),))),
    "attitude_global": ((0.0, ((10.0, 30.0 * D2R),)), (0.0, ((10.0, 90.0 * D2R),))),
    "position_global": ((0.10, ((4.0, 0.0826), (6.0, 0.06))), (0.20, ((4.0, 0.1988), (6.0, 0.13)))),
}


def filtered_steps(t: float, initial: float, steps, T: float = T_FILTER):
    """Value, first and second derivative of a step sequence through 1/(T s + 1) at time t."""
    y, dy, ddy, prev = initial, 0.0, 0.0, initial
    for ts, val in steps:
        jump = val - prev
        prev = val
        if t >= ts:
            e = math.exp(-(t - ts) / T)
            y += jump * (1.0 - e)
            dy += jump * e / T
            ddy -= jump * e / (T * T)
    return y, dy, ddy


def _reachable(p: RigParams, x: float, y: float, qb: float) -> tuple[float, float]:
    """(x, y) moved along the ray from the shoulder at base angle qb into the annulus
    |l1 − l2| ≤ d ≤ l1 + l2 (shrunk by 1e-9 relative) that [5.4]–[5.5] can reach."""
    L, beta = math.hypot(p.Lx, p.Ly), math.atan2(p.Ly, p.Lx)
    bx, by = L * math.cos(qb + beta), L * math.sin(qb + beta)
    dx, dy = x - bx, y - by
    d = math.hypot(dx, dy)
    lo, hi = abs(p.l1 - p.l2) * (1 + 1e-9), (p.l1 + p.l2) * (1 - 1e-9)
    k = min(max(d, lo), hi) / d if d > 0.0 else 1.0
    return bx + k * dx, by + k * dy


class Multisine:
    """Excitation goals g_j(t) = o_j (1 − e^{−t/T}) + w(t) Σ_i a_j sin(ω_i t + φ_ij), w(t) = 1 − e^{−t/R}
    (the schema's ``reference: {kind: multisine}``), with their derivatives in closed form.

    ω_i = 2π f_i, f_i log-spaced over [f_min_hz, f_max_hz] (n_tones); φ_ij uniform from ``seed``.
    """

    def __init__(self, spec: dict):
        n = int(spec.get("n_tones", 8))
        f0, f1 = float(spec.get("f_min_hz", 0.2)), float(spec.get("f_max_hz", 5.0))
        f = np.array([f0]) if n == 1 else f0 * (f1 / f0) ** (np.arange(n) / (n - 1))
        self.omega = 2.0 * math.pi * f
        self.phase = np.random.default_rng(int(spec.get("seed", 0))).uniform(0.0, 2.0 * math.pi, (2, n))
        self.offset = np.radians(np.asarray(spec.get("offset_deg", (30.0, 60.0)), dtype=float))
        self.amp = np.radians(np.asarray(spec.get("amplitude_deg", (1.0, 1.0)), dtype=float))
        self.ramp = float(spec.get("ramp_s", 1.0))

    def goal(self, t: float):
        e, er = math.exp(-t / T_FILTER), math.exp(-t / self.ramp)
        w, dw, ddw = 1.0 - er, er / self.ramp, -er / (self.ramp * self.ramp)
        out = ([], [], [])
        for j in range(2):
            arg = self.omega * t + self.phase[j]
            s = self.amp[j] * float(np.sum(np.sin(arg)))
            ds = self.amp[j] * float(np.sum(self.omega * np.cos(arg)))
            dds = -self.amp[j] * float(np.sum(self.omega ** 2 * np.sin(arg)))
            o = self.offset[j]
            out[0].append(o * (1.0 - e) + w * s)
            out[1].append(o * e / T_FILTER + dw * s + w * ds)
            out[2].append(-o * e / T_FILTER ** 2 + ddw * s + 2.0 * dw * ds + w * dds)
        return tuple(out[0]), tuple(out[1]), tuple(out[2])


class Reference:
    """Reference generator of one problem (§6).

    ``goal(t)`` gives the filtered goal in the problem's coordinates (joint angles, global angles
    or payload position) and ``joint(t, qb, dqb, q1, dq1)`` the joint references r, ṙ, r̈ the laws track.
    """

    def __init__(self, problem: str, params: RigParams, spec: dict | None = None):
        if problem not in STEPS:
            raise ValueError(f"problem {problem!r} is unknown; allowed: {', '.join(STEPS)}")
        self.problem = problem
        self.params = params
        self.channels = STEPS[problem]
        self.final = np.array([ch[1][-1][1] for ch in self.channels])
        self.multisine = Multisine(spec) if spec and spec.get("kind") == "multisine" else None
        if self.multisine is not None:
            if problem == "position_global":
                raise ValueError("a multisine reference applies to the attitude problems only")
            self.final = self.multisine.offset.copy()

    def goal(self, t: float):
        """Filtered goal and its two derivatives, each a 2-tuple."""
        if self.multisine is not None:
            return self.multisine.goal(t)
        (ini1, st1), (ini2, st2) = self.channels
        a, da, dda = filtered_steps(t, ini1, st1)
        b, db, ddb = filtered_steps(t, ini2, st2)
        return (a, b), (da, db), (dda, ddb)

    def joint(self, t: float, qb: float, dqb: float, q1: float, dq1: float, goal=None):
        """Joint references (r, ṙ, r̈) as 2-tuples [rad, rad/s, rad/s²] from the controller's view.

        attitude_global: r1 = rg1 − qb, r2 = rg2 − qb − q1 (§6); r̈ omits q̈b, q̈1 (not measured).
        position_global: inverse kinematics [5.4]–[5.5] of the filtered target; ṙ, r̈ are zero
        (the laws that need them difference r themselves).
        """
        (g1, g2), (dg1, dg2), (ddg1, ddg2) = goal or self.goal(t)
        if self.problem == "attitude_local":
            return (g1, g2), (dg1, dg2), (ddg1, ddg2)
        if self.problem == "attitude_global":
            return (g1 - qb, g2 - qb - q1), (dg1 - dqb, dg2 - dqb - dq1), (ddg1, ddg2)
        try:
            r1, r2 = inverse_kinematics(self.params, g1, g2, qb)
        except ValueError:
            # out of reach from the controller's view of qb (an estimated base angle while the target
            # is the straight-arm pose on the workspace boundary): aim at the reachable point on the
            # ray from the shoulder through the target
            r1, r2 = inverse_kinematics(self.params, *_reachable(self.params, g1, g2, qb), qb)
        return (r1, r2), (0.0, 0.0), (0.0, 0.0)
