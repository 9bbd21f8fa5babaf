"""method gravity_aided (obm_estimation.gravity_aided): the arm as an inclinometer.

Synthetic runs with the arm held still by an ideal actuator (τ = G(q, qb) + H(q, 0, q̇b, q̈b), the
inverse dynamics [2.1] at q̇ = q̈ = 0, from obm_plant.dynamics) while the base tilts slowly; the
gyro is obm_plant's RateGyro (σ = 8 °/s per 0.01 s sample, seeded), the encoders quantise at 0.18°.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from obm_estimation import METHODS, make_estimator
from obm_estimation.gravity_aided import GravityAidedConfig
from obm_plant.dynamics import base_coupling, gravity
from obm_plant.params import load_rig_params
from obm_plant.sensors import RateGyro

TS = 0.01
SIGMA = math.radians(8.0)


def held_still(p, q_deg, *, T=60.0, tilt_deg=4.0, amp_deg=1.0, w=0.1, seed=3):
    """(t, qb, y, enc, tau) of a run with the arm held at q and the base at tilt + amp sin(w t)."""
    t = np.arange(int(round(T / TS)) + 1) * TS
    tm = t + 0.5 * TS                      # the torque held over [t_k, t_k+1]: the mid-interval value
    A, b = math.radians(amp_deg), math.radians(tilt_deg)
    qb = b + A * np.sin(w * t)
    q = np.deg2rad(q_deg)
    tau = np.array([gravity(p, q, b + A * math.sin(w * s))
                    + base_coupling(p, q, [0.0, 0.0], A * w * math.cos(w * s), -A * w * w * math.sin(w * s))
                    for s in tm])
    g = RateGyro(SIGMA, seed=seed)
    y = np.array([g.sample(A * w * math.cos(w * s), TS) for s in t])
    res = p.encoder_res
    enc = np.tile(res * np.round(q / res), (t.size, 1))
    return t, qb, y, enc, tau


def _est(p, **cfg):
    return make_estimator({"method": "gravity_aided", **cfg}, TS,
                          rig={"params": p, "tau_max": (10.0, 10.0), "encoder_res": p.encoder_res,
                               "gyro_sigma": SIGMA})


def test_registered_everywhere():
    from obm_plant import schema
    assert "gravity_aided" in METHODS and "gravity_aided" in schema.ESTIMATOR_METHODS
    with pytest.raises(ValueError, match="unknown key 'omega_lo' for method 'gravity_aided'"):
        make_estimator({"method": "gravity_aided", "omega_lo": 1.0}, TS)
    with pytest.raises(ValueError, match="payload must be one of"):
        GravityAidedConfig(payload="guess")
    with pytest.raises(ValueError, match="needs the joint-encoder readings"):
        make_estimator({"method": "gravity_aided"}, TS).push(0.0)


def test_held_still_converges_to_the_tilt():
    """Start 4° off (the estimator assumes qb = 0): after 10 s the error is inside the filter's own
    3σ and below 0.15° rms; the encoder reading at q = (30°, 60°) is off by +0.06° / −0.06° (0.18° grid),
    which is in the error budget (qb + q1 is what gravity measures)."""
    p = load_rig_params()
    t, qb, y, enc, tau = held_still(p, [30.0, 60.0])
    r = _est(p).run(y, enc, tau)
    e = r["qb"] - qb
    late = t >= 10.0
    assert abs(e[0]) > math.radians(3.5)                     # it did start far off
    rms = math.degrees(math.sqrt(np.mean(e[late] ** 2)))
    assert rms < 0.15, rms
    assert np.mean(np.abs(e[late]) < 3.0 * r["sigma_qb"][late]) > 0.99
    assert math.degrees(np.median(r["sigma_qb"][late])) < 0.35     # (noise_inflation 2: σ conservative)
    assert abs(r["m2"][-1] - p.m2) < 0.05 * p.m2               # the payload is estimated, not invented


def test_no_gravity_falls_back_to_gyro_only():
    """g = 0 in plant and model: the arm carries no angle information (H has q̇b and q̈b, not qb). The
    static tilt is then unobservable and q̂b is the integral of the rate estimate, a random walk from
    the wrong start. Over six seeds: the error stays large (rms > 1°), the filter's own σ says so
    (> 3°, growing, status gyro-only) and is honest: the normalised error e/σ has rms in 0.4–1.6
    (not ≫ 1: no invented precision) — the EKF alone (``guard_nis: 0``). With the guard (the
    default) the output is then the gyro-only method's: every sample equals ``resonant`` run on the
    same gyro record. With gravity the same run has σ < 0.35° and status ok."""
    from obm_estimation.resonant import ResonantConfig, ResonantEstimator
    p = load_rig_params().replace(g=0.0)
    z, errs = [], []
    for seed in range(6):
        t, qb, y, enc, tau = held_still(p, [30.0, 60.0], T=30.0, seed=seed)
        r = _est(p, guard_nis=0).run(y, enc, tau)
        late = t >= 10.0
        e, s = (r["qb"] - qb)[late], r["sigma_qb"][late]
        z.append(e / s)
        errs.append(e)
        assert math.degrees(s.min()) > 3.0 and s[-1] > s[0]
    zr = math.sqrt(np.mean(np.concatenate(z) ** 2))
    assert 0.4 < zr < 1.6, zr
    assert math.degrees(math.sqrt(np.mean(np.concatenate(errs) ** 2))) > 1.0
    est = _est(p)
    out = [est.push(y[k], enc[k], tau[k - 1] if k else None) for k in range(300)]
    assert out[-1].status == "gyro-only"
    gyro_only = ResonantEstimator(ResonantConfig(), TS).run(y[:300])
    assert all(o.fallback for o in out)
    np.testing.assert_array_equal([o.qb for o in out], gyro_only["qb"])
    np.testing.assert_array_equal([o.dqb for o in out], gyro_only["dqb"])
    p9 = load_rig_params()
    t, qb, y, enc, tau = held_still(p9, [30.0, 60.0], T=3.0)
    est = _est(p9)
    out = [est.push(y[k], enc[k], tau[k - 1] if k else None) for k in range(300)]
    assert out[-1].status == "ok" and math.degrees(out[-1].sigma_qb) < 0.35


def test_payload_error_bias_matches_the_closed_form():
    """+20 % link-2 mass in the model, payload not estimated (``payload: fixed``), arm held upright
    (q = 0, both links along one line). Then G_i = −g c_i sin qb with c1 = m1 a1 + m2 (l1 + a2),
    c2 = m2 a2, and the model's c'_i = c_i + Δm2 (l1 + l2), c2 + Δm2 l2 ([3.3]). The held-still
    estimate minimises Σ_i (G'_i − τ_i)² / S_τi (the torque noise must explain the residual while
    the encoders pin the arm), so sin q̂b = κ sin qb with κ = Σ W_i c_i c'_i / Σ W_i c'_i², W_i = 1/S_τi.
    That holds when the torque noise is the cheapest explanation of the residual: with the default
    S_τ (2e-6, 2e-7 N m √s) the filter instead bends q̂̇b, q̂̈b against the gyro (a fixed point with
    persistent innovations: q̂̇b ≈ 1.5 rad/s, error +13°), so the test takes S_τ = (1e-3)², (1e-4)²
    (the residual then costs < 0.2 per sample in the likelihood, the gyro's contradiction ~100), and
    the white measurement-noise model (``noise_inflation: 1``, the encoders pin the arm tightest)."""
    p = load_rig_params()
    dm = 0.2 * p.m2
    c = np.array([p.m1 * p.a1 + p.m2 * (p.l1 + p.a2), p.m2 * p.a2])
    cm = c + dm * np.array([p.l1 + p.l2, p.l2])
    cfg = {"sigma_tau1": 1e-3, "sigma_tau2": 1e-4, "noise_inflation": 1.0}
    W = 1.0 / np.array([cfg["sigma_tau1"], cfg["sigma_tau2"]]) ** 2
    kappa = float(np.sum(W * c * cm) / np.sum(W * cm * cm))
    t, qb, y, enc, tau = held_still(p, [0.0, 0.0], tilt_deg=3.0, amp_deg=0.5, w=0.05)
    r = _est(p, payload="fixed", m2_bias=dm, **cfg).run(y, enc, tau)
    late = t >= 20.0
    bias = np.degrees(r["qb"] - qb)[late].mean()
    pred = np.degrees(np.arcsin(kappa * np.sin(qb)) - qb)[late].mean()
    assert pred < -0.5                                       # a real effect: 0.78 of the tilt
    assert abs(bias - pred) < 0.1 * abs(pred), (bias, pred)
    # estimating the payload removes it (the two joints give two equations for qb and m2)
    r2 = _est(p, payload="estimate", m2_bias=dm, **cfg).run(y, enc, tau)
    assert abs(np.degrees(r2["qb"] - qb)[late].mean()) < 0.2 * abs(pred)


def test_saturated_torque_is_clipped_like_the_plant():
    """The estimator clips the commanded torque to the limits (what the motor applies): a command of
    10× the limit gives the same estimate as the limit itself, and is counted."""
    p = load_rig_params()
    t, qb, y, enc, tau = held_still(p, [30.0, 60.0], T=3.0)
    lim = np.abs(tau).max(axis=0) * 0.999
    est = make_estimator({"method": "gravity_aided"}, TS, rig={"params": p, "tau_max": lim,
                                                                "encoder_res": p.encoder_res, "gyro_sigma": SIGMA})
    big = tau.copy()
    big[np.abs(tau) >= lim] *= 10.0
    a = [est.push(y[k], enc[k], big[k - 1] if k else None) for k in range(t.size)]
    est.reset()
    b = [est.push(y[k], enc[k], np.clip(tau[k - 1], -lim, lim) if k else None) for k in range(t.size)]
    assert a[-1].n_saturated > 0 and b[-1].n_saturated == 0
    assert max(abs(u.qb - v.qb) for u, v in zip(a, b)) < 1e-12


def test_node_pairs_gyro_and_joints_by_stamp(node_ctx):
    """estimator_node with method gravity_aided: a gyro sample is pushed with the joint sample of the
    same stamp (whichever arrives first) and the latest torque commanded before it; the estimates equal
    the library's on the same samples, and /diagnostics carries m2, sigma_qb, nis, saturated and the
    consistency guard's nis_mean, guard_trips, fallback."""
    from obm_estimation.estimator_node import EstimatorNode
    from obm_estimation.gravity_aided import GravityAidedEstimator
    from obm_msgs_py import convert, wire
    from obm_msgs_py.nodeutil import overrides

    p = load_rig_params()
    t, qb, y, enc, tau = held_still(p, [30.0, 60.0], T=3.0)
    node = EstimatorNode(context=node_ctx, parameter_overrides=overrides(
        {"scenario": "attitude_global_double", "method": "gravity_aided", "diagnostics_period": 0.5}))
    try:
        assert isinstance(node.estimator, GravityAidedEstimator)
        est, diags = [], []
        node.pub.publish = lambda m: est.append(wire.parse_base_estimate(m))   # the CDR bytes sent
        node.pub_diag.publish = lambda m: diags.append(convert.parse_diagnostics(m))
        for k in range(t.size):
            ns = int(round(t[k] * 1e9))
            gyro = convert.make_gyro(ns, y[k])
            joints = convert.make_joint_states(ns, 0.0, enc[k, 0], enc[k, 1])
            first, second = ((node._on_gyro, gyro), (node._on_joints, joints))[::1 if k % 2 else -1]
            first[0](first[1])
            assert len(est) == k                         # nothing before the pair is complete
            second[0](second[1])
            node._on_command(convert.make_command(ns, tau[k]))
        ref = make_estimator({"method": "gravity_aided"}, TS, rig=_node_rig()).run(y, enc, tau)
        np.testing.assert_allclose([e.qb for e in est], ref["qb"], rtol=0, atol=1e-9)
        vals = dict(diags[-1][1][0].values)
        assert {"m2", "sigma_qb", "nis", "saturated", "nis_mean"} <= set(vals) and vals["status"] == "ok"
        assert vals["guard_trips"] == "0" and vals["fallback"] == "false"          # the arm's model fits
    finally:
        node.destroy_node()


def _node_rig():
    from obm_estimation import scenario_rig
    from obm_plant.scenario import load_scenario
    return scenario_rig(load_scenario("attitude_global_double"))


def test_closed_loop_feeds_the_estimator_encoders_and_the_previous_applied_torque():
    """In the loop (per-sample engine) the estimate the controller used at t_k equals the offline run
    on the logged joint encoders, gyro and applied torques with τ_{k−1} for sample k: the loop passes
    q1, q2 (not the base encoder) and the torque of the previous sample. The compiled engine declines."""
    from obm_control.loop import EngineError
    from obm_control.runner import simulate
    from obm_estimation import scenario_rig
    from obm_plant.scenario import load_scenario

    sc = load_scenario("ship_A1_attitude_global", duration=12.0).replace(estimator={"method": "gravity_aided"})
    res = simulate(scenario=sc)
    assert res.engine == "python"
    L = res.log
    ref = make_estimator({"method": "gravity_aided"}, sc.Ts, rig=scenario_rig(sc)).run(L["gyro"], L["enc"][:, 1:3],
                                                                                       L["tau"])
    np.testing.assert_allclose(L["qb_ctrl"], ref["qb"], rtol=0, atol=1e-9)
    late = L["t"] >= 6.0
    assert math.degrees(math.sqrt(np.mean((L["qb_ctrl"] - L["qb"])[late] ** 2))) < 0.5   # it is a sensor
    with pytest.raises(EngineError, match="does not cover the estimator method 'gravity_aided'"):
        simulate(scenario=sc, engine="compiled")


@pytest.mark.parametrize("w", [2.0, 4.5])
def test_band_centre_tracks_the_base_frequency(w):
    """``omega_track_s`` > 0: the band model's centre is ω̂_c² = E[q̂̇b²] / E[(q̂b − E q̂b)²] on the
    filter's own estimates. For a base qb = b + A sin(ω t) the closed form of that ratio is ω² (the
    mean tilt b does not enter), whatever the start ω_c = 3: after 25 s the median ω̂_c is within 12 %
    of ω and every update within 16 %, on both sides of the start. The tolerance is the filter's own
    bias, not the window's ripple (±1/(4 ω T) in ω̂ from sin² / cos², 2.5 % at 2 rad/s): with 2° at
    2 rad/s the base rate (4°/s) is half the gyro's σ per sample, the filter's q̂̇b comes out 9 % low
    and ω̂_c 11 % low (1.78 rad/s); at 4.5 rad/s ω̂_c is within 0.5 %. With ``omega_track_s: 0`` the
    centre stays at ω_c, and the streaming and offline paths agree."""
    p = load_rig_params()
    t, qb, y, enc, tau = held_still(p, [30.0, 60.0], T=45.0, tilt_deg=3.0, amp_deg=2.0, w=w)
    r = _est(p, noise_inflation=1.0).run(y, enc, tau)
    late = t >= 25.0
    wc = r["omega_c"][late]
    assert abs(np.median(wc) / w - 1.0) < 0.12, (np.median(wc), w)
    assert np.max(np.abs(wc / w - 1.0)) < 0.16, (wc.min(), wc.max(), w)
    assert r["omega_c"][0] == 3.0                                  # the configured start
    r0 = _est(p, noise_inflation=1.0, omega_track_s=0.0).run(y, enc, tau)
    assert np.all(r0["omega_c"] == 3.0)
    est = _est(p, noise_inflation=1.0)
    n = 700
    o = [est.push(y[k], enc[k], tau[k - 1] if k else None) for k in range(n)]
    assert np.array_equal([x.omega_c for x in o], _est(p, noise_inflation=1.0).run(y[:n], enc[:n], tau[:n])["omega_c"])


def test_output_lowpass_is_the_first_order_filter_of_the_arms_estimate():
    """[GA-LP]: with ``output_tau_s`` = τ the delivered q̂b is the EKF's q̂b through
    y_k = a y_{k−1} + (1 − a) x_k, y_0 = x_0, a = exp(−Ts/τ), checked against scipy's lfilter on the
    same record with the low pass off (guard off, so no sample is the fallback's); q̂̇b and σ_qb are
    untouched; the stream (push) gives the offline run's values; on a tilting base the filter's lag
    costs at most τ × the base rate (here 0.5° at 0.5 rad/s: ≤ 0.005°) beyond the EKF's own error."""
    from scipy.signal import lfilter
    p = load_rig_params()
    tau_s = 0.02
    t, qb, y, enc, tau = held_still(p, [30.0, 60.0], T=12.0, amp_deg=0.5, w=0.5)
    r0 = _est(p, guard_nis=0, output_tau_s=0.0).run(y, enc, tau)
    r = _est(p, guard_nis=0, output_tau_s=tau_s).run(y, enc, tau)
    a = math.exp(-TS / tau_s)
    x = r0["qb"]
    expected = lfilter([1.0 - a], [1.0, -a], x, zi=[a * x[0]])[0]
    np.testing.assert_allclose(r["qb"], expected, rtol=0.0, atol=1e-15)
    assert np.max(np.abs(r["qb"] - x)) > 1e-5               # the filter did something
    np.testing.assert_array_equal(r["dqb"], r0["dqb"])
    np.testing.assert_array_equal(r["sigma_qb"], r0["sigma_qb"])
    est = _est(p, guard_nis=0, output_tau_s=tau_s)
    pushed = [est.push(y[k], enc[k], tau[k - 1] if k else None).qb for k in range(400)]
    np.testing.assert_allclose(pushed, r["qb"][:400], rtol=0.0, atol=1e-12)
    late = t >= 6.0
    err0, err = np.degrees(x - qb)[late], np.degrees(r["qb"] - qb)[late]
    lag_bound = math.degrees(tau_s * math.radians(0.5) * 0.5)
    assert np.sqrt(np.mean(err ** 2)) <= np.sqrt(np.mean(err0 ** 2)) + lag_bound
    with pytest.raises(ValueError, match="output_tau_s"):
        GravityAidedConfig.from_dict({"output_tau_s": -1.0})
