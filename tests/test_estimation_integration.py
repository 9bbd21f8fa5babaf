"""Drift-compensated trapezoidal integration (OBM_SPEC §10 item 5, [7.26]–[7.27]): obm_estimation.integration."""
import numpy as np
import pytest

from obm_estimation import make_estimator
from obm_estimation.integration import DriftCompensatedIntegrator


def _integrate(r, n_m, dt, compensate=True, cap=None):
    r = np.atleast_2d(np.asarray(r, float).T).T
    integ = DriftCompensatedIntegrator(r.shape[1], cap or n_m, dt)
    integ.set_window(n_m)
    return np.array([integ.step(v, compensate).copy() for v in r])


def test_trapezoid_is_exact_for_linear_rate():
    dt = 0.1
    t = np.arange(50) * dt
    I = _integrate(0.3 + 2.0 * t, 10, dt, compensate=False)[:, 0]
    np.testing.assert_allclose(I, 0.3 * t + t**2, atol=1e-12)


def test_compensation_equals_direct_moving_mean():
    dt, n_m = 0.05, 13
    rng = np.random.default_rng(0)
    r = rng.standard_normal((300, 3))
    out = _integrate(r, n_m, dt, cap=40)
    I = np.vstack([np.zeros(3), np.cumsum(0.5 * dt * (r[1:] + r[:-1]), axis=0)])
    for j in (n_m - 1, 100, 299):
        np.testing.assert_allclose(out[j], I[j] - I[j - n_m + 1:j + 1].mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(out[: n_m - 1], I[: n_m - 1], atol=1e-12)   # not enough values yet


def test_window_change_recomputes_exact_sums():
    dt = 0.1
    rng = np.random.default_rng(1)
    r = rng.standard_normal(200)
    integ = DriftCompensatedIntegrator(1, 50, dt)
    integ.set_window(7)
    I = np.concatenate(([0.0], np.cumsum(0.5 * dt * (r[1:] + r[:-1]))))
    for j in range(120):
        integ.step([r[j]])
    integ.set_window(31)
    for j in range(120, 200):
        out = integ.step([r[j]])[0]
    assert out == pytest.approx(I[199] - I[199 - 30:200].mean(), abs=1e-12)


def test_drift_compensation_removes_constant_gyro_bias():
    """Rate = sinusoid of period n_m Δt + constant bias b. Uncompensated, the bias ramps by b·t;
    compensated, what remains is the constant b (n_m − 1) Δt / 2 (causal-mean lag), whatever t."""
    dt, n_m, b = 0.1, 28, np.deg2rad(2.0)
    w = 2 * np.pi / (n_m * dt)
    t = np.arange(1600) * dt
    A = np.deg2rad(10.0)
    rate = A * w * np.cos(w * t)
    q_true = A * np.sin(w * t)
    gain = (w * dt / 2) / np.tan(w * dt / 2)          # trapezoid gain on a sinusoid
    out = _integrate(np.column_stack([rate + b, rate]), n_m, dt)
    raw = _integrate(rate + b, n_m, dt, compensate=False)[:, 0]
    assert raw[-1] - q_true[-1] == pytest.approx(b * t[-1], rel=1e-3)          # 320° of drift
    err_b = out[n_m:, 0] - gain * q_true[n_m:]
    err_0 = out[n_m:, 1] - gain * q_true[n_m:]
    np.testing.assert_allclose(err_b - err_0, b * (n_m - 1) * dt / 2, atol=1e-10)
    assert np.abs(err_0).max() < 1e-12                                        # sinusoid passes through


def test_estimator_with_biased_gyro_does_not_drift():
    dt = 0.1
    t = np.arange(1601) * dt
    w = 2.3
    rng = np.random.default_rng(3)
    q = np.deg2rad(8.0) * np.sin(w * t)
    y = np.deg2rad(8.0) * w * np.cos(w * t) + np.deg2rad(3.0) + np.deg2rad(2.0) * rng.standard_normal(len(t))
    est = make_estimator({}, dt)
    rec = est.run(y)
    k0, n_m = est.comp_start, est.n_m
    lag = np.deg2rad(3.0) * (n_m - 1) * dt / 2                   # bounded offset left by [7.27]
    assert abs(rec["qb_raw"][-1] - q[-1]) < lag + np.deg2rad(3.0)   # vs 3°/s × 160 s = 480° of drift
    for e in (rec["qb"] - q, rec["qb_raw"] - q):
        late, early = e[-400:], e[k0:k0 + 400]
        assert abs(np.mean(late) - np.mean(early)) < np.deg2rad(1.0)       # no growth
        assert np.sqrt(np.mean((late - lag) ** 2)) < np.deg2rad(2.0)
