"""Gravity-aided base estimation on the closed loop: study, bounds and sensitivities.

The arm is the sensor, so the data come from a closed-loop run with the base encoder in the loop
(:mod:`obm_control.ship_records`: ``ship_scenario``, ``arm_record``), and the estimators run causally on
its logged encoder readings q1, q2, gyro readings and commanded torques. Scored like the closed loop:
base-angle RMSE over the window 40–160 s and over the whole run.

:func:`estimate_case` runs, on one record: ``gravity_aided`` (the estimator as configured), the
``oracle`` (the same EKF with every parameter from the truth: the true payload, and as base model the
true linear ship [7.29] driven by a narrowband force at the power-weighted wave-line frequency × the
TRUE encounter multiplier m(t); :class:`obm_control.gravity_oracle.OracleEstimator`), the ``gyro_oracle``
(that base model's Kalman filter on the gyro alone) and
``resonant`` (the online gyro-only method). Perturbations of the record for the sensitivities:
``torque_gain`` (the torque the estimator is told is τ/(1 + ε): a torque-constant error ε),
``friction`` (Coulomb friction [N m] per joint the model does not know, opposing the true joint
velocity), ``payload_width_mm`` (the plant's payload; the estimator keeps the nominal one).
"""
from __future__ import annotations

import time

import numpy as np

from obm_estimation import make_estimator, scenario_rig
from obm_plant.params import load_rig_params, with_payload
from obm_plant.ship_roll import CASES

from .gravity_oracle import OracleEstimator
from .ship_records import PROBLEMS, arm_record, ship_scenario  # noqa: F401 (this module's API)
from .ship_records import scores as _scores

__all__ = ["CASES", "PROBLEMS", "ship_scenario", "arm_record", "estimate_case", "run"]


def _oracle(rec, true_params, rig, *, arm: bool = True) -> np.ndarray:
    """q̂b per sample of the oracle (:class:`obm_control.gravity_oracle.OracleEstimator`) on a record."""
    est = OracleEstimator(rec["scenario"], true_params, rig, arm=arm)
    y, z, tau = rec["gyro"], rec["enc"], rec["tau"]
    return np.array([est.push(y[k], z[k], tau[k - 1] if k else None).qb for k in range(y.size)])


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
        elif m in ("oracle", "gyro_oracle"):
            q = _oracle({**rec, "tau": tau}, true_params, rig, arm=m == "oracle")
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
