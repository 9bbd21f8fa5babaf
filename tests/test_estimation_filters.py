"""Kalman / H∞ filter bank (OBM_SPEC §10 items 2–3, [7.7]–[7.21]): obm_estimation.filters."""
import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from obm_estimation.fft_model import HarmonicModel
from obm_estimation.filters import FilterBank, betas, hinf_reference, kalman_reference

DT = 0.1


def _setup(seed=0, mismatch=1.0, K=300):
    """A 3-mode model, data from a slightly different signal (frequencies × mismatch) plus noise."""
    rng = np.random.default_rng(seed)
    m = HarmonicModel(np.array([0.3, 0.15, 0.05]), np.array([2.2, 3.4, 6.0]), np.array([0.2, 1.1, 2.0]))
    t = np.arange(K) * DT
    R = 0.14**2
    y = np.sin(np.multiply.outer(t, m.w * mismatch) + m.phi) @ m.a + np.sqrt(R) * rng.standard_normal(K)
    tw = np.arange(-112, 0) * DT
    P0 = np.cov(m.states(tw).T)
    x0 = m.states(0.0) + 0.02 * rng.standard_normal(6)
    return m, y, x0, P0, R


def _run_bank(m, y, x0, P0, R, N=10):
    bank = FilterBank(m.n, N)
    bank.reset(m.transition_blocks(DT), x0, P0, R)
    rate = np.empty((len(y), N + 1))
    Ps = np.empty((len(y) + 1, N + 1, 2 * m.n, 2 * m.n))
    Ps[0] = bank.P
    for k, v in enumerate(y):
        assert bank.step(v) == 0
        rate[k] = bank.rate_post
        Ps[k + 1] = bank.P
    return rate, Ps, bank


def test_betas():
    np.testing.assert_allclose(betas(10), (np.arange(11) / 10) ** 2)
    assert betas(10)[-1] == 1.0 and betas(10)[0] == 0.0


def test_beta_one_equals_kalman_and_filterpy_to_machine_precision():
    m, y, x0, P0, R = _setup(mismatch=1.02)
    A, C = m.transition(DT), m.C()
    rate_b, Ps_b, _ = _run_bank(m, y, x0, P0, R)
    rate_h, _, Ps_h, _ = hinf_reference(A, C, x0, P0, R, 1.0, y)
    rate_k, Ps_k = kalman_reference(A, C, x0, P0, R, y)
    kf = KalmanFilter(dim_x=6, dim_z=1)
    kf.x, kf.P, kf.F, kf.H = x0.reshape(6, 1).copy(), P0.copy(), A, C
    kf.R, kf.Q = np.array([[R]]), np.zeros((6, 6))
    rate_f = np.empty(len(y))
    for k, v in enumerate(y):
        kf.update(v)
        rate_f[k] = (C @ kf.x).item()
        kf.predict()
    scale = np.abs(rate_k).max()
    assert np.max(np.abs(rate_h - rate_k)) < 1e-12 * scale      # printed H∞ recursion at β = 1 ≡ Kalman
    assert np.max(np.abs(rate_b[:, -1] - rate_k)) < 1e-12 * scale
    assert np.max(np.abs(rate_f - rate_k)) < 1e-10 * scale      # filterpy (Joseph form) agrees
    pscale = np.abs(Ps_k).max()
    assert np.max(np.abs(Ps_h - Ps_k)) < 1e-12 * pscale
    assert np.max(np.abs(Ps_b[:, -1] - Ps_k)) < 1e-12 * pscale
    assert np.max(np.abs(kf.P - Ps_k[-1])) < 1e-9 * np.abs(Ps_k[-1]).max()
    # the Kalman filter filters: far less noisy than the raw measurement on matched data
    m1, y1, x1, P1, R1 = _setup(mismatch=1.0)
    rk, _ = kalman_reference(m1.transition(DT), m1.C(), x1, P1, R1, y1)
    clean = np.sin(np.multiply.outer(np.arange(len(y1)) * DT, m1.w) + m1.phi) @ m1.a
    assert np.std((rk - clean)[100:]) < 0.3 * np.sqrt(R1)


@pytest.mark.parametrize("beta_index", [0, 3, 7, 9])
def test_bank_matches_printed_hinf_recursion(beta_index):
    m, y, x0, P0, R = _setup(seed=2, mismatch=0.97)
    rate_b, Ps_b, bank = _run_bank(m, y, x0, P0, R)
    beta = bank.beta[beta_index]
    rate_h, _, Ps_h, emin = hinf_reference(m.transition(DT), m.C(), x0, P0, R, beta, y)
    assert np.max(np.abs(rate_b[:, beta_index] - rate_h)) < 1e-10 * np.abs(rate_h).max()
    assert np.max(np.abs(Ps_b[:, beta_index] - Ps_h)) < 1e-10 * np.abs(Ps_h).max()


def _information_form(Abar, C, x0, P0, R, beta, ys):
    """Independent oracle for β ≤ 1: the H∞ recursion [7.18]–[7.21] in information form,
    Y = P⁻¹:  Y⁺ = Āᵀ⁻¹ (Y + (β/R) CᵀC) Ā⁻¹  (because P Ψ⁻¹ = (P⁻¹ + (β/R) CᵀC)⁻¹),
    gain (Y + CᵀC/R)⁻¹ Cᵀ/R  (matrix inversion lemma form of P Cᵀ (C P Cᵀ + R)⁻¹); linear
    systems solved by scipy, no explicit inverse."""
    from scipy.linalg import solve
    C = C.reshape(1, -1)
    Y, x = solve(P0, np.eye(len(x0)), assume_a="pos"), np.array(x0, float)
    rates, Ps = [], [P0]
    for y in ys:
        gain = solve(Y + C.T @ C / R, C.T / R).ravel()
        x = x + gain * (y - (C @ x).item())
        rates.append((C @ x).item())
        Z = Y + (beta / R) * C.T @ C
        Y = solve(Abar.T, solve(Abar.T, Z.T).T)              # Āᵀ⁻¹ Z Ā⁻¹ (Z symmetric)
        Y = 0.5 * (Y + Y.T)
        x = Abar @ x
        Ps.append(np.linalg.inv(Y))
    return np.array(rates), np.array(Ps)


@pytest.mark.parametrize("beta_index", [0, 2, 5, 8])
def test_bank_below_beta_one_matches_independent_information_form(beta_index):
    m, y, x0, P0, R = _setup(seed=4, mismatch=1.03)
    rate_b, Ps_b, bank = _run_bank(m, y, x0, P0, R)
    beta = bank.beta[beta_index]
    assert beta < 1.0
    rate_i, Ps_i = _information_form(m.transition(DT), m.C(), x0, P0, R, beta, y)
    assert np.max(np.abs(rate_b[:, beta_index] - rate_i)) < 1e-8 * np.abs(rate_i).max()
    assert np.max(np.abs(Ps_b[:, beta_index] - Ps_i)) < 1e-8 * np.abs(Ps_i).max()
    # and β < 1 really differs from the Kalman filter (β = 1) on this mismatched data
    assert np.max(np.abs(rate_b[:, beta_index] - rate_b[:, -1])) > 1e-4 * np.abs(rate_i).max()


def test_beta_below_one_covariances_stay_positive_definite():
    m, y, x0, P0, R = _setup(seed=3, mismatch=1.05, K=1500)
    rate_b, Ps_b, bank = _run_bank(m, y, x0, P0, R)
    assert bank.active.all()
    for f in range(bank.n_filters - 1):
        e = np.linalg.eigvalsh(Ps_b[:, f])
        assert e.min() > 0.0
        _, _, _, emin = hinf_reference(m.transition(DT), m.C(), x0, P0, R, bank.beta[f], y[:300])
        assert emin.min() > 0.0                          # existence: Ψ_k P_k⁻¹ ≻ 0
    # smaller β keeps a larger covariance (less trust in the model): C P Cᵀ decreases with β
    s = np.einsum("fij,i,j->f", Ps_b[-1], m.C()[0], m.C()[0])
    assert np.all(np.diff(s) < 0)


def test_bad_covariance_drops_filter_instead_of_crashing():
    m, y, x0, P0, R = _setup()
    bank = FilterBank(m.n, 10)
    bank.reset(m.transition_blocks(DT), x0, P0, R)
    bank.P[4] = -np.eye(6)                 # violates P ≻ 0
    bank.P[7, 0, 0] = np.nan               # non-finite
    dropped = bank.step(y[0])
    assert dropped == (1 << 4) | (1 << 7)
    assert not bank.active[4] and not bank.active[7] and bank.active.sum() == 9
    assert np.isnan(bank.rate_post[4]) and np.isfinite(bank.rate_post[0])
    assert bank.step(y[1]) == 0            # already dropped: not reported twice


def test_missing_sample_is_time_update_only():
    m, y, x0, P0, R = _setup()
    bank = FilterBank(m.n, 4)
    bank.reset(m.transition_blocks(DT), x0, P0, R)
    A = m.transition(DT)
    bank.step(np.nan)
    np.testing.assert_allclose(bank.x[2], A @ x0, atol=1e-14)
    np.testing.assert_allclose(bank.P[2], A @ P0 @ A.T, atol=1e-14)
    assert np.all(np.isnan(bank.innov))
