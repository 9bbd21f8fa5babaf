"""gravity_aided with the ``roll`` base model as a ship model ([GA-SHIP]): the hull's cubic stiffness
and a bank of roll-moment bands.

The hull term is checked against the plant's own ship model ([7.29], ``obm_plant.ship_roll``); the
estimator on a hardening hull (ship B) against the oracle that knows the true hull and the TRUE
encounter frequency (``obm_control.gravity_oracle``), which is a different filter (one member, the
frequency and the force intensity from the truth)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from obm_control import gravity_oracle as go
from obm_control.ship_records import arm_record, scores, ship_scenario
from obm_estimation import make_estimator, scenario_rig
from obm_estimation.gravity_aided import GravityAidedConfig
from obm_estimation.gravity_aided.kernel import k_deriv, k_payload
from obm_plant.dynamics import k_forward
from obm_plant.params import load_rig_params, with_payload
from obm_plant.scenario import load_scenario
from obm_plant.schema import EstimatorBlock
from obm_plant.ship_roll import DAMPING, SHIP_MODELS, STIFFNESS, make_ship_roll

#: the ship bank of docs/estimation.md ("A ship model"), as the committed ship-B scenario gives it
SHIP = dict(load_scenario("ship_B2_position_global_hull").estimator)


def test_the_cubic_hull_is_the_ship_models_acceleration():
    """The EKF's model of a roll member gives q̈b = f − d q̇b − k qb − c qb³, the plant's ship
    acceleration ([7.29], ``ShipRollMotion.accel``), in the base row and in the acceleration the arm's
    dynamics see; the jerk member (no hull) has no cubic term."""
    p = load_rig_params()
    rig = {"params": p, "tau_max": (10.0, 10.0), "encoder_res": p.encoder_res, "gyro_sigma": 0.1}
    w0 = math.sqrt(STIFFNESS)
    assert SHIP["omega_0"] == pytest.approx(w0, rel=1e-4) and SHIP["cubic"] == SHIP_MODELS["B"]
    assert 2.0 * SHIP["zeta_0"] * SHIP["omega_0"] == pytest.approx(DAMPING, rel=1e-3)   # the scenario: ship B
    ga = make_estimator({**SHIP, "omega_0": w0, "zeta_0": DAMPING / (2.0 * w0), "bank_sigma_jerk": 100.0}, 0.01,
                        rig=rig)
    hull = make_ship_roll("B2")
    assert len(ga.members) == 6                                       # five bands + the jerk member
    x_arm = (0.3, 1.2, 0.4, -0.7)
    for i, (q, dq, f) in enumerate([(0.15, 0.3, 0.2), (-0.08, -0.5, 0.05)]):
        m = ga.members[i]
        m.x[:4], m.x[4:8] = x_arm, (q, dq, f, 0.1)
        d = np.zeros(m.nx)
        w = np.empty(m.pn.shape[0])
        k_deriv(m.pn, ga.l2, ga.rho, w, m.Ab, m.cb, m.x, 0.02, -0.01, d)
        ddqb = hull.accel(q, dq, f)
        assert d[5] == pytest.approx(ddqb, rel=1e-12)
        k_payload(m.pn, ga.l2, ga.rho, m.x[-1], w)
        a1, a2 = k_forward(w, *x_arm, q, dq, ddqb, 0.02, -0.01)
        assert (d[2], d[3]) == (pytest.approx(a1, rel=1e-12), pytest.approx(a2, rel=1e-12))
        a1_lin, _ = k_forward(w, *x_arm, q, dq, ddqb + SHIP_MODELS["B"] * q ** 3, 0.02, -0.01)
        assert abs(a1_lin - a1) > 1e-3 * abs(a1)                      # the cubic term matters here
    assert ga.members[-1].pn.shape[0] == ga.pn.shape[0] == 16         # the jerk member: no hull


def test_omega_f_list_is_a_bank_and_is_validated():
    assert GravityAidedConfig.from_dict({"base_model": "roll", "omega_f": [2, 4.5]}).omega_f == (2.0, 4.5)
    assert GravityAidedConfig.from_dict({"omega_f": 3}).omega_f == (3.0,)
    for bad in ([], [1.0] * 9, [2.0, -1.0], [2.0, float("nan")]):
        with pytest.raises(ValueError, match="omega_f"):
            GravityAidedConfig.from_dict({"base_model": "roll", "omega_f": bad})
    assert EstimatorBlock(method="gravity_aided", omega_f=[1.5, 3.0], cubic=-30).omega_f == [1.5, 3.0]
    with pytest.raises(ValueError):
        EstimatorBlock(method="gravity_aided", omega_f=[1.0] * 9)
    with pytest.raises(ValueError, match="cubic"):
        GravityAidedConfig.from_dict({"base_model": "roll", "cubic": float("inf")})
    with pytest.raises(ValueError, match="cubic"):
        GravityAidedConfig.from_dict({"cubic": 200.0})                # the band model has no hull


@pytest.fixture(scope="module")
def ship_b2():
    sc = ship_scenario("B2", "position_global")
    return sc, arm_record(sc)


def test_ship_bank_on_a_hardening_hull_is_near_the_oracle(ship_b2):
    """Ship B2 (c = 200), position_global, 40–160 s: the bank with the hull and without the encounter
    frequency comes within 0.8–1.3× of the oracle that knows the hull and the frequency (measured
    0.088° against 0.084°); leaving the cubic term out costs ≥ 1.3× (0.155° measured for the linear
    hull) and the default band model ≥ 1.6× (0.183°). The stream gives the offline run's values."""
    sc, rec = ship_b2
    nominal = load_rig_params()
    rig = scenario_rig(sc, nominal)
    y, z, tau = rec["gyro"], rec["enc"], rec["tau"]
    oracle = go.OracleEstimator(sc, with_payload(nominal, sc.payload_width_mm), rig, hull="true")
    e_oracle = scores([oracle.push(y[k], z[k], tau[k - 1] if k else None).qb for k in range(y.size)], rec)["window"]
    ship = SHIP
    r = make_estimator(ship, sc.Ts, rig=rig).run(y, z, tau)
    e_ship = scores(r["qb"], rec)["window"]
    e_linear = scores(make_estimator({**SHIP, "cubic": 0.0}, sc.Ts, rig=rig).run(y, z, tau)["qb"], rec)["window"]
    e_band = scores(make_estimator({"method": "gravity_aided"}, sc.Ts, rig=rig).run(y, z, tau)["qb"], rec)["window"]
    assert 0.8 < e_ship / e_oracle < 1.3, (e_ship, e_oracle)
    assert e_linear > 1.3 * e_ship, (e_linear, e_ship)
    assert e_band > 1.6 * e_ship, (e_band, e_ship)
    est = make_estimator(ship, sc.Ts, rig=rig)
    n = 300
    pushed = [est.push(y[k], z[k], tau[k - 1] if k else None).qb for k in range(n)]
    np.testing.assert_allclose(pushed, r["qb"][:n], rtol=0.0, atol=1e-12)


def test_the_true_hull_oracle_is_the_bound_on_ship_b(ship_b2):
    """The linear oracle is no bound on the hardening hull: told the cubic term (``hull="true"``) its
    error falls below 0.6× the linear oracle's (measured 0.084° against 0.184°)."""
    sc, rec = ship_b2
    nominal = load_rig_params()
    rig = scenario_rig(sc, nominal)
    p = with_payload(nominal, sc.payload_width_mm)
    y, z, tau = rec["gyro"], rec["enc"], rec["tau"]
    out = {}
    for hull in ("linear", "true"):
        est = go.OracleEstimator(sc, p, rig, hull=hull)
        out[hull] = scores([est.push(y[k], z[k], tau[k - 1] if k else None).qb for k in range(y.size)], rec)["window"]
    assert out["true"] < 0.6 * out["linear"], out
    with pytest.raises(ValueError, match="hull"):
        go.OracleEstimator(sc, p, rig, hull="cubic")
