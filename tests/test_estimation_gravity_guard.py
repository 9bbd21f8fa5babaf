"""The gravity-aided EKF's consistency guard (obm_estimation/gravity_aided/guard.py): its windowed
NIS test against the closed form of an exponential mean, the hand-over to the gyro-only method when
the arm does something the rigid-arm model cannot explain, and the lab rig's closed loop, which the
unguarded estimator loses (docs/estimation.md, "The consistency guard")."""
from __future__ import annotations

import math

import numpy as np
import pytest

from obm_estimation.gravity_aided.guard import ConsistencyGuard
from obm_estimation.resonant import ResonantConfig, ResonantEstimator
from obm_plant.params import load_rig_params

from test_estimation_gravity import TS, _est, held_still


def _first(pred, n):
    return next(k for k in range(n) if pred(k))


def test_guard_trips_and_releases_at_the_closed_form_samples():
    """Levels 7.5 / 1.125, a = Ts / 0.2 s = 0.05, T_r = 1 s = 100 samples, two members.
    * One member inconsistent (NIS 100), the other consistent (0.75): the minimum stays below the
      trip level, no trip (the guard tests the arm, not the bank's choice of base model).
    * Both at NIS v = 100 from a zero mean: n̄_n = v (1 − (1 − a)^n) first exceeds 7.5 at n = 2.
    * Then NIS 0: n̄ decays as n̄_2 (1 − a)^m; it is below 1.125 from m* on and the guard releases
      after 100 such samples. A NaN leaves the mean as it is.
    * A second trip: the hold needs 200 calm samples (doubled)."""
    a = 0.05
    g = ConsistencyGuard(7.5, 1.125, 0.2, 1.0, TS, members=2)
    assert not any(g.step([100.0, 0.75]) for _ in range(500)) and g.trips == 0
    g.reset()
    held = [g.step([100.0, 100.0]) for _ in range(2)]
    n_trip = _first(lambda n: 100.0 * (1 - (1 - a) ** (n + 1)) > 7.5, 10)
    assert n_trip == 1 and held == [False, True] and g.trips == 1
    top = g.mean
    assert top == pytest.approx(100.0 * (1 - (1 - a) ** 2), rel=1e-12)
    g.step([math.nan, math.nan])
    assert g.mean == top
    m_star = _first(lambda m: top * (1 - a) ** (m + 1) < 1.125, 1000)   # first zero-step below 1.125
    hold = [g.step([0.0, 0.0]) for _ in range(m_star + 105)]
    assert abs(hold.index(False) - (m_star + 99)) <= 1, (hold.index(False), m_star)   # the 100th below
    assert not g.holding and g.trips == 1
    for _ in range(3):
        g.step([1e3, 1e3])
    assert g.holding and g.trips == 2
    top2 = g.mean
    calm = [g.step([0.0, 0.0]) for _ in range(2000)]
    m2 = _first(lambda m: top2 * (1 - a) ** (m + 1) < 1.125, 2000)
    assert abs(calm.index(False) - (m2 + 199)) <= 1, (calm.index(False), m2)        # doubled: the 200th
    with pytest.raises(ValueError, match="0 < release < trip"):
        ConsistencyGuard(1.0, 2.0, 0.2, 1.0, TS)


def test_an_arm_motion_the_model_cannot_explain_hands_over_to_the_gyro_only_method():
    """Arm held still at q = (30°, 60°), base 4° + 1° sin(0.1 t) (the held-still record of
    test_estimation_gravity). The encoders of link 2 then read a 5 Hz, 1° motion that the told
    torque does not produce (what a compliant transmission does to a rigid-arm model): the guard
    trips in the first second and the output from there on is, sample for sample, the gyro-only
    method's on the same gyro record (so 4° off: no gyro-only method sees a static tilt). The clean
    record never trips and stays within 0.1°. The stream (push) and the offline run agree."""
    p = load_rig_params()
    t, qb, y, enc, tau = held_still(p, [30.0, 60.0], T=20.0)
    clean = _est(p)
    r0 = clean.run(y, enc, tau)
    assert clean.guard.trips == 0
    assert math.degrees(math.sqrt(np.mean((r0["qb"] - qb)[t > 10.0] ** 2))) < 0.1
    res = p.encoder_res
    bent = enc.copy()
    bent[:, 1] = res * np.round((math.radians(60.0) + math.radians(1.0) * np.sin(2 * math.pi * 5.0 * t)) / res)
    est = _est(p)
    r = est.run(y, bent, tau)
    gyro_only = ResonantEstimator(ResonantConfig(), TS).run(y)
    k_trip = int(np.argmax(r["fallback"] & (t >= 1.0)))
    assert est.guard.trips >= 1 and r["fallback"][int(1.0 / TS):].all()
    np.testing.assert_array_equal(r["qb"][k_trip:], gyro_only["qb"][k_trip:])
    assert math.degrees(np.mean(np.abs(r["qb"] - qb)[t > 10.0])) > 3.0
    stream = _est(p)
    out = [stream.push(y[k], bent[k], tau[k - 1] if k else None) for k in range(t.size)]
    np.testing.assert_allclose([o.qb for o in out], r["qb"], rtol=0, atol=1e-12)
    assert [o.fallback for o in out] == r["fallback"].tolist()
    assert out[-1].status == "gyro-fallback" and out[-1].n_guard_trips == est.guard.trips


@pytest.mark.slow
def test_the_lab_rig_keeps_the_loop_with_the_guard():
    """ship_A1_position_global, K22, lab rig (a compliant link 2 the estimator's model lacks): without
    the guard the loop is lost (ē > 50 mm, the arm thrown around); with it ē is the gyro-only
    method's (`resonant` in the loop: 2.4 mm), and the base angle the controller used is within
    10 % of resonant's."""
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    sc = load_scenario("ship_A1_position_global", controller="K22").replace(base_source="estimator",
                                                                               rig={"profile": "lab"})

    def win(est):
        return simulate(scenario=sc.replace(estimator=est)).metrics["rmse_window"]
    lost = win({"method": "gravity_aided", "guard_nis": 0})
    kept = win({"method": "gravity_aided"})
    ref = win({"method": "resonant"})
    assert lost["rmse"] > 50.0, lost
    assert kept["rmse"] < 2.0 * ref["rmse"] and kept["rmse"] < 5.0, (kept, ref)
    assert abs(kept["base_rmse_deg"] / ref["base_rmse_deg"] - 1.0) < 0.1, (kept, ref)
