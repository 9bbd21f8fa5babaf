"""Gravity-aided base estimation on the closed loop: study, bounds and sensitivities.

The arm is the sensor, so the data come from a closed-loop run: the scenario ``ship_<case>_<problem>``
(the six ship cases A1…C2; the three files A1, B2, C2 with their oscillation case replaced for the
others) is run with the **base encoder** feeding the controller (the task does not depend on the
estimate), and the estimators run causally on the logged encoder readings q1, q2, gyro readings and
commanded torques (:func:`arm_record`). Scored like the closed loop: base-angle RMSE over the window
40–160 s and over the whole run.

:func:`estimate_case` runs, on one record: ``gravity_aided`` (the estimator as configured), the
``oracle`` (the same EKF with every parameter from the truth: the true payload, and as base model the
true linear ship [7.29] driven by a narrowband force at the power-weighted wave-line frequency × the
TRUE encounter multiplier m(t), :func:`obm_estimation.bounds.ship_force_model`), the ``gyro_oracle``
(that base model's Kalman filter on the gyro alone, :func:`obm_estimation.bounds.ship_force_kf`) and
``resonant`` (the online gyro-only method). Perturbations of the record for the sensitivities:
``torque_gain`` (the torque the estimator is told is τ/(1 + ε): a torque-constant error ε),
``friction`` (Coulomb friction [N m] per joint the model does not know, opposing the true joint
velocity), ``payload_width_mm`` (the plant's payload; the estimator keeps the nominal one).
"""
from __future__ import annotations

import time

import numpy as np

from obm_estimation import make_estimator, scenario_rig
from obm_estimation.bounds import ship_force_model
from obm_estimation.gravity_aided import GravityAidedConfig, GravityAidedEstimator
from obm_plant.params import load_rig_params, with_payload
from obm_plant.scenario import load_scenario
from obm_plant.ship_roll import CASES, DAMPING, STIFFNESS, WAVE_MODELS, make_ship_roll

from .runner import simulate

PROBLEMS = ("attitude_local", "attitude_global", "position_global")
WINDOW = (40.0, 160.0)
ZF = 0.1          # the oracle force resonator's damping ratio (as obm_estimation.bounds)

__all__ = ["CASES", "PROBLEMS", "ship_scenario", "arm_record", "estimate_case", "run"]


def ship_scenario(case: str, problem: str = "attitude_global", *, seed: int = 0, **overrides):
    """The ship-at-sea scenario of ``case`` and ``problem`` (base encoder unless overridden)."""
    base = case if case in ("A1", "B2", "C2") else "A1"
    kw = {"base_source": "encoder", **overrides}
    sc = load_scenario(f"ship_{base}_{problem}", **kw)
    osc = dict(sc.oscillation)
    osc["case"], osc["seed"] = case, seed
    return sc.replace(oscillation=osc)


def arm_record(scenario, nominal=None) -> dict:
    """The closed-loop log of ``scenario`` (t, true q, q̇, qb, encoder q1 q2, gyro, commanded τ)."""
    res = simulate(scenario=scenario, nominal=nominal)
    L = res.log
    return {"t": L["t"], "q": L["q"], "dq": L["dq"], "qb": L["qb"], "enc": L["enc"][:, 1:3], "gyro": L["gyro"],
            "tau": L["tau"], "scenario": scenario, "metrics": res.metrics}


def _rmse(e, m) -> float:
    return float(np.rad2deg(np.sqrt(np.mean(e[m] ** 2))))


def _scores(qhat, rec) -> dict:
    t, e = rec["t"], qhat - rec["qb"]
    win = (t >= WINDOW[0]) & (t <= WINDOW[1])
    return {"window": round(_rmse(e, win), 4), "all": round(_rmse(e, np.ones_like(t, dtype=bool)), 4)}


def oracle_base_model(scenario, Ts: float, R: float):
    """(A_b, c_b, Q_b, h_b, P0_b) per sample of the true ship + force model, and the per-sample force
    frequency: x_b = [qb, q̇b, f, ḟ, b] (:func:`obm_estimation.bounds.ship_force_model`)."""
    osc = scenario.oscillation
    case = osc["case"]
    onset = float(osc.get("onset", 0.0))
    motion = make_ship_roll(case, duration=scenario.duration - onset, seed=osc.get("seed", 0))
    G_w, G_A = WAVE_MODELS[case[1]]
    a2 = (G_A * motion.A) ** 2
    w0 = float(np.sum(a2 * G_w * motion.w) / a2.sum())
    sf = 0.5 * a2.sum() * 4.0 * ZF * w0 ** 3
    t = np.arange(scenario.n_steps + 1) * Ts
    tau = np.clip(t - onset - 0.5 * Ts, 0.0, None)
    wf = w0 * motion.freq(tau)
    A = np.zeros((5, 5))
    A[0, 1], A[1, 0], A[1, 1], A[1, 2] = 1.0, -STIFFNESS, -DAMPING, 1.0
    A[2, 3] = 1.0
    cb = np.array([-STIFFNESS, -DAMPING, 1.0, 0.0, 0.0])
    hb = np.array([0.0, 1.0, 0.0, 0.0, 1.0])
    P0 = np.array([1e-8, 1e-8, sf / (4 * ZF * w0 ** 3), sf / (4 * ZF * w0), 1e-8])
    return A, cb, hb, P0, wf, sf, onset


def double_base_model(scenario):
    """(A_b, c_b, h_b, P0_b) of the ``double`` base (5° at π and 5° at 2π rad/s, frequencies known,
    amplitudes and phases not): x_b = [qb, q̇b, s, ṡ] with s the 2π component."""
    w1, w2 = np.pi, 2.0 * np.pi
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[1, 0], A[1, 2] = -w1 ** 2, w1 ** 2 - w2 ** 2
    A[3, 2] = -w2 ** 2
    a = np.deg2rad(5.0)
    P0 = np.array([2 * a * a, a * a * (w1 ** 2 + w2 ** 2), a * a, (a * w2) ** 2])
    return A, A[1].copy(), np.array([0.0, 1.0, 0.0, 0.0]), P0


def _base_schedule(sc, Ts: float, R: float):
    """The oracle's base model per sample: a function k -> (A_b, Q_b) (None: unchanged), c_b, h_b, P0_b,
    onset [s]."""
    osc = sc.oscillation
    if osc["model"] == "ship_roll":
        A, cb, hb, P0, wf, sf, onset = oracle_base_model(sc, Ts, R)
        state = {"last": None}

        def at(k):
            if wf[k] == state["last"]:
                return None
            state["last"] = wf[k]
            Ab = A.copy()
            Ab[3, 2], Ab[3, 3] = -wf[k] ** 2, -2.0 * ZF * wf[k]
            _, Q = ship_force_model(DAMPING, STIFFNESS, wf[k], ZF, sf, R, Ts, 0.05)
            return Ab, np.ascontiguousarray(Q)
        return at, cb, hb, P0, onset
    if osc["model"] == "double":
        A, cb, hb, P0 = double_base_model(sc)
        Q = np.diag([0.0, 0.0, 0.0, 0.0]) + 1e-12 * np.eye(4)
        return (lambda k: (A, Q) if k == 0 else None), cb, hb, P0, float(osc.get("onset", 0.0))
    raise ValueError(f"no oracle base model for oscillation {osc['model']!r}")


def _oracle(rec, true_params, rig, R, *, arm: bool = True) -> np.ndarray:
    """q̂b per sample of the oracle: the EKF on the arm with the true payload and the true base model
    (``arm=False``: the same base model's Kalman filter on the gyro alone, the gyro-only bound). The
    base is known to be at rest before the onset; its prior P0_b starts at the onset."""
    sc = rec["scenario"]
    Ts = sc.Ts
    at, cb, hb, P0, onset = _base_schedule(sc, Ts, R)
    nb_ = cb.size
    A0, Q0 = at(0)
    p = true_params if arm else true_params.replace(g=0.0)
    est = GravityAidedEstimator(GravityAidedConfig(payload="fixed", noise_inflation=1.0), Ts, params=p, tau_max=rig["tau_max"],
                                encoder_res=rig["encoder_res"], gyro_sigma=rig["gyro_sigma"],
                                base_model=(A0, cb, Q0, hb, P0))
    y, z, tau = rec["gyro"], rec["enc"], rec["tau"]
    if not arm:                      # gyro alone: the arm's rows carry nothing (encoders "missing")
        z = np.full_like(z, np.nan)
        tau = np.zeros_like(tau)
    out = np.empty(y.size)
    started = False
    sl = slice(4, 4 + nb_)
    for k in range(y.size):
        m = at(k) if k else None
        if m is not None:
            est.Ab, est.Qb = m
        if k * Ts < onset - 1e-9:      # at rest: the base states pinned at 0
            est.x[sl] = 0.0
            est.P[sl, :] = 0.0
            est.P[:, sl] = 0.0
        elif not started:
            est.P[sl, sl] = np.diag(P0)
            started = True
        o = est.push(y[k], z[k], tau[k - 1] if k else None)
        out[k] = o.qb
    return out


def perturb_torque(rec, *, torque_gain: float = 0.0, friction=(0.0, 0.0)) -> np.ndarray:
    """The torque the estimator is told: the commanded one with an unknown error. The plant applied
    τ_cmd; a model with torque constant (1 + ε) too large believes τ_cmd (1 + ε); unknown Coulomb
    friction F (opposing the true joint velocity) means the model believes F sign(q̇) more torque
    reaches the link than does."""
    tau = rec["tau"] * (1.0 + torque_gain)
    tau = tau + np.asarray(friction)[None, :] * np.sign(rec["dq"])
    return tau


def estimate_case(rec, *, cfg=None, nominal=None, methods=("gravity_aided", "oracle", "gyro_oracle", "resonant"),
                  torque=None) -> dict:
    """RMSE [deg] {method: {"window", "all"}} of the base estimators on one record (see module)."""
    sc = rec["scenario"]
    nominal = nominal or load_rig_params()
    true_params = with_payload(nominal, sc.payload_width_mm)
    rig = scenario_rig(sc, nominal)
    sigma = rig["gyro_sigma"]
    tau = rec["tau"] if torque is None else torque
    out = {}
    for m in methods:
        w0 = time.perf_counter()
        if m == "gravity_aided":
            est = make_estimator({"method": "gravity_aided", **(cfg or {})}, sc.Ts, rig=rig)
            r = est.run(rec["gyro"], rec["enc"], tau)
            q = r["qb"]
            out["m2_final"] = round(float(r["m2"][-1]), 6)
            out["sigma_qb_median_deg"] = round(float(np.rad2deg(np.median(r["sigma_qb"]))), 4)
        elif m == "oracle":
            q = _oracle({**rec, "tau": tau}, true_params, rig, sigma ** 2)
        elif m == "gyro_oracle":
            q = _oracle({**rec, "tau": tau}, true_params, rig, sigma ** 2, arm=False)
        else:
            q = make_estimator({"method": m}, sc.Ts).run(rec["gyro"])["qb"]
        out[m] = _scores(np.asarray(q), rec)
        out[f"{m}_wall_s"] = round(time.perf_counter() - w0, 3)
    return out


def run(*, cases=CASES, problem: str = "attitude_global", seed: int = 0, cfg=None,
        methods=("gravity_aided", "resonant"), payload_width_mm=None) -> list:
    """The study: one record per case (``problem``'s task, base encoder in the loop) and the RMSE of
    each method on it."""
    res = []
    for c in cases:
        w0 = time.perf_counter()
        kw = {} if payload_width_mm is None else {"payload_width_mm": payload_width_mm}
        rec = arm_record(ship_scenario(c, problem, seed=seed, **kw))
        r = {"case": c, "problem": problem, "seed": seed, **estimate_case(rec, cfg=cfg, methods=methods)}
        r["wall_s"] = round(time.perf_counter() - w0, 3)
        res.append(r)
    return res
