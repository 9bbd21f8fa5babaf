"""Tests of the reference filters in obm_estimation.bounds (upper bounds of the estimators).

The ship + narrowband-force Kalman filter (``ship_force_kf``) is the upper bound for a
"ship model" estimator; its figures in docs/estimation.md are only meaningful if the filter is
a correct Kalman filter of its model. Checked against independent derivations: Van Loan's Q_d
against quadrature, the filter's covariance against scipy's DARE solution, and the measured error
on data drawn from exactly that model against the covariance.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm, solve_discrete_are

from obm_estimation import bounds as eb

DT = 0.1
D, K, WF, ZF, SF, R, WB = 0.5, 5.0, 3.0, 0.1, 0.05, np.deg2rad(8.0) ** 2, 0.05


def _cont():
    A = np.zeros((5, 5))
    A[0, 1], A[1, 0], A[1, 1], A[1, 2] = 1.0, -K, -D, 1.0
    A[2, 3], A[3, 2], A[3, 3] = 1.0, -WF ** 2, -2 * ZF * WF
    G = np.diag([0.0, 0.0, 0.0, SF, R * DT * WB ** 2])
    return A, G


def test_discretisation_matches_quadrature():
    Phi, Q = eb.ship_force_model(D, K, WF, ZF, SF, R, DT, WB)
    A, G = _cont()
    np.testing.assert_allclose(Phi, expm(A * DT), rtol=1e-12, atol=1e-14)
    Qq, _ = quad_vec(lambda s: expm(A * s) @ G @ expm(A * s).T, 0.0, DT, epsabs=1e-16, epsrel=1e-11)
    np.testing.assert_allclose(Q, Qq, rtol=1e-8, atol=1e-16)


def _simulate(n, seed, Phi, Q):
    rng = np.random.default_rng(seed)
    L = np.linalg.cholesky(Q + 1e-18 * np.eye(5))
    x = np.zeros(5)
    X = np.empty((n, 5))
    for j in range(n):
        if j:
            x = Phi @ x + L @ rng.standard_normal(5)
        X[j] = x
    y = X @ eb.SHIP_FORCE_C + np.sqrt(R) * rng.standard_normal(n)
    return X, y


def test_covariance_matches_dare_and_measured_error():
    Phi, Q = eb.ship_force_model(D, K, WF, ZF, SF, R, DT, WB)
    X, y = _simulate(30000, 7, Phi, Q)
    q, P = eb.ship_force_kf(y, D, K, WF, ZF, SF, R, DT, WB)
    C = eb.SHIP_FORCE_C[:, None]
    Pm = solve_discrete_are(Phi.T, C, Q, np.array([[R]]))          # a-priori steady state
    Pp = Pm - Pm @ C @ C.T @ Pm / (C.T @ Pm @ C + R)               # a-posteriori
    np.testing.assert_allclose(P, Pp, rtol=1e-6, atol=1e-14)
    var = np.mean((q - X[:, 0])[2000:] ** 2)
    # 28000 correlated errors (correlation time a few s): relative sd of var ≈ 4 %; 15 % ≈ 3.5 sd
    assert var == pytest.approx(Pp[0, 0], rel=0.15)
    # negative control: with the force frequency 50 % too high the filter is not consistent (its
    # own P understates the measured error 13×), so the comparison above can fail
    qw, Pw = eb.ship_force_kf(y, D, K, 1.5 * WF, ZF, SF, R, DT, WB)
    assert np.mean((qw - X[:, 0])[2000:] ** 2) > 3.0 * Pw[0, 0]


def test_time_varying_frequency_is_used():
    """wf per sample: a step in wf changes the model from that sample on (not a cached model)."""
    Phi, Q = eb.ship_force_model(D, K, WF, ZF, SF, R, DT, WB)
    _, y = _simulate(400, 3, Phi, Q)
    q1, _ = eb.ship_force_kf(y, D, K, WF, ZF, SF, R, DT, WB)
    wf = np.full(400, WF)
    wf[200:] = 2 * WF
    q2, _ = eb.ship_force_kf(y, D, K, wf, ZF, SF, R, DT, WB)
    np.testing.assert_array_equal(q1[:200], q2[:200])
    assert np.max(np.abs(q1[200:] - q2[200:])) > 1e-4
