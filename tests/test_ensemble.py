"""Ensembles (obm_control.ensemble): perturbed copies of a scenario and the spread of their ē."""
import json
import subprocess
import sys

import numpy as np
import pytest

from obm_control.campaign.cells import cached_law, _nominal
from obm_control.runner import ensemble_rmse_fast, simulate_any
from obm_control.ensemble import EnsembleError, EnsembleSpec, member_perturbation, member_scenarios, run, summarise
from obm_control.runner import simulate
from obm_plant.scenario import load_scenario

from conftest import ROOT


def test_smooth_loop_has_no_spread():
    """No quantisation, no saturation: ē is a smooth function of the state, so perturbations of 1e-9 rad
    move it by ~1e-9 relative — the ensemble's spread is zero to 1e-6."""
    sc = load_scenario("attitude_global_double", controller="K22", resolution_deg=0.0, torque_limit_scale=100.0)
    r = run(scenario=sc, spec=EnsembleSpec(n=8))
    assert r["saturated_fraction_any"] == 0.0
    assert (r["rmse_max"] - r["rmse_min"]) / r["rmse"] < 1e-6
    assert r["rmse_min"] <= r["rmse_median"] <= r["rmse_max"]


@pytest.mark.parametrize("controller", ["K22", "PID"])
def test_quantised_loop_spreads_and_the_unperturbed_run_lies_inside(controller):
    """0.18° encoders: 1e-9 rad perturbations decorrelate the run (docs/findings.md), the spread is > 1 %
    and the unperturbed run is one draw of the same distribution, inside [min, max] of 32 members."""
    sc = load_scenario("attitude_global_double", controller=controller)
    r = run(scenario=sc, spec=EnsembleSpec(n=32))
    assert (r["rmse_p95"] - r["rmse_p05"]) / r["rmse_median"] > 0.01
    assert r["rmse_min"] <= r["rmse"] <= r["rmse_max"]
    assert len(set(r["ensemble_rmse"])) == 32           # every member flew its own trajectory


def test_ideal_encoders_spread_far_less_than_quantised_ones():
    sc = load_scenario("attitude_global_double", controller="PID")
    coarse = run(scenario=sc, spec=EnsembleSpec(n=16))
    fine = run(scenario=sc.replace(encoder_resolution_deg=0.0018), spec=EnsembleSpec(n=16))
    spread = lambda r: (r["rmse_max"] - r["rmse_min"]) / r["rmse_median"]
    assert spread(fine) < 0.1 * spread(coarse)


def test_members_are_fixed_draws_within_their_bounds():
    spec = EnsembleSpec(n=4, seed=3, encoder_offset_quanta=0.25, q0_rad=1e-6)
    res = np.deg2rad(0.18)
    a = [member_perturbation(spec, i, res) for i in range(4)]
    b = [member_perturbation(EnsembleSpec(n=9, seed=3, encoder_offset_quanta=0.25, q0_rad=1e-6), i, res)
         for i in range(4)]
    assert a == b                                         # member i does not depend on N
    assert a[0] != a[1] and a[0] != member_perturbation(EnsembleSpec(n=4, seed=4), 0, res)
    for block, gseed in a:
        offs = block["encoder_offset_rad"] + [block["base_encoder_offset_rad"]]
        assert all(0.0 < abs(o) <= 0.25 * res for o in offs)
        assert all(0.0 < abs(q) <= 1e-6 for q in block["q0_rad"])
        assert 0 <= gseed < 2**32
    rb = np.deg2rad(0.05)                                 # a base encoder of its own: offset in its quanta
    for i, (block, gseed) in enumerate(a):
        own, g2 = member_perturbation(spec, i, res, rb)
        assert own["encoder_offset_rad"] == block["encoder_offset_rad"] and g2 == gseed
        assert own["base_encoder_offset_rad"] == pytest.approx(block["base_encoder_offset_rad"] * rb / res,
                                                               rel=1e-12)
    assert member_perturbation(spec, 0, res, res) == a[0]
    sc = load_scenario("attitude_global_double")
    ms = member_scenarios(sc, spec)
    assert [m.perturbation for m in ms] == [blk for blk, _ in a]
    assert [m.gyro["seed"] for m in ms] == [g for _, g in a]
    assert all(m.replace(perturbation={}, gyro=sc.gyro) == sc for m in ms)   # nothing else changed


def test_perturbation_reaches_the_plant():
    """An encoder offset of a whole quantum shifts every reading by one quantum at rest; q0 is the
    initial state (per-sample runner)."""
    res = np.deg2rad(0.18)
    sc = load_scenario("attitude_local_double", controller="PID", duration=0.05)
    r = simulate(scenario=sc.replace(perturbation={"encoder_offset_rad": [1.0001 * res, 0.0],
                                                   "q0_rad": [0.0, 2e-3]}))
    assert r.log["enc"][0, 1] == pytest.approx(res) and r.log["enc"][0, 2] == pytest.approx(round(2e-3 / res) * res)
    assert r.log["q"][0, 1] == 2e-3


def test_compiled_ensemble_equals_the_members_run_one_by_one():
    for name, ctrl in (("position_global_double", "K22"), ("attitude_local_single", "PID"),
                       ("attitude_global_double", "K2b2red")):
        sc = load_scenario(name, controller=ctrl)
        law, nom = cached_law(sc), _nominal()
        ms = member_scenarios(sc, EnsembleSpec(n=4, encoder_offset_quanta=0.3, q0_rad=1e-4))
        fast = ensemble_rmse_fast(scenario=sc, members=ms, nominal=nom, law=law)
        assert fast == [simulate(scenario=m, nominal=nom, engine="python").metrics["rmse"] for m in ms]
        assert fast == [simulate_any(scenario=m, nominal=nom, law=law)[0].metrics["rmse"] for m in ms]


def test_summary_statistics():
    s = summarise([float(v) for v in range(1, 21)])       # 1 … 20: numpy's linear percentiles
    assert s == pytest.approx({"ensemble_n": 20, "rmse_median": 10.5, "rmse_p05": 1.95, "rmse_p95": 19.05,
                               "rmse_min": 1.0, "rmse_max": 20.0}, rel=1e-12)
    assert summarise([1.0, None])["rmse_median"] is None
    with pytest.raises(EnsembleError, match="ensemble size 0"):
        EnsembleSpec(n=0)
    with pytest.raises(EnsembleError, match="quanta"):
        EnsembleSpec(encoder_offset_quanta=0.6)


def test_simulate_script_ensemble_json():
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "attitude_global_double",
                        "--controller", "PID", "--duration", "6", "--ensemble", "5", "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    assert m["ensemble_n"] == 5 and len(m["ensemble_rmse"]) == 5
    assert m["rmse_min"] == min(m["ensemble_rmse"]) and m["rmse_max"] == max(m["ensemble_rmse"])
    assert m["rmse_p05"] <= m["rmse_median"] <= m["rmse_p95"]
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "--ensemble", "0"],
                         capture_output=True, text=True)
    assert bad.returncode != 0 and bad.stderr.strip().count("\n") == 0 and "--ensemble" in bad.stderr


def test_campaign_rows_carry_the_ensemble_and_resume_keeps_it(tmp_path):
    from obm_control.campaign.engine import run_campaign
    from obm_control.campaign.spec import Campaign, CampaignError, Cell
    from obm_control.campaign.store import Store
    cells = [Cell(0, {"controller": "PID", "duration": 6.0}), Cell(1, {"controller": "K22", "duration": 6.0})]
    camp = Campaign("e", "", "attitude_global_double", cells)
    run_campaign(camp, tmp_path, workers=1, progress=False, ensemble=3)
    rows = Store(tmp_path).read().to_pylist()
    for row, ctrl in zip(rows, ("PID", "K22")):
        sc = load_scenario("attitude_global_double", controller=ctrl, duration=6.0)
        ref = run(scenario=sc, spec=EnsembleSpec(n=3))
        assert row["ensemble_n"] == 3 and row["rmse"] == ref["rmse"]
        assert row["ensemble_rmse"] == ref["ensemble_rmse"]
        assert (row["rmse_median"], row["rmse_p05"], row["rmse_p95"]) == \
            (ref["rmse_median"], ref["rmse_p05"], ref["rmse_p95"])
    with pytest.raises(CampaignError, match="ensemble"):
        run_campaign(camp, tmp_path, workers=1, progress=False, resume=True, ensemble=5)


def _simulate_json(*args):
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "attitude_global_double",
                        "--controller", "K22", "--rig-profile", "lab", "--duration", "6", "--json", *args],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_seed_alone_runs_one_perturbed_trial():
    """``obm simulate --seed S`` (no --ensemble): one trial of the ensemble's perturbation family,
    member 0 of the ensemble with seed S, lab edge-noise seed included; two seeds fly different
    trajectories, the same seed reproduces in a fresh process, no seed is the unperturbed run."""
    from obm_control.apps.simulate import run as simulate_app
    from obm_plant.lab import noise_seed, resolve_lab
    sc = load_scenario("attitude_global_double", controller="K22", rig_profile="lab", duration=6.0)
    a, a2, b = _simulate_json("--seed", "3"), _simulate_json("--seed", "3"), _simulate_json("--seed", "4")
    assert a["seed"] == 3 and b["seed"] == 4
    assert a["rmse"] == pytest.approx(a2["rmse"], rel=1e-12) and a["perturbation"] == a2["perturbation"]
    assert abs(a["rmse"] - b["rmse"]) > 1e-3 * a["rmse"]          # the chaotic loop separates the draws
    m3 = member_scenarios(sc, EnsembleSpec(n=2, seed=3))[0]
    assert a["perturbation"] == {**m3.perturbation, "gyro_seed": m3.gyro["seed"],
                                 "edge_noise_seed": noise_seed(m3, resolve_lab(m3.rig))}
    assert a["perturbation"]["edge_noise_seed"] != b["perturbation"]["edge_noise_seed"]
    assert a["rmse"] == pytest.approx(simulate(scenario=m3).metrics["rmse"], rel=1e-12)
    plain = simulate_app(scenario=sc)
    assert "seed" not in plain and "perturbation" not in plain and sc.perturbation == {}
    assert plain["rmse"] == pytest.approx(simulate(scenario=sc).metrics["rmse"], rel=1e-12)
    assert plain["rmse"] not in (a["rmse"], b["rmse"])


def test_a_negative_seed_is_refused():
    from obm_control.apps.simulate import run as simulate_app
    sc = load_scenario("attitude_global_double", duration=1.0)
    with pytest.raises(EnsembleError, match="seed -1 must be an integer between 0 and"):
        simulate_app(scenario=sc, seed=-1)
    with pytest.raises(EnsembleError, match="seed"):
        EnsembleSpec(seed=-2)
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "--seed", "-1"],
                         capture_output=True, text=True)
    assert bad.returncode != 0 and bad.stderr.strip().count("\n") == 0 and "--seed -1" in bad.stderr


def test_window_ensemble_is_the_median_of_the_run_and_its_members():
    """A scenario with an RMSE window (at sea, 40–160 s): ``ensemble_window`` is the median / min / max of
    the window ē of the unperturbed run and of each member, as the members run one by one give them;
    without a window value (the window past the run's end) there is none."""
    sc = load_scenario("ship_A1_attitude_global", base_source="encoder", duration=44.0)
    r = run(scenario=sc, spec=EnsembleSpec(n=3))
    w = r["ensemble_window"]
    one_by_one = [simulate(scenario=s).metrics["rmse_window"]["rmse"] for s in [sc] + member_scenarios(sc, EnsembleSpec(n=3))]
    assert w["runs"] == 4 and w["rmse"] == pytest.approx(one_by_one, rel=1e-12)
    assert w["median"] == pytest.approx(float(np.median(one_by_one)), rel=1e-12)
    assert (w["min"], w["max"]) == (min(w["rmse"]), max(w["rmse"])) and w["max"] > w["min"]   # quantised: spread
    assert w["base_rmse_deg_median"] > 0.0
    short = load_scenario("ship_A1_attitude_global", base_source="encoder", duration=30.0)
    assert "ensemble_window" not in run(scenario=short, spec=EnsembleSpec(n=2))
