"""FFT harmonic model (OBM_SPEC §10 item 1, [7.1]–[7.6]): obm_estimation.fft_model."""
import numpy as np
import pytest
from scipy.linalg import expm

from obm_estimation.fft_model import HarmonicModel, detection_threshold, identify_modes, initial_conditions

DT, NW = 0.1, 112                       # Table 7.3: Δt = 0.1 s, T_FFT = 11.2 s
DW = 2 * np.pi / (NW * DT)              # bin spacing [rad/s]


def _signal(a, w, phi, t):
    return np.sin(np.multiply.outer(t, w) + phi) @ a


def test_on_bin_sinusoids_are_identified_exactly():
    k = np.array([4, 7, 9, 13, 20])
    a = np.array([0.30, 0.21, 0.12, 0.08, 0.05])
    w, phi = k * DW, np.array([0.3, 2.0, 4.0, 5.5, 1.0])
    t = np.arange(NW) * DT
    m = identify_modes(_signal(a, w, phi, t), DT, 5)
    np.testing.assert_allclose(m.a, a, rtol=1e-10)
    np.testing.assert_allclose(m.w, w, rtol=1e-12)
    np.testing.assert_allclose(np.mod(m.phi - phi + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-10)
    assert m.omega_max == pytest.approx(w[0])
    # the model predicts the signal beyond the window (periodic in the window)
    t2 = np.arange(NW, 3 * NW) * DT
    np.testing.assert_allclose(m.signal(t2), _signal(a, w, phi, t2), atol=1e-10)


def test_off_bin_and_noisy_identification_within_stated_tolerance():
    """Off-bin: frequency within half a bin, amplitude within the rectangular-window scalloping
    loss (≥ 0.63), phase error ≤ π/2 · (offset in bins) + noise; noise σ = 8°/s as in the study."""
    rng = np.random.default_rng(4)
    a = np.array([np.deg2rad(20.0), np.deg2rad(9.0)])
    w = np.array([4.3 * DW, 11.8 * DW])
    phi = np.array([1.0, 2.5])
    t = np.arange(NW) * DT
    y = _signal(a, w, phi, t) + np.deg2rad(8.0) * rng.standard_normal(NW)
    m = identify_modes(y, DT, 2)
    assert np.all(np.abs(m.w - w) <= 0.5 * DW + 1e-12)
    assert np.all(m.a / a > 0.63) and np.all(m.a / a < 1.15)
    # with two bins per off-bin peak (n = 4) the model fits the window down to about the noise
    res = y - identify_modes(y, DT, 4).signal(t)
    assert np.std(res) < 1.3 * np.deg2rad(8.0)


def test_transition_is_matrix_exponential_and_states_are_consistent():
    m = HarmonicModel(np.array([0.2, 0.1]), np.array([2.2, 5.1]), np.array([0.4, 1.7]))
    np.testing.assert_allclose(m.transition(DT), expm(m.A() * DT), atol=1e-13)
    t = np.linspace(0, 3, 31)
    X = m.states(t)
    np.testing.assert_allclose((m.C() @ X.T).ravel(), m.signal(t), atol=1e-14)
    # propagating the state by Ā reproduces the analytic state at later samples
    np.testing.assert_allclose(m.transition(0.1) @ X[0], X[1], atol=1e-13)
    # ẋ_1 = x_2 per mode: derivative of the first component
    h = 1e-6
    d = (m.states(t + h) - m.states(t - h)) / (2 * h)
    np.testing.assert_allclose(d[:, 0::2], X[:, 1::2], atol=1e-7)
    # shifting the origin keeps the signal
    np.testing.assert_allclose(m.shifted(1.3).signal(t), m.signal(t + 1.3), atol=1e-13)


def test_initial_conditions_match_independent_computation():
    rng = np.random.default_rng(1)
    a, w, phi = np.array([0.3, 0.1]), np.array([5, 12]) * DW, np.array([0.5, 1.5])
    t = np.arange(NW) * DT
    y = _signal(a, w, phi, t) + 0.05 * rng.standard_normal(NW)
    m = identify_modes(y, DT, 2)
    m0, x0, P0, R = initial_conditions(m, y, DT)
    # x0 = model state at the first sample after the window
    X_next = np.column_stack([m.a[0] * np.sin(m.w[0] * NW * DT + m.phi[0]),
                              m.w[0] * m.a[0] * np.cos(m.w[0] * NW * DT + m.phi[0])]).ravel()
    np.testing.assert_allclose(x0[:2], X_next, atol=1e-12)
    # P0 = sample covariance; for on-bin modes ≈ diag(a²/2, ω²a²/2)
    X = m.states(t)
    np.testing.assert_allclose(P0, np.cov(X.T), atol=1e-14)
    np.testing.assert_allclose(np.diag(P0)[:2], [m.a[0] ** 2 / 2, (m.w[0] * m.a[0]) ** 2 / 2], rtol=0.02)
    # R ≈ noise variance (0.05²) reduced by the 2 of 55 fitted bins
    assert R == pytest.approx(0.05**2, rel=0.3)


def test_no_dominant_mode_for_rest_and_false_alarm_rate():
    assert identify_modes(np.zeros(NW), DT, 5) is None
    rng = np.random.default_rng(7)
    hits = sum(identify_modes(0.14 * rng.standard_normal(NW), DT, 5, p_fa=0.05) is not None for _ in range(600))
    assert 0.015 < hits / 600 < 0.10            # detector calibrated to p_fa = 0.05 on white noise
    # a clear sinusoid in the same noise is detected
    t = np.arange(NW) * DT
    assert identify_modes(0.14 * rng.standard_normal(NW) + 0.3 * np.sin(6 * DW * t), DT, 5) is not None
    # κ formula: K e^{-κ} ≈ p_fa for small p_fa
    assert detection_threshold(55, 0.01) == pytest.approx(np.log(55 / 0.01), abs=0.01)
    with pytest.raises(ValueError):
        identify_modes(np.ones(8), DT, 5)
