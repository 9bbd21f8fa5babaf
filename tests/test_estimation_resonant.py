"""Adaptive multi-resonator Kalman estimator (issue 15): obm_estimation.resonant, method 'resonant'."""
import math

import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm, solve_discrete_are, solve_discrete_lyapunov

from obm_estimation import make_estimator
from obm_estimation.resonant import (ResonantConfig, ResonantEstimator, ResonantKF, rate_psd_basis,
                                     resonator_blocks, stationary_cov)
from obm_plant.sensors import RateGyro
from obm_plant.ship_roll import CASES, make_ship_roll

DT = 0.1


# --- model blocks against independent derivations --------------------------------------------------
def test_van_loan_blocks_match_quadrature():
    w, z = np.array([1.3, 4.0]), 0.12
    Phi, Q1 = resonator_blocks(w, z, DT)
    for i, wi in enumerate(w):
        A = np.array([[0.0, 1.0], [-wi * wi, -2 * z * wi]])
        B = np.array([[0.0], [1.0]])
        assert np.allclose(Phi[i], expm(A * DT), atol=1e-13)
        Q, _ = quad_vec(lambda s: expm(A * s) @ B @ B.T @ expm(A * s).T, 0.0, DT, epsabs=1e-14)
        assert np.allclose(Q1[i], Q, rtol=1e-8, atol=1e-14)


def test_rate_psd_integrates_to_lyapunov_variance():
    """(1/π)∫₀^{π/Δt} S(ω) dω equals the rate variance of the discrete Lyapunov solution (scipy)."""
    Phi, Q1 = resonator_blocks(np.array([0.9, 2.5, 7.0]), 0.08, DT)
    w = np.linspace(0.0, np.pi / DT, 400001)
    G = rate_psd_basis(Phi, Q1, DT, w)
    for i in range(3):
        X = solve_discrete_lyapunov(Phi[i], Q1[i])
        assert np.trapezoid(G[:, i], w) / np.pi == pytest.approx(X[1, 1], rel=1e-5)
        assert np.allclose(stationary_cov(Phi[i:i + 1], Q1[i:i + 1])[0], X, rtol=1e-10)


# --- Kalman filter on data that is exactly its model ------------------------------------------------
def _exact_model_run(n=40000, seed=7):
    w = np.array([1.6, 3.0, 5.5])
    Phi, Q1 = resonator_blocks(w, 0.1, DT)
    s = np.array([0.02, 0.05, 0.03])
    R = np.deg2rad(8.0) ** 2
    wb = 0.05
    kf = ResonantKF(Phi, Q1, DT, wb)
    kf.set_model(s, R)
    rng = np.random.default_rng(seed)
    Lq = [np.linalg.cholesky(Q1[i] * s[i]) for i in range(3)]
    x = np.zeros(7)
    err = np.empty(n)
    var = np.empty(n)
    for k in range(n):
        for i in range(3):
            x[2 * i:2 * i + 2] = Phi[i] @ x[2 * i:2 * i + 2] + Lq[i] @ rng.standard_normal(2)
        x[6] += math.sqrt(kf.qbias) * rng.standard_normal()
        y = x[1] + x[3] + x[5] + x[6] + math.sqrt(R) * rng.standard_normal()
        kf.step(y, True)
        err[k] = kf.qb - (x[0] + x[2] + x[4])
        var[k] = kf.sigma_qb() ** 2
    return kf, Phi, Q1, s, R, err, var


def test_covariance_is_the_riccati_solution_and_the_measured_error():
    kf, Phi, Q1, s, R, err, var = _exact_model_run()
    # steady-state a-priori covariance from scipy's DARE (independent of the filter's recursion)
    F = np.zeros((7, 7))
    Q = np.zeros((7, 7))
    for i in range(3):
        F[2 * i:2 * i + 2, 2 * i:2 * i + 2] = Phi[i]
        Q[2 * i:2 * i + 2, 2 * i:2 * i + 2] = Q1[i] * s[i]
    F[6, 6] = 1.0
    Q[6, 6] = kf.qbias
    C = np.array([[0, 1, 0, 1, 0, 1, 1.0]])
    Pm = solve_discrete_are(F.T, C.T, Q, np.array([[R]]))
    Pp = Pm - Pm @ C.T @ C @ Pm / (C @ Pm @ C.T + R)        # a-posteriori
    assert np.allclose(kf.P, Pp, rtol=1e-6, atol=1e-12 * np.abs(Pp).max())
    ca = np.array([1, 0, 1, 0, 1, 0, 0.0])
    sig2 = float(ca @ Pp @ ca)
    # measured error: zero mean, variance = the Riccati value (40000 correlated samples: the
    # correlation time of the error is ~1/(ζω_min) = 6 s = 60 samples, so ≈ 650 independent ones and
    # the relative standard error of the variance is √(2/650) ≈ 5.5 %; bound 3 σ = 17 %)
    e = err[2000:]
    assert abs(e.mean()) < 3 * math.sqrt(sig2 / (e.size / 60))
    assert np.mean(e ** 2) == pytest.approx(sig2, rel=0.17)
    assert var[-1] == pytest.approx(sig2, rel=1e-6)


def test_wrong_noise_model_is_detected_by_the_same_check():
    """The check above can fail: a filter told R/4 has a Riccati variance far from its real error."""
    kf, Phi, Q1, s, R, err, var = _exact_model_run(n=12000)
    kf2 = ResonantKF(Phi, Q1, DT, 0.05)
    kf2.set_model(s, R / 4)
    rng = np.random.default_rng(7)
    Lq = [np.linalg.cholesky(Q1[i] * s[i]) for i in range(3)]
    x = np.zeros(7)
    e2 = []
    for k in range(12000):
        for i in range(3):
            x[2 * i:2 * i + 2] = Phi[i] @ x[2 * i:2 * i + 2] + Lq[i] @ rng.standard_normal(2)
        y = x[1] + x[3] + x[5] + math.sqrt(R) * rng.standard_normal()
        kf2.step(y, True)
        e2.append(kf2.qb - (x[0] + x[2] + x[4]))
    assert np.mean(np.square(e2[2000:])) > 1.5 * kf2.sigma_qb() ** 2


# --- frequency tracker ---------------------------------------------------------------------------
def _line(w_of_t, seed, T=160.0, amp_deg=5.0, sigma_deg_s=8.0):
    t = np.arange(int(round(T / DT))) * DT
    w = w_of_t(t)
    th = np.cumsum(w) * DT                       # phase-continuous
    rng = np.random.default_rng(seed)
    y = np.deg2rad(amp_deg) * w * np.cos(th) + np.deg2rad(sigma_deg_s) * rng.standard_normal(t.size)
    return t, w, ResonantEstimator(ResonantConfig(), DT).run(y)["omega"]


@pytest.mark.parametrize("seed", [11, 12])
def test_tracker_follows_a_x1_to_x2_step_within_10_s(seed):
    """5° roll at 2 rad/s stepping to 4 rad/s at 80 s (gyro σ = 8°/s): |ω̂ − ω| < 8 % before the
    step (after 15 s; ≈ 1/3 of the 0.49 rad/s bin spacing of the 12.8 s window) and from 10 s after
    it (seeds 11–14 measured: settled to 5 % 5.8–7.8 s after the step, then within 2.1 %)."""
    t, w, om = _line(lambda t: np.where(t < 80.0, 2.0, 4.0), seed)
    rel = np.abs(om - w) / w
    assert np.all(rel[(t >= 15.0) & (t < 80.0)] < 0.08)
    assert np.all(rel[t >= 90.0] < 0.08)
    assert np.all(rel[(t >= 80.0) & (t < 83.0)] > 0.4)        # it does not know the step in advance


@pytest.mark.parametrize("seed", [13, 14])
def test_tracker_follows_a_chirp_with_the_window_lag(seed):
    """Linear chirp 1.5 → 5 rad/s over 160 s: ω̂(t) matches ω(t − τ) with the lag τ = t_psd/2 + t_avg
    = 6.4 + 1.0 s of the longest window and fastest average, within 5 % (rms 2.5 %) after 20 s."""
    t, w, om = _line(lambda t: 1.5 + 3.5 * t / 160.0, seed)
    lag = 7.4
    wl = 1.5 + 3.5 * np.maximum(t - lag, 0.0) / 160.0
    rel = np.abs(om - wl)[t >= 20.0] / wl[t >= 20.0]
    assert rel.max() < 0.05
    assert math.sqrt(np.mean(rel ** 2)) < 0.025
    relnow = np.abs(om - w)[t >= 20.0] / w[t >= 20.0]
    assert np.mean(relnow) > np.mean(rel)        # the lag is real: unshifted comparison is worse


# --- against the proposed method on the study ------------------------------------------------------
def test_beats_the_proposed_method_on_every_study_case():
    """Seed 2 of the estimation study (obm_estimation.study) (the defaults were chosen on seeds 0–1). Independent run
    (seeds 3–5, 18 runs, this commit): whole-run RMSE ratio proposed / resonant 1.17–1.53, min 1.17;
    the bound 1.10 leaves that minus ~6 %."""
    from obm_estimation import study as es
    for case in CASES:
        r = es.run_case(case, seed=2, methods=("proposed", "resonant"))
        assert r["proposed"][-1] / r["resonant"][-1] > 1.10, (case, r["proposed"][-1], r["resonant"][-1])


# --- robustness -----------------------------------------------------------------------------------
def _ship_gyro(case="A1", *, onset=0.0, bias=0.0, drift=0.0, sigma_scale=1.0, gap=None, T=160.0, seed=0):
    t = np.arange(int(round(T / DT)) + 1) * DT
    motion = make_ship_roll(case, duration=T - onset, onset=onset, seed=seed)
    qb, dqb, _ = motion.profile(t)
    g = RateGyro(np.deg2rad(8.0) * sigma_scale, seed=seed + 10000, bias=bias, drift=drift)
    y = np.array([g.sample(v, DT) for v in dqb])
    if gap is not None:
        y[(t >= gap[0]) & (t < gap[1])] = np.nan
    return t, qb, y, g.bias


def _rmse_deg(a, b, s):
    return float(np.rad2deg(np.sqrt(np.mean((a - b)[s] ** 2))))


def test_robust_to_bias_drift_noise_dropout_and_late_onset():
    t, qb, y, _ = _ship_gyro()
    base = _rmse_deg(ResonantEstimator(ResonantConfig(), DT).run(y)["qb"], qb, t >= 20.0)
    cases = {
        "bias+drift": dict(bias=np.deg2rad(3.0), drift=np.deg2rad(0.05)),
        "noise x0.5": dict(sigma_scale=0.5),
        "noise x2": dict(sigma_scale=2.0),
        "dropout 5 s": dict(gap=(70.0, 75.0)),
        "onset 30 s": dict(onset=30.0),
    }
    res = {}
    for name, kw in cases.items():
        t, qb, y, b_end = _ship_gyro(**kw)
        est = ResonantEstimator(ResonantConfig(), DT)
        outs = [est.push(v) for v in y]
        q = np.array([o.qb for o in outs])
        assert np.all(np.isfinite(q)), name
        assert est.n_resets == 0, name
        res[name] = _rmse_deg(q, qb, t >= 20.0)
        if name == "bias+drift":
            # the bias (3 °/s + random walk) is removed: same accuracy as without, bias estimate close
            assert res[name] < 1.25 * base
            # bias estimate: tracking bandwidth ω_b = 0.05 rad/s, its noise std √(RΔt ω_b/2) ≈ 0.4 °/s
            assert abs(np.rad2deg(outs[-1].bias - b_end)) < 1.2
        if name == "dropout 5 s":
            st = [o.status for o, tt in zip(outs, t) if 70.0 <= tt < 75.0]
            assert st == ["skipped-sample"] * 50
            assert outs[-1].n_skipped == 50
            assert res[name] < 1.25 * base
        if name == "noise x0.5":
            assert res[name] < base
        if name == "noise x2":
            assert res[name] < 2.5 * base
        if name == "onset 30 s":
            rest = t < 30.0
            assert np.rad2deg(np.abs(q[rest]).max()) < 2.0     # at rest: no drift of q̂b
    assert res["noise x0.5"] < res["noise x2"]


# --- configuration and selection --------------------------------------------------------------------
def test_make_estimator_methods_and_errors():
    y = np.random.default_rng(0).standard_normal(300) * 0.1
    a = make_estimator({}, DT).run(y)["qb"]
    b = make_estimator({"method": "proposed"}, DT).run(y)["qb"]
    assert np.array_equal(a, b)                    # default is the proposed method, bit-identical
    assert isinstance(make_estimator({"method": "resonant"}, DT), ResonantEstimator)
    with pytest.raises(ValueError, match="estimator.method must be one of proposed, resonant"):
        make_estimator({"method": "magic"}, DT)
    with pytest.raises(ValueError, match="unknown key 't_fft' for method 'resonant'"):
        make_estimator({"method": "resonant", "t_fft": 11.2}, DT)
    with pytest.raises(ValueError, match="unknown key 'n_res'"):
        make_estimator({"n_res": 8}, DT)
    with pytest.raises(ValueError, match="estimator.t_psd"):
        ResonantConfig(t_psd=[])
    with pytest.raises(ValueError, match="estimator.omega_hi must be > omega_lo"):
        ResonantConfig(omega_lo=5.0, omega_hi=2.0)
    assert ResonantConfig(t_psd=8.0).t_psd == (8.0,)


def test_grid_rule_and_nyquist_clip():
    w, z = ResonantConfig().grid(DT)
    r = w[1] / w[0]
    assert np.allclose(w[1:] / w[:-1], r)
    assert z == pytest.approx(0.5 * (r - 1.0))
    w2, _ = ResonantConfig(omega_hi=100.0).grid(DT)
    assert w2[-1] == pytest.approx(0.45 * np.pi / DT)


def test_nnls_matches_scipy():
    from scipy.optimize import nnls

    from obm_estimation.resonant import nnls_normal
    rng = np.random.default_rng(5)
    for _ in range(30):
        A = np.abs(rng.standard_normal((60, 12))) + 0.1 * rng.standard_normal((60, 12))
        b = A @ np.where(rng.random(12) < 0.5, 0.0, rng.random(12)) + 0.05 * rng.standard_normal(60)
        x_ref, _ = nnls(A, b)
        x = nnls_normal(A.T @ A, A.T @ b)
        assert np.all(x >= 0.0)
        assert np.allclose(x, x_ref, atol=1e-8 * max(1.0, np.abs(x_ref).max()))
