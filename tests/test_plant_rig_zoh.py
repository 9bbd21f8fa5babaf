"""obm_plant.zoh.advance_segments (the realtime zero-order hold of the plant node) against a
hand-integrated reference: an RK4 written here with the step counts the realtime path must take,
and scipy's DOP853 at tight tolerance on the same piecewise-constant torque."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from obm_plant.dynamics import forward_dynamics
from obm_plant.base_motion import make_base_motion
from obm_plant.params import load_rig_params
from obm_plant.plant import Plant
from obm_plant.zoh import advance_segments

# irregular arrival intervals [s] and the torque held from each arrival [N m]; one empty interval
SEGMENTS = [(0.0123, (0.05, 0.004)), (0.0, (9.0, 9.0)), (0.0077, (-0.03, 0.01)), (0.0101, (0.0, -0.008)),
            (0.0049, (0.12, 0.0))]
H_MAX = 0.005
T0 = 1.0


def _rhs(p, base):
    def f(t, x):
        qb, dqb, ddqb = base.profile(t)
        ddq = forward_dynamics(p, x[:2], x[2:], qb, dqb, ddqb, f.tau)
        return np.concatenate([x[2:], ddq])
    return f


def _plant():
    p = load_rig_params()
    base = make_base_motion("double", onset=0.0)
    return p, base, Plant(p, base, substeps=2, q0=(0.3, -0.2), dq0=(0.5, -1.0), t0=T0)


def _rk4(f, t, x, dt, n):
    h = dt / n
    for _ in range(n):
        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        x, t = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), t + h
    return x


def test_segments_take_ceil_steps_and_hold_each_torque():
    p, base, plant = _plant()
    advance_segments(plant, SEGMENTS, H_MAX)
    f = _rhs(p, base)
    x, t = np.array([0.3, -0.2, 0.5, -1.0]), T0
    steps = []
    for dt, tau in SEGMENTS:
        if dt > 0:
            f.tau = tau
            n = math.ceil(dt / H_MAX - 1e-9)
            steps.append(n)
            x, t = _rk4(f, t, x, dt, n), t + dt
    assert steps == [3, 2, 3, 1]
    np.testing.assert_allclose(plant.x, x, rtol=0, atol=1e-12)
    assert plant.t == pytest.approx(T0 + sum(dt for dt, _ in SEGMENTS), abs=1e-15)


def test_segments_agree_with_a_tight_ode_solution():
    p, base, _ = _plant()
    f = _rhs(p, base)
    x, t = np.array([0.3, -0.2, 0.5, -1.0]), T0
    for dt, tau in SEGMENTS:
        if dt > 0:
            f.tau = tau
            x = solve_ivp(f, (t, t + dt), x, method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
            t += dt
    err = []
    for h_max in (H_MAX, H_MAX / 2):
        _, _, plant = _plant()
        advance_segments(plant, SEGMENTS, h_max)
        err.append(np.max(np.abs(plant.x - x)))
    assert err[0] < 5e-7                       # RK4 at h ≤ 5 ms
    assert err[1] < err[0] / 10                # fourth order: halving h divides the error by ~16
    # the torques matter: holding the first torque throughout gives a different state
    _, _, other = _plant()
    advance_segments(other, [(sum(dt for dt, _ in SEGMENTS), SEGMENTS[0][1])], H_MAX)
    assert np.max(np.abs(other.x - plant.x)) > 1e-5
