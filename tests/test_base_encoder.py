"""A base encoder of its own quantum (scenario key ``sensors.base_encoder_resolution_deg``): the readings on
the ideal and the lab plant against the quantiser's closed form, the scenario file and its record, both
engines bit for bit, and what the base quantum does to a 10 ms loop whose references carry the base angle."""
import math

import numpy as np
import pytest

from obm_control.ensemble import EnsembleSpec, member_scenarios
from obm_control.runner import simulate
from obm_plant.build import build_rig
from obm_plant.lab import STH
from obm_plant.scenario import ScenarioError, load_scenario

from test_simulator import assert_same_run, both

RES, RES_B = math.radians(0.18), math.radians(0.05)


def _readings(sc, angles):
    """Encoder readings (qb, q1, q2) of the scenario's plant held at each (qb, q1, q2) of ``angles``."""
    plant = build_rig(sc)[1]
    out = []
    for qb, q1, q2 in angles:
        plant.x[:2] = q1, q2
        if hasattr(plant, "S"):              # the lab plant reads q2 on the motor shaft when compliant
            plant.S[:] = 0.0
            plant.S[STH] = q2
        out.append(plant.measure(qb))
    return np.array(out)


@pytest.mark.parametrize("profile", ["ideal", "lab"])
def test_the_base_reading_takes_its_own_quantum_and_the_joints_keep_theirs(profile):
    angles = np.random.default_rng(3).uniform(-1.0, 1.0, (400, 3))
    sc = load_scenario("attitude_global_double").replace(base_encoder_resolution_deg=0.05)
    if profile == "lab":     # the edge noise off: the readings are then the quantiser's closed form
        sc = sc.replace(rig={"profile": "lab", "effects": {"encoder_noise": {"enabled": False}}})
    y = _readings(sc, angles)
    for col, res in ((0, RES_B), (1, RES), (2, RES)):
        expect = res * np.round(angles[:, col] / res)          # round half to even, as the rig's quantiser
        np.testing.assert_allclose(y[:, col], expect, rtol=0, atol=1e-15)
    assert np.max(np.abs(y[:, 0] - angles[:, 0])) <= RES_B / 2 * (1 + 1e-9)
    exact = _readings(sc.replace(base_encoder_resolution_deg=0.0), angles)
    np.testing.assert_array_equal(exact[:, 0], angles[:, 0])  # 0: an exact base reading
    same = _readings(sc.replace(base_encoder_resolution_deg=None), angles)
    np.testing.assert_allclose(same[:, 0], RES * np.round(angles[:, 0] / RES), rtol=0, atol=1e-15)


def test_the_scenario_key_is_read_recorded_and_checked(tmp_path):
    base = load_scenario("attitude_global_double")
    assert base.base_encoder_resolution_deg is None and base.base_encoder_res == base.encoder_res
    assert "base_encoder_resolution_deg" not in base.to_dict()["sensors"]     # other records unchanged
    d = base.to_dict()
    d["sensors"]["base_encoder_resolution_deg"] = 0.09
    sc = load_scenario(d)
    assert sc.base_encoder_res == pytest.approx(math.radians(0.09), rel=1e-15)
    assert sc.encoder_res == pytest.approx(math.radians(0.18), rel=1e-15)
    assert load_scenario(sc.to_dict()).to_dict() == sc.to_dict()
    d["sensors"]["base_encoder_resolution_deg"] = -1.0
    with pytest.raises(ScenarioError, match="base_encoder_resolution_deg"):
        load_scenario(d)


@pytest.mark.parametrize("name,kw,rig", [
    ("attitude_global_single", dict(controller="SMC-RSSI-implicit", torque_limit_scale=5.0), None),
    ("position_global_double", dict(controller="K22"), None),
    ("attitude_global_double", dict(controller="PID", duration=8.0), {"profile": "lab"}),   # edge noise on
])
def test_both_engines_read_the_base_encoder_alike(name, kw, rig):
    sc = load_scenario(name, **kw).replace(base_encoder_resolution_deg=0.05)
    if rig:
        sc = sc.replace(rig=rig)
    ref, res = both(sc)
    assert_same_run(ref, res)
    enc_b = ref.log["enc"][:, 0]
    assert np.allclose(enc_b / RES_B, np.round(enc_b / RES_B), rtol=0, atol=1e-6)
    assert not np.allclose(enc_b / RES, np.round(enc_b / RES), rtol=0, atol=1e-6)


def test_a_finer_base_encoder_takes_the_10ms_implicit_law_under_the_bar():
    """attitude_global single, 0.18° joints, 5× limits (one of the cells where the implicit law at 10 ms
    misses the 1.3× bar against the explicit law at 1 ms): the base angle is in both joints' references
    (r1 = rg1 − qb, r2 = rg2 − qb − q1), so its quantisation noise is in e. With the base read exactly the
    implicit law's ensemble median drops by more than a fifth and comes within 1.3× of the explicit law's
    at 1 ms with the 0.18° base; on attitude_local (no base in the references, only in G_n) it changes the
    median by a few per cent at most."""
    def median(name, ctrl, Ts, b, n=6):
        sc = load_scenario(name, controller=ctrl, Ts=Ts, torque_limit_scale=5.0).replace(
            base_encoder_resolution_deg=b)
        return float(np.median([simulate(scenario=m).metrics["rmse"]
                                for m in member_scenarios(sc, EnsembleSpec(n=n))]))
    coarse = median("attitude_global_single", "SMC-RSSI-implicit", 0.01, None)
    exact = median("attitude_global_single", "SMC-RSSI-implicit", 0.01, 0.0)
    explicit = median("attitude_global_single", "SMC-RSSI", 0.001, None, n=3)
    assert coarse > 1.3 * explicit            # the miss itself (1.45× with 16 members)
    assert exact < 0.8 * coarse and exact < 1.3 * explicit
    local = [median("attitude_local_single", "SMC-RSSI-implicit", 0.01, b) for b in (None, 0.0)]
    assert local[1] == pytest.approx(local[0], rel=0.05)     # (only G_n(q, qb) reads it there)


def test_the_run_verbs_take_base_resolution_checked_against_the_schema():
    import argparse

    from obm_control.apps import flags
    from obm_control.apps.simulate import format_text, run
    from obm_msgs_py.errors import UsageError
    ap = argparse.ArgumentParser()
    ap.add_argument("scenario", nargs="?")
    flags.add_scenario_overrides(ap, rig_profile=True)
    sc = flags.load_scenario_from_args(ap.parse_args(["attitude_global_single", "--base-resolution", "0.09"]))
    assert sc.base_encoder_resolution_deg == 0.09 and sc.encoder_resolution_deg == 0.18
    assert "encoder 0.18 deg (base 0.09 deg)" in format_text(sc, run(scenario=sc.replace(duration=0.5)))
    with pytest.raises(UsageError, match=r"^--base-resolution -1: must be between 0 and 90 deg$"):
        flags.load_scenario_from_args(ap.parse_args(["--base-resolution", "-1"]))
