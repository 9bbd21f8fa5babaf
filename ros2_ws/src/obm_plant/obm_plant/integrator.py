"""Fixed-step integration of the rig between control samples (OBM_SPEC §5, §2).

Torque is held constant over each control interval (zero-order hold) and the interval is split into
``nsub`` classical Runge–Kutta (RK4) steps of length h = dt/nsub. The base motion is prescribed
(assumption A2), so its samples at the RK4 stage times t0 + k·h/2, k = 0…2·nsub, are passed in.
The choice of RK4 with nsub = 2 at Ts = 0.01 s is the outcome of the convergence study in
``docs/integrator.md`` (``scripts/bench.py`` repeats it as ``integrator_max_error_rad``).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .dynamics import k_forward

_JIT = dict(cache=True)


@nb.njit(**_JIT)
def k_rk4_interval(p, x, tau1, tau2, qb, dqb, ddqb, h, nsub):
    """Advance x = [q1, q2, q̇1, q̇2] by nsub RK4 steps of length h under constant torque.

    ``qb``, ``dqb``, ``ddqb`` hold the base at the stage times t0 + k h/2, k = 0…2 nsub.
    """
    q1, q2, v1, v2 = x[0], x[1], x[2], x[3]
    for i in range(nsub):
        j = 2 * i
        a1, a2 = k_forward(p, q1, q2, v1, v2, qb[j], dqb[j], ddqb[j], tau1, tau2)
        k1q1, k1q2, k1v1, k1v2 = v1, v2, a1, a2
        hh = 0.5 * h
        b1, b2 = k_forward(p, q1 + hh * k1q1, q2 + hh * k1q2, v1 + hh * k1v1, v2 + hh * k1v2,
                           qb[j + 1], dqb[j + 1], ddqb[j + 1], tau1, tau2)
        k2q1, k2q2, k2v1, k2v2 = v1 + hh * k1v1, v2 + hh * k1v2, b1, b2
        c1, c2 = k_forward(p, q1 + hh * k2q1, q2 + hh * k2q2, v1 + hh * k2v1, v2 + hh * k2v2,
                           qb[j + 1], dqb[j + 1], ddqb[j + 1], tau1, tau2)
        k3q1, k3q2, k3v1, k3v2 = v1 + hh * k2v1, v2 + hh * k2v2, c1, c2
        d1, d2 = k_forward(p, q1 + h * k3q1, q2 + h * k3q2, v1 + h * k3v1, v2 + h * k3v2,
                           qb[j + 2], dqb[j + 2], ddqb[j + 2], tau1, tau2)
        k4q1, k4q2, k4v1, k4v2 = v1 + h * k3v1, v2 + h * k3v2, d1, d2
        s = h / 6.0
        q1 += s * (k1q1 + 2.0 * k2q1 + 2.0 * k3q1 + k4q1)
        q2 += s * (k1q2 + 2.0 * k2q2 + 2.0 * k3q2 + k4q2)
        v1 += s * (k1v1 + 2.0 * k2v1 + 2.0 * k3v1 + k4v1)
        v2 += s * (k1v2 + 2.0 * k2v2 + 2.0 * k3v2 + k4v2)
    out = np.empty(4)
    out[0], out[1], out[2], out[3] = q1, q2, v1, v2
    return out


def stage_times(t0, dt: float, nsub: int) -> np.ndarray:
    """RK4 stage times t0 + k·h/2, k = 0…2·nsub, h = dt/nsub [s] (t0 scalar, or an array: one row each)."""
    return np.add.outer(t0, np.arange(2 * nsub + 1) * (0.5 * dt / nsub))


def base_stages(motion, t0, dt: float, nsub: int):
    """Base (qb, q̇b, q̈b) at the stage times of the interval(s) starting at t0.

    The last stage of an interval takes the profile's left limit, so a jump at the interval's end
    (the velocity jump at the onset) stays out of the interval and RK4 keeps its order.
    """
    times = stage_times(t0, dt, nsub)
    qb, dqb, ddqb = (np.array(a, dtype=float) for a in motion.profile(times))
    lqb, ldqb, lddqb = motion.profile(times[..., -1], left=True)
    qb[..., -1], dqb[..., -1], ddqb[..., -1] = lqb, ldqb, lddqb
    return qb, dqb, ddqb
