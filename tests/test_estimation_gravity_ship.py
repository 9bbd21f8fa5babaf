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


def _roll_spectrum_rate_variance(w0, z0, wf, zf):
    """E[q̇b²] of the linear roll model per unit σ_f², by quadrature of its spectrum:
    (1/π) ∫_0^∞ ω² 4 ζ_f ω_f³ / (|ω_0² − ω² + 2jζ_0ω_0ω|² |ω_f² − ω² + 2jζ_fω_fω|²) dω."""
    from scipy.integrate import quad

    def s(w):
        h0 = (w0 ** 2 - w ** 2) ** 2 + (2 * z0 * w0 * w) ** 2
        hf = (wf ** 2 - w ** 2) ** 2 + (2 * zf * wf * w) ** 2
        return w * w * 4 * zf * wf ** 3 / (h0 * hf)
    pts = sorted((w0, wf))
    return sum(quad(s, a, b, limit=400)[0] for a, b in ((0, pts[0]), (pts[0], pts[1]), (pts[1], np.inf))) / math.pi


def test_sea_intensity_from_the_gyro_variance():
    """[GA-SEA]: each band's stationary E[q̇b²] per unit σ_f² (a Lyapunov solution) equals the quadrature
    of the model's spectrum; on a synthetic sea drawn from the 3 rad/s band's own model with σ_f = 0.3
    rad/s² (exact discretisation, the arm held still by the torque [2.1]–[2.6] needs, gyro σ 8°/s),
    a filter started at σ_f = 0.05 reads the gyro's variance and settles within 15 % of 0.3 (median over
    40–120 s; measured 0.297), and its base-angle error is then that of a filter told σ_f = 0.3 within
    10 % (measured 0.207° and 0.205°, the base 6.8° rms)."""
    from scipy.linalg import cholesky
    from obm_estimation.gravity_aided.kernel import roll_model
    from obm_plant.dynamics import base_coupling, gravity
    from obm_plant.sensors import RateGyro
    p = load_rig_params()
    sg, Ts = math.radians(8.0), 0.01
    rig = {"params": p, "tau_max": (10.0, 10.0), "encoder_res": p.encoder_res, "gyro_sigma": sg}
    cfg = {"method": "gravity_aided", "base_model": "roll", "omega_0": 2.236, "zeta_0": 0.11, "zeta_f": 0.1,
           "omega_f": [1.5, 3.0, 6.0], "bank_sigma_jerk": 0, "sigma_f_track_s": 20.0, "guard_nis": 0}
    est = make_estimator({**cfg, "sigma_f": 0.05}, Ts, rig=rig)
    for w, g in zip(cfg["omega_f"], est._rate_gain):
        assert g == pytest.approx(_roll_spectrum_rate_variance(2.236, 0.11, w, 0.1), rel=1e-6)
    Ab, cb, Qb, _, _ = roll_model(2.236, 0.11, 3.0, 0.1, 0.3, Ts)
    from scipy.linalg import expm
    Phi, L = expm(Ab * Ts), cholesky(Qb + 1e-18 * np.eye(4), lower=True)
    rng = np.random.default_rng(7)
    K = 12001
    xb, X = np.zeros(4), np.empty((K, 4))
    for k in range(K):
        X[k] = xb
        xb = Phi @ xb + L @ rng.standard_normal(4)
    q = np.deg2rad([30.0, 60.0])
    tau = np.array([gravity(p, q, x[0]) + base_coupling(p, q, [0.0, 0.0], x[1], cb @ x) for x in X])
    gyro = RateGyro(sg, seed=3)
    y = np.array([gyro.sample(x[1], Ts) for x in X])
    enc = np.tile(p.encoder_res * np.round(q / p.encoder_res), (K, 1))
    t = np.arange(K) * Ts
    sf = []
    qb_lo = []
    for k in range(K):
        qb_lo.append(est.push(y[k], enc[k], tau[k - 1] if k else None).qb)
        sf.append(est.sigma_f_hat)
    late = t >= 40.0
    assert np.median(np.array(sf)[late]) == pytest.approx(0.3, rel=0.15), np.median(np.array(sf)[late])
    ref = make_estimator({**cfg, "sigma_f": 0.3, "sigma_f_track_s": 0.0}, Ts, rig=rig)
    qb_ref = [ref.push(y[k], enc[k], tau[k - 1] if k else None).qb for k in range(K)]
    e_lo = math.sqrt(np.mean((np.array(qb_lo) - X[:, 0])[late] ** 2))
    e_ref = math.sqrt(np.mean((np.array(qb_ref) - X[:, 0])[late] ** 2))
    assert e_lo == pytest.approx(e_ref, rel=0.10), (math.degrees(e_lo), math.degrees(e_ref))
    r = make_estimator({**cfg, "sigma_f": 0.05}, Ts, rig=rig).run(y[:600], enc[:600], tau[:600])
    np.testing.assert_array_equal(r["qb"], qb_lo[:600])                  # run = push, sample by sample
