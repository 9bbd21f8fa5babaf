"""Identification from a bag (issue 20 item 4, obm_control.identify, docs/lab.md).

The bags are headless lab runs of config/scenarios/identify.yaml written by
obm_control.baglog.write_headless_bag (what read_run reads from a graph run's bag); identification
reads only the encoders and the commanded torques.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from obm_control import identify as ident
from obm_control.baglog import read_run, write_headless_bag
from obm_control.references import Multisine
from obm_control.runner import EngineError, simulate
from obm_plant.build import build_rig
from obm_plant.lab import STH, resolve_lab
from obm_plant.paths import config_dir
from obm_plant.scenario import load_scenario

SCENARIO = config_dir() / "scenarios" / "identify.yaml"
# s: the tests' records, half the command's 30 s (the fits' cost is linear in the record). What they
# check holds on 13 s of data after the 2 s fade-in; not on 8 s: with the fine encoder the multistart
# then settles on another link-2 mode (stiffness 1.26 against 0.70 N m/rad) and calls it identifiable
DURATION = 15.0


def _yaml(**effects) -> dict:
    d = yaml.safe_load(SCENARIO.read_text())
    d["duration"] = DURATION
    if effects:
        d["rig"]["effects"] = effects
    return d


def _scenario(**effects):
    return load_scenario(_yaml(**effects))


def _truth(sc) -> dict:
    """The rig file's values (what identification must recover), by PARAMS name."""
    cfg = resolve_lab(sc.rig)
    f, m, c = cfg.effects["friction"], cfg.effects["motor"], cfg.effects["compliance"]
    from obm_plant.params import load_rig_params, with_payload
    p = with_payload(load_rig_params(), sc.payload_width_mm)
    t = {"coulomb_1": f["coulomb_Nm"][0], "coulomb_2": f["coulomb_Nm"][1],
         "breakaway_1": f["breakaway_Nm"][0], "breakaway_2": f["breakaway_Nm"][1],
         "stribeck_velocity": f["stribeck_rad_s"][0],
         "viscous_1": p.D1 + f["viscous_Nms_rad"][0], "viscous_2": p.D2 + f["viscous_Nms_rad"][1],
         "delay": cfg.effects["delay"]["fraction"],
         "lag_1": 1 / (2 * math.pi * m["bandwidth_hz"][0]), "lag_2": 1 / (2 * math.pi * m["bandwidth_hz"][1]),
         "torque_constant_ratio_1": m["torque_constant_ratio"][0],
         "torque_constant_ratio_2": m["torque_constant_ratio"][1]}
    if c["enabled"]:
        t.update(stiffness=c["stiffness_Nm_rad"], damping=c["damping_Nms_rad"], motor_inertia=c["motor_inertia_kgm2"])
    return t


def test_multisine_derivatives_match_finite_differences():
    ms = Multisine({"kind": "multisine", "offset_deg": [30, 60], "amplitude_deg": [0.3, 0.5], "f_min_hz": 0.3,
                    "f_max_hz": 5.0, "n_tones": 12, "seed": 3, "ramp_s": 1.0})
    h = 1e-5
    for t in (0.05, 0.7, 3.3, 17.0):
        g, dg, ddg = (np.array(x) for x in ms.goal(t))
        gp, gm = np.array(ms.goal(t + h)[0]), np.array(ms.goal(t - h)[0])
        np.testing.assert_allclose(dg, (gp - gm) / (2 * h), rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(ddg, (gp - 2 * g + gm) / h ** 2, rtol=1e-3, atol=1e-4)
    assert ms.goal(0.0)[0] == (0.0, 0.0)                       # starts at rest at q = 0
    # long after the fade-in: offset + the tones, each tone of the given amplitude
    g = np.array([ms.goal(t)[0] for t in np.arange(100.0, 140.0, 0.01)])
    np.testing.assert_allclose(g.mean(axis=0), np.radians([30, 60]), atol=np.radians(0.3))


def test_reference_block_keeps_other_scenarios_and_compiled_engine_refuses():
    sc = _scenario()
    assert "reference" not in load_scenario("attitude_global_double").to_dict()
    assert sc.to_dict()["reference"]["kind"] == "multisine"
    with pytest.raises(EngineError, match="reference"):
        simulate(scenario=sc.replace(duration=0.5), engine="compiled")
    with pytest.raises(ValueError, match="attitude"):
        load_scenario({"problem": "position_global", "reference": {"kind": "multisine"}})


def test_model_kernel_equals_the_lab_plant():
    """The identification model (its own interval loop, fractional delay) against LabPlant."""
    sc = _scenario(encoder_noise=False)
    tp, plant, _, _ = build_rig(sc)
    rng = np.random.default_rng(0)
    n = 160
    U = np.column_stack([0.05 + 0.02 * rng.standard_normal(n + 1), 0.012 + 0.004 * rng.standard_normal(n + 1)])
    X, S = [plant.x.copy()], [plant.S.copy()]
    for k in range(n):
        plant.advance(U[k], sc.Ts)
        X.append(plant.x.copy())
        S.append(plant.S.copy())
    X, S = np.array(X), np.array(S)
    th = np.array([_truth(sc)[name] for name in ident.NAMES])
    k0, L = 40, 100
    nu = np.array([[X[k0, 0], X[k0, 1], X[k0, 2], X[k0, 3], S[k0, STH] - X[k0, 1], S[k0, STH + 1] - X[k0, 3]]])
    out = np.zeros((1, L + 1, 2))
    ident.k_simulate(tp.packed(), th, True, nu, np.array([k0]), L, U, 0.0, 10, sc.Ts,
                     np.array(ident.BRISTLES[0]), np.array(ident.BRISTLES[1]), out)
    assert np.ptp(X[k0:k0 + L + 1, 0]) > 1.0                       # the arm really moved
    # the window starts from the model's own motor torque κτ_{k0−1} and steady bristles (not the
    # plant's exact internal state): a difference far below one encoder count (3.1e-3 rad) after 1 s
    np.testing.assert_allclose(out[0], X[k0:k0 + L + 1, :2], atol=1e-4)


def test_delay_and_lag_act_through_their_sum():
    """[ID-DL] At Ts = 10 ms a 0.8 ms current-loop lag acts on the sampled record like 0.8 ms more
    delay: moving both lags into the delay changes 1 s of the identification model's encoder output
    by < 5 % of what removing them does (measured 0.014 against 0.84 counts rms), while 10 % more
    delay alone changes it by > 20 % of that (0.26) — so identification reports d·Ts + T_j, not d."""
    sc = _scenario(encoder_noise=False)
    tp, _, _, _ = build_rig(sc)
    rng = np.random.default_rng(0)
    n = 400
    U = np.column_stack([0.05 + 0.02 * rng.standard_normal(n + 1), 0.012 + 0.004 * rng.standard_normal(n + 1)])
    th0 = np.array([_truth(sc)[name] for name in ident.NAMES])
    lag = 1 / (2 * math.pi * 200.0)
    assert math.isclose(th0[ident.LAGS[0]], lag) and math.isclose(th0[ident.DELAY], 0.2)

    def out(delay, lag_s):
        th = th0.copy()
        th[ident.DELAY], th[list(ident.LAGS)] = delay, lag_s
        o = np.zeros((1, 101, 2))
        ident.k_simulate(tp.packed(), th, True, np.array([[0.5, 1.0, 0.0, 0.0, 0.0, 0.0]]), np.array([40]), 100, U,
                         0.0, 10, sc.Ts, np.array(ident.BRISTLES[0]), np.array(ident.BRISTLES[1]), o)
        return o[0]

    ref = out(0.2, lag)
    rms = lambda y: float(np.sqrt(np.mean((y - ref) ** 2)))       # noqa: E731
    no_lag = rms(out(0.2, 0.0))
    assert no_lag > 0.3 * sc.encoder_res                                # the lag is visible at all
    assert rms(out(0.2 + lag / sc.Ts, 0.0)) < 0.05 * no_lag            # ... but only through d·Ts + T
    assert rms(out(0.22, lag)) > 0.2 * no_lag                           # the sum itself is well seen


@pytest.fixture(scope="module")
def lab_result(tmp_path_factory):
    sc = _scenario()
    bag = write_headless_bag(tmp_path_factory.mktemp("ident") / "identify_lab.mcap", sc, simulate(scenario=sc).log)
    return sc, bag, ident.run(bag=bag, max_nfev=60)


def test_identification_recovers_every_identifiable_parameter(lab_result):
    sc, bag, r = lab_result
    truth = _truth(sc)
    assert r["chosen_model"] == "compliant"
    est = r["models"]["compliant"]["estimates"]
    ok = [k for k, e in est.items() if e["identifiable"]]
    assert {"torque_constant_ratio_1", "torque_constant_ratio_2"} <= set(ok)    # not vacuous
    for k in ok:
        assert abs(est[k]["value"] - truth[k]) <= 0.10 * abs(truth[k]), (k, est[k], truth[k])
    # every parameter not identified says why; the delay and the lags are reported as their sums
    assert all(est[k]["why_not"] for k in est if k not in ok)
    assert not {"delay", "lag_1", "lag_2"} & set(ok)
    eff = r["models"]["compliant"]["effective_delays"]
    for j in (1, 2):       # d·Ts + T_j against the rig's 2.0 + 0.8 ms (a biased fit: the friction trades against it;
        e = eff[f"joint_{j}"]  # 2.80–3.50 ms over four BLAS kernels and two CPUs, docs/lab.md [ID-DL])
        assert abs(e["value_s"] - (truth["delay"] * sc.Ts + truth[f"lag_{j}"])) < 0.35 * 2.8e-3, e
        a, b = e["halves_s"]
        assert e["ci95_s"][1] - e["value_s"] >= 1.96 * abs(a - b) / 2 - 1e-12, e     # never tighter than the halves
    assert set(r["not_identifiable"]) == set(est) - set(ok)


def test_identification_uses_no_ground_truth(lab_result):
    """Scrambling the bag's ground truth does not change what identification reads."""
    sc, bag, _ = lab_result
    run = read_run(bag)
    rec = ident.record_from_run(run)
    run["log"]["q"][:] = np.nan
    run["log"]["dq"][:] = np.nan
    run["log"]["tau"][:] = np.nan
    rec2 = ident.record_from_run(run)
    for k in ("enc", "cmd"):
        np.testing.assert_array_equal(rec[k], rec2[k])
    np.testing.assert_array_equal(rec["cmd"], np.asarray(simulate(scenario=sc).log["tau"]))


def test_wrong_model_order_is_flagged(lab_result, tmp_path):
    """Compliance in the data: the rigid model loses by BIC and its residuals are not white; no
    compliance in the data: BIC picks the rigid model."""
    _, _, r = lab_result
    rig, comp = r["models"]["rigid"], r["models"]["compliant"]
    assert r["delta_bic_rigid_minus_compliant"] > 100
    assert comp["rms_residual_counts"] < rig["rms_residual_counts"]
    assert not rig["whiteness"]["q2"]["white_at_5pct"]
    sc = _scenario(compliance=False)
    bag = write_headless_bag(tmp_path / "identify_rigid.mcap", sc, simulate(scenario=sc).log)
    r2 = ident.run(bag=bag, max_nfev=40, split_half=False)
    assert r2["chosen_model"] == "rigid"
    assert r2["delta_bic_rigid_minus_compliant"] < -10


def test_moving_base_is_refused(tmp_path):
    d = _yaml()
    d["oscillation"] = {"model": "single"}
    d["duration"] = 8.0
    sc = load_scenario(d)
    bag = write_headless_bag(tmp_path / "moving.mcap", sc, simulate(scenario=sc).log)
    with pytest.raises(ident.IdentificationError, match="base at rest"):
        ident.run(bag=bag)


def test_fine_encoder_recovers_friction_and_compliance(tmp_path):
    """The same excitation (the tests' 15 s) with a 10× finer encoder (0.018°, synthetic data): the
    friction, the compliance and the torque constants are pinned and recovered within 10 %."""
    d = yaml.safe_load(SCENARIO.read_text())
    d["duration"] = DURATION
    d.setdefault("sensors", {})["encoder_resolution_deg"] = 0.018
    sc = load_scenario(d)
    bag = write_headless_bag(tmp_path / "identify_fine.mcap", sc, simulate(scenario=sc).log)
    # 30 evaluations: the fit is within 10 % by then (measured: 60 changes nothing checked here). The
    # split halves are what keep an interval honest: without them breakaway_2 is called identifiable
    # at -14 % under OPENBLAS_CORETYPE=Sandybridge (its Jacobian interval alone is too narrow)
    r = ident.run(bag=bag, orders=("compliant",), max_nfev=30)
    truth = _truth(sc)
    est = r["models"]["compliant"]["estimates"]
    ok = [k for k, e in est.items() if e["identifiable"]]
    assert {"stiffness", "motor_inertia", "coulomb_1", "coulomb_2"} <= set(ok)
    for k in ok:
        assert abs(est[k]["value"] - truth[k]) <= 0.10 * abs(truth[k]), (k, est[k], truth[k])
