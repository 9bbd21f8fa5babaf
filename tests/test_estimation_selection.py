"""Selective combination (OBM_SPEC §10 item 4, [7.22]–[7.25] and the fallback Note): obm_estimation.selection."""
import numpy as np
import pytest
from scipy.stats import chi2

from obm_estimation.fft_model import HarmonicModel
from obm_estimation.filters import FilterBank
from obm_estimation.selection import SelectiveCombiner

DT, W0, A0, PHI0, SIG = 0.1, 2.2, 0.3, 0.4, 0.14
N_M = int(round(2 * np.pi / (W0 * DT)))          # 29 samples


def _run(freq_factor, seed, K=400, record=False):
    m = HarmonicModel(np.array([A0]), np.array([W0]), np.array([PHI0]))
    rng = np.random.default_rng(seed)
    t = np.arange(K) * DT
    y = A0 * np.sin(W0 * freq_factor * t + PHI0) + SIG * rng.standard_normal(K)
    bank = FilterBank(1, 10)
    bank.reset(m.transition_blocks(DT), m.states(0.0), np.cov(m.states(np.arange(-112, 0) * DT).T), SIG**2)
    sel = SelectiveCombiner(bank.n_filters, 112)
    sel.reset(N_M)
    masks, innov, outs, s_hist, nu2_hist, rates = [], [], [], [], [], []
    for v in y:
        bank.step(v)
        out = sel.step(bank)
        masks.append(out[1])
        if record:
            innov.append(bank.innov.copy())
            s_hist.append(bank.s_prior.copy())
            nu2_hist.append(sel.mean_sq_innovation().copy())
            rates.append(bank.rate_post.copy())
            outs.append(out)
    return np.array(masks), bank, sel, (np.array(innov), np.array(s_hist), np.array(nu2_hist), np.array(rates), outs)


def test_kalman_selected_on_its_own_model_and_rejected_when_frequency_moves():
    kal = 10
    frac_match = [(((_run(1.0, s)[0][50:]) >> kal) & 1).mean() for s in range(8)]
    # innovations of the matched Kalman filter are white with variance C P Cᵀ + R, so the test
    # ν̄² ≤ C P Cᵀ + R passes with probability P(χ²_n ≤ n), n = n_m samples
    expected = chi2.cdf(N_M, N_M)
    assert np.mean(frac_match) == pytest.approx(expected, abs=0.08)
    assert min(frac_match) > 0.35
    frac_moved = [(((_run(1.3, s)[0][50:]) >> kal) & 1).mean() for s in range(8)]
    assert max(frac_moved) < 0.02
    # the β = 0 filter (no covariance reduction) keeps being selected
    assert all(((_run(1.3, s)[0][50:]) & 1).mean() > 0.95 for s in range(3))


def test_running_mean_and_combination_match_direct_computation():
    masks, bank, sel, (innov, s_hist, nu2, rates, outs) = _run(1.1, 5, K=120, record=True)
    R = bank.R
    for k in (10, 28, 29, 60, 119):
        lo = max(0, k - N_M + 1)
        direct = np.mean(innov[lo:k + 1] ** 2, axis=0)
        np.testing.assert_allclose(nu2[k], direct, rtol=1e-12)
        sel_direct = nu2[k] <= s_hist[k] + R                    # α ≥ α̂
        alpha, alpha_hat = s_hist[k] / (s_hist[k] + R), (nu2[k] - R) / nu2[k]
        np.testing.assert_array_equal(sel_direct, alpha >= alpha_hat - 1e-15)
        r, mask, fb, nact = outs[k]
        if sel_direct.any():
            assert mask == sum(1 << f for f in np.flatnonzero(sel_direct)) and not fb
            assert r == pytest.approx(rates[k][sel_direct].mean(), rel=1e-12)
        assert nact == 11


def test_fallback_picks_smallest_alpha_hat_minus_alpha():
    m = HarmonicModel(np.array([A0]), np.array([W0]), np.array([PHI0]))
    bank = FilterBank(1, 10)
    P0 = np.diag([1e-4, 1e-4])
    bank.reset(m.transition_blocks(DT), m.states(0.0), P0, SIG**2)
    sel = SelectiveCombiner(bank.n_filters, 50)
    sel.reset(5)
    for v in (5.0, -5.0, 5.0):               # innovations far beyond anything predicted
        bank.step(v)
        r, mask, fb, nact = sel.step(bank)
    assert fb and bin(mask).count("1") == 1
    nu2 = sel.mean_sq_innovation()
    gap = SIG**2 / (bank.s_prior + SIG**2) - SIG**2 / nu2      # α̂ − α
    assert np.all(nu2 > bank.s_prior + SIG**2)                  # nobody passes
    best = int(np.argmin(gap))
    assert mask == 1 << best and r == bank.rate_post[best]


def test_inactive_filters_are_never_selected():
    m = HarmonicModel(np.array([A0]), np.array([W0]), np.array([PHI0]))
    bank = FilterBank(1, 3)
    bank.reset(m.transition_blocks(DT), m.states(0.0), np.eye(2) * 0.01, SIG**2)
    sel = SelectiveCombiner(4, 20)
    sel.reset(10)
    bank.active[[0, 2]] = False
    for v in np.linspace(0, 0.2, 15):
        bank.step(v)
        r, mask, fb, nact = sel.step(bank)
        assert mask & 0b0101 == 0 and nact == 2
    bank.active[:] = False
    bank.step(0.1)
    r, mask, fb, nact = sel.step(bank)
    assert nact == 0 and mask == 0 and np.isnan(r)
    with pytest.raises(ValueError):
        sel.reset(21)
