"""obm_control.gravity_oracle: the gravity-aided bound's oracle, offline and in the closed loop.

The oracle's model is the truth (ship A is linear), so its own covariance must predict its error, the
arm must be worth far more than the gyro alone, and in the loop the base-encoder branch must show the
base encoder's quantisation (closed form res/√12)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from obm_control import gravity_oracle as go
from obm_control import gravity_study as gs
from obm_estimation import scenario_rig
from obm_plant.params import load_rig_params, with_payload


@pytest.fixture(scope="module")
def record():
    sc = gs.ship_scenario("A1", "attitude_global", duration=60.0)
    return sc, gs.arm_record(sc)


def _run(sc, rec, arm):
    nominal = load_rig_params()
    est = go.OracleEstimator(sc, with_payload(nominal, sc.payload_width_mm), scenario_rig(sc, nominal), arm=arm)
    out = [est.push(rec["gyro"][k], rec["enc"][k], rec["tau"][k - 1] if k else None) for k in range(rec["t"].size)]
    m = rec["t"] >= 20.0
    qb = np.array([o.qb for o in out])
    sigma = np.array([o.sigma_qb for o in out])
    return math.sqrt(np.mean((qb - rec["qb"])[m] ** 2)), float(np.median(sigma[m]))


def test_oracle_covariance_predicts_its_error_and_the_arm_beats_the_gyro(record):
    sc, rec = record
    err, sigma = _run(sc, rec, arm=True)
    assert 0.7 < err / sigma < 1.4, (math.degrees(err), math.degrees(sigma))     # measured 0.92
    assert math.degrees(err) < 0.12                       # the bound section: 0.081° over 40–160 s
    gyro_err, _ = _run(sc, rec, arm=False)
    assert gyro_err > 5.0 * err, (math.degrees(gyro_err), math.degrees(err))     # measured 9×


def test_oracle_in_the_loop_and_the_encoder_reference():
    r = go.closed_loop(case="A1", problem="position_global", law="PID", members=1, duration=60.0)
    assert r["n"] == 2
    quantum = math.radians(0.18)                          # the base encoder of the ship scenarios
    for b in r["encoder"]["base_rmse_deg"]:
        assert b == pytest.approx(math.degrees(quantum / math.sqrt(12.0)), rel=0.05)
    # the controller read the oracle: its base error is the oracle's (0.12–0.13° here), not the encoder's
    assert all(0.06 < b < 0.2 for b in r["oracle"]["base_rmse_deg"])
    # the task's error grows with the base error, through the lever of the pose (3.4–3.6 mm per degree)
    assert 1.1 < r["ratio"] < 2.0, r["ratio"]


def test_lab_bound_with_every_effect_off_is_the_ideal_bound(record):
    """With the lab effects all off the torque on the links is the clipped command, exactly, and the
    lab bound is the ideal profile's oracle (another plant kernel, the same physics)."""
    from obm_plant.lab import EFFECTS
    r = go.lab_bound(case="A1", effects={e: {"enabled": False} for e in EFFECTS}, grid=((2e-6,), (2e-7,)),
                     duration=60.0)
    assert r["torque_difference_rms_Nm"] == [0.0, 0.0]
    assert r["oracle_link_torque"]["window"] == r["oracle_commanded_torque"]["window"]
    sc, rec = record
    ideal = gs.estimate_case(rec, methods=("oracle",))["oracle"]["window"]      # 40–60 s: 0.072°
    assert r["oracle_link_torque"]["window"] == pytest.approx(ideal, rel=0.15)


def test_lab_bound_knowing_the_link_torques_beats_the_command():
    """On the lab rig the commanded torque is not what acts on the links (friction, current loops,
    delay, the compliant link 2: 5–6 mN m rms apart); told the link torques the oracle is better."""
    r = go.lab_bound(case="A1", grid=((2e-6, 3e-5), (3e-5, 1e-4)), duration=60.0)
    assert all(3e-3 < d < 1e-2 for d in r["torque_difference_rms_Nm"]), r["torque_difference_rms_Nm"]
    link, cmd = r["oracle_link_torque"]["window"], r["oracle_commanded_torque"]["window"]
    assert link < 0.2 and cmd > 1.3 * link, (link, cmd)                     # measured 0.152°, 0.277°
