"""Ship-roll base motion (OBM_SPEC §4, [7.28]–[7.29]): obm_plant.ship_roll."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from obm_plant.oscillation import bretschneider_components
from obm_plant.ship_roll import (CASES, DEFAULT_FREQ_PROFILE, PERIOD_EDGES, SHIP_MODELS, WAVE_MODELS,
                                 FrequencyProfile, make_ship_roll)

T = np.arange(0.0, 160.0 + 1e-9, 0.01)


def _period_peaks(q):
    d = np.rad2deg(np.abs(q))
    return [d[(T >= a) & (T < b)].max() for a, b in zip(PERIOD_EDGES[:-1], PERIOD_EDGES[1:])]


def test_bretschneider_amplitudes_match_spec_note():
    A, w, _ = bretschneider_components(0)
    d = np.rad2deg(A)
    assert d.min() == pytest.approx(0.753, abs=0.005) and d.max() == pytest.approx(1.813, abs=0.005)
    assert d.sum() == pytest.approx(15.5, abs=0.05)
    assert w[0] == pytest.approx(0.2 * np.pi) and w[-1] == pytest.approx(0.4 * np.pi)


def test_frequency_profile_integral_is_exact():
    fp = FrequencyProfile(DEFAULT_FREQ_PROFILE)
    # hand integral of the default profile: 40·1, ramp 40→60 gives 30, 60→100 gives 80, ...
    assert fp.integral(40.0) == pytest.approx(40.0)
    assert fp.integral(50.0) == pytest.approx(40.0 + 10.0 + 0.5 * 0.5 * 10.0)
    assert fp.integral(160.0) == pytest.approx(40 + 30 + 80 + 30 + 40)
    assert fp.integral(170.0) == pytest.approx(230.0)           # held ×1 after the last point
    tt = np.linspace(0, 160, 32001)
    num = np.concatenate(([0.0], np.cumsum(0.5 * (fp(tt[1:]) + fp(tt[:-1])) * np.diff(tt))))
    assert np.max(np.abs(fp.integral(tt) - num)) < 1e-9


def test_case_a1_rolls_as_the_spec_note_says():
    for seed in (0, 1):
        q, _, _ = make_ship_roll("A1", seed=seed).profile(T)
        p = _period_peaks(q)
        assert 8.0 < p[0] < 14.0 and 8.0 < p[4] < 14.0, p          # about ±10° in periods 1 and 5
        assert 0.5 < p[2] < 2.0, p                                  # about ±1° in period 3


def test_model2_soft_spring_rolls_most_hard_spring_least():
    for seed in (0, 1, 2):
        rms = {c: np.sqrt(np.mean(make_ship_roll(c, seed=seed).profile(T)[0] ** 2)) for c in ("A2", "B2", "C2")}
        assert rms["C2"] > rms["A2"] > rms["B2"], (seed, rms)


def test_trajectory_matches_independent_ode_solution():
    """RK4 + Hermite vs scipy's DOP853 on [7.29] with the phase integrated numerically."""
    m = make_ship_roll("C1", duration=70.0, seed=3)
    A, w, phi = bretschneider_components(3)
    G_w, G_A = WAVE_MODELS["1"]
    c = SHIP_MODELS["C"]
    fp = FrequencyProfile(DEFAULT_FREQ_PROFILE)

    def rhs(t, z):
        th = z[2] * G_w * w + phi
        f = np.sum(G_A * A * np.sin(th))
        return [z[1], f - 0.5 * z[1] - 5.0 * z[0] - c * z[0] ** 3, float(fp(t))]

    tt = np.array([3.3, 17.77, 45.01, 52.5, 69.9])
    sol = solve_ivp(rhs, (0, 70.0), [0.0, 0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-12, t_eval=tt)
    q, dq, ddq = m.profile(tt)
    assert np.max(np.abs(q - sol.y[0])) < 2e-6
    assert np.max(np.abs(dq - sol.y[1])) < 2e-5
    ddq_ref = np.array([rhs(t, z)[1] for t, z in zip(tt, sol.y.T)])
    assert np.max(np.abs(ddq - ddq_ref)) < 1e-4


def test_profile_outputs_are_mutually_consistent():
    m = make_ship_roll("B1", duration=30.0, seed=1)
    t = np.linspace(1.0, 29.0, 2001)
    h = 1e-4
    q, dq, ddq = m.profile(t)
    qp, dqp, _ = m.profile(t + h)
    qm, dqm, _ = m.profile(t - h)
    assert np.max(np.abs((qp - qm) / (2 * h) - dq)) < 1e-5
    assert np.max(np.abs((dqp - dqm) / (2 * h) - ddq)) < 2e-3 * max(1.0, np.abs(ddq).max())


def test_onset_scalar_and_limits():
    m0 = make_ship_roll("A2", duration=20.0, seed=0)
    m = make_ship_roll("A2", duration=20.0, seed=0, onset=4.0)
    assert m.profile(3.99) == (0.0, 0.0, 0.0)
    assert m.profile(4.0, left=True) == (0.0, 0.0, 0.0)
    q, dq, ddq = m.profile(4.0)
    assert q == 0.0 and dq == 0.0 and ddq == pytest.approx(m.force(0.0)) and ddq != 0.0
    assert isinstance(m.profile(5.0)[0], float)
    np.testing.assert_allclose(m.profile(4.0 + np.array([0.5, 7.25]))[0], m0.profile(np.array([0.5, 7.25]))[0])
    with pytest.raises(ValueError, match="beyond"):
        m.profile(24.5)
    with pytest.raises(ValueError, match="allowed"):
        make_ship_roll("D1")
    assert set(CASES) == {"A1", "A2", "B1", "B2", "C1", "C2"}
