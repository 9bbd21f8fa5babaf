"""The lab rig profile end to end (issue 20): the scenario block, both engines, the calibration held in
config/rigs/lab.yaml, and the Fig. 5.31 pattern it was not calibrated on (ensemble medians)."""
from __future__ import annotations

import numpy as np
import pytest

from obm_control.ensemble import EnsembleSpec, member_scenarios
from obm_control.runner import simulate
from obm_plant.lab import RigProfileError, resolve_lab
from obm_plant.scenario import ScenarioError, load_scenario


def _median(sc, n=8):
    return float(np.median([simulate(scenario=m).metrics["rmse"] for m in member_scenarios(sc, EnsembleSpec(n=n))]))


def test_rig_block_validation():
    with pytest.raises(ScenarioError, match="rig.profile"):
        load_scenario({"problem": "attitude_global", "rig": {"profile": "real"}})
    with pytest.raises(ScenarioError, match="apply to profile 'lab' only"):
        load_scenario({"problem": "attitude_global", "rig": {"profile": "ideal", "effects": {"delay": True}}})
    with pytest.raises(ScenarioError, match="rig.effects.delay"):
        load_scenario({"problem": "attitude_global", "rig": {"profile": "lab", "effects": {"delay": {"fraction": 2}}}})
    with pytest.raises(ScenarioError, match="backlash"):
        load_scenario({"problem": "attitude_global", "rig": {"profile": "lab", "effects": {"backlash": True}}})


def test_effect_switches_and_overrides():
    cfg = resolve_lab({"profile": "lab", "effects": {"friction": False, "delay": {"fraction": 0.5}}})
    assert not cfg.on("friction") and cfg.on("delay") and cfg.value("delay", "fraction") == 0.5
    assert cfg.provenance["delay"]["fraction"] == "calibration"
    assert cfg.provenance["motor"]["continuous_Nm"] == "Table 3.2"
    assert cfg.value("motor", "continuous_Nm") == [0.113, 0.017]
    with pytest.raises(RigProfileError, match="no such rig file|not found|does not exist|cannot"):
        resolve_lab({"profile": "lab", "file": "/no/such/rig.yaml"})


def test_lab_scenario_round_trips_through_its_dict():
    """A bag records Scenario.to_dict(); reloading it gives the same lab scenario and the same run."""
    sc = load_scenario("attitude_global_double", controller="PID", rig_profile="lab", duration=3.0)
    again = load_scenario(sc.to_dict())
    assert again.rig == sc.rig == {"profile": "lab"}
    assert simulate(scenario=again).metrics["rmse"] == simulate(scenario=sc).metrics["rmse"]
    assert load_scenario("attitude_global_double", rig_profile="lab").replace(rig={}) .rig_profile == "ideal"


@pytest.mark.parametrize("ctrl", ["PID", "K22", "SMC-RSSI-implicit"])   # the last: in the lab_robust campaign
def test_lab_compiled_engine_equals_the_per_sample_loop(ctrl):
    sc = load_scenario("attitude_global_double", controller=ctrl, rig_profile="lab", duration=6.0)
    a, b = simulate(scenario=sc, engine="python"), simulate(scenario=sc, engine="compiled")
    assert b.engine == "compiled"
    for k in a.log:
        assert np.array_equal(a.log[k], b.log[k]), k


def test_calibrated_lab_reproduces_the_experiment():
    """§5.2.8 on the experimental OBM: K22 0.1842° ± 10 %, PID 0.2303° ± 15 % (ensemble medians, N = 8);
    the ideal rig gives both far below (and PID the better one)."""
    k22 = _median(load_scenario("attitude_global_double", controller="K22", rig_profile="lab"))
    pid = _median(load_scenario("attitude_global_double", controller="PID", rig_profile="lab"))
    assert k22 == pytest.approx(0.1842, rel=0.10)
    assert pid == pytest.approx(0.2303, rel=0.15)
    assert pid > k22


def test_fig_5_31_pattern_in_the_lab():
    """Not calibrated on: PID deteriorates at small payload widths in the lab (not on the ideal rig);
    the μ design's spread over the widths is its own, the lab adds little to it. (The converged
    K2b2red is not flat on either rig, 1.5 ideal and 1.7 lab max/min over 0–10 mm, where the
    book's rig was: docs/findings.md.)"""
    def spread(controller, profile):
        r = [_median(load_scenario("attitude_global_double", controller=controller, payload_width_mm=w,
                                   rig_profile=profile), n=16) for w in (0.0, 10.0)]
        return r[0] / r[1]
    assert spread("PID", "lab") > 2.0 and spread("PID", "ideal") < 1.3
    assert spread("K2b2red", "lab") < 1.25 * spread("K2b2red", "ideal")


def test_campaign_axis_rig_profile():
    from obm_control.campaign.cells import cell_scenario
    from obm_control.campaign.spec import load_campaign
    sc = cell_scenario("{problem}_{oscillation}", {"rig_profile": "lab", "problem": "attitude_global",
                                                   "oscillation": "double", "controller": "PID"})
    assert sc.rig_profile == "lab" and sc.controller["name"] == "PID"
    camp = load_campaign("lab_robust")
    profiles = [c.values["rig_profile"] for c in camp.cells]
    assert profiles.count("ideal") == profiles.count("lab") == len(profiles) // 2


def test_campaign_survivors_criteria():
    from obm_control.lab_validation import campaign_survivors

    def row(prof, ctrl, w, med, sat=0.0):
        return {"rig_profile": prof, "problem": "attitude_global", "oscillation": "double", "controller_axis": ctrl,
                "payload_width_mm": w, "rmse_median": med, "saturated_fraction_any": sat}
    rows = [row("ideal", "A", 0, 0.1), row("lab", "A", 0, 0.19), row("ideal", "A", 5, 0.1), row("lab", "A", 5, 0.2),
            row("ideal", "B", 0, 0.1), row("lab", "B", 0, 0.21), row("ideal", "B", 5, 0.1), row("lab", "B", 5, 0.1),
            row("ideal", "C", 0, 0.3), row("lab", "C", 0, 0.3, sat=0.05)]
    s = campaign_survivors(rows)
    assert s["controllers"]["A"]["survives"] and s["controllers"]["A"]["worst_ratio"] == pytest.approx(2.0)
    assert not s["controllers"]["B"]["survives"] and s["controllers"]["B"]["survived"] == 1
    assert not s["controllers"]["C"]["survives"]                      # saturates
    r = s["ranking"]["attitude_global/double"]
    assert r["order"]["ideal"] == ["A", "B", "C"] and r["order"]["lab"] == ["A", "B", "C"]


def test_campaign_survivors_keep_two_encoder_resolutions_apart():
    """A table with two encoder resolutions (lab_smc_1khz): the same law's cells at 0.18° and 0.0018°
    are two controllers (labelled with the resolution), not one cell overwritten by the other; each
    cell keeps its law, resolution and Ts for the limit-cycle pass."""
    from obm_control.lab_validation import campaign_survivors

    def row(prof, res, med):
        return {"rig_profile": prof, "problem": "attitude_global", "oscillation": "double", "controller_axis": "S",
                "payload_width_mm": 5.0, "rmse_median": med, "saturated_fraction_any": 0.0,
                "encoder_resolution_deg": res, "Ts": 0.001}
    s = campaign_survivors([row("ideal", 0.18, 0.1), row("lab", 0.18, 0.5), row("ideal", 0.0018, 0.01),
                            row("lab", 0.0018, 0.015)])
    assert set(s["controllers"]) == {"S 0.18°", "S 0.0018°"}
    assert not s["controllers"]["S 0.18°"]["survives"] and s["controllers"]["S 0.0018°"]["survives"]
    assert sorted((c["law"], c["encoder_resolution_deg"], c["Ts"]) for c in s["cells"]) == \
        [("S", 0.0018, 0.001), ("S", 0.18, 0.001)]


def test_simulate_rig_profile_flag(capsys):
    import json
    from obm_control.apps import simulate as app
    assert app.main(["attitude_global_double", "--rig-profile", "lab", "--duration", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rig_profile"] == "lab"
    assert out["rig_status"]["provenance"]["motor"]["peak_Nm"] == "Table 3.2"
    assert app.main(["attitude_global_double", "--rig-profile", "ideal", "--duration", "2", "--json"]) == 0
    assert "rig_profile" not in json.loads(capsys.readouterr().out)
