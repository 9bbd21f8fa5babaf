"""References of the three control problems (OBM_SPEC §6, chapter 5).

Every step passes through the first-order low-pass filter 1/(T s + 1), T = 0.8 s, evaluated in closed
form (a sum of filtered steps), so the filtered reference and its derivatives are exact at any time.
Joint references are formed from the controller's measurements (encoder or estimated base angle,
encoder q1), as on the rig.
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


class Reference:
    """Reference generator of one problem (§6).

    ``goal(t)`` gives the filtered goal in the problem's coordinates (joint angles, global angles
    or payload position) and ``joint(t, qb, dqb, q1, dq1)`` the joint references r, ṙ, r̈ the laws track.
    """

    def __init__(self, problem: str, params: RigParams):
        if problem not in STEPS:
            raise ValueError(f"problem {problem!r} is unknown; allowed: {', '.join(STEPS)}")
        self.problem = problem
        self.params = params
        self.channels = STEPS[problem]
        self.final = np.array([ch[1][-1][1] for ch in self.channels])

    def goal(self, t: float):
        """Filtered goal and its two derivatives, each a 2-tuple."""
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
