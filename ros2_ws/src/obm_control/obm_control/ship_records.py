"""The ship-at-sea runs the base estimators are scored on: scenarios, arm records, scores.

The arm is the gravity-aided estimator's sensor, so its data come from a closed-loop run:
``ship_<case>_<problem>`` (the six ship cases A1…C2; the three files A1, B2, C2 with their oscillation
case replaced for the others) run with the **base encoder** feeding the controller (the task does not
depend on the estimate); the estimators then run causally on the logged encoder readings q1, q2, gyro
readings and commanded torques (:func:`arm_record`). Scored like the closed loop (:func:`scores`):
base-angle RMSE [deg] over the window 40–160 s and over the whole run.
"""
from __future__ import annotations

import numpy as np

from obm_plant.scenario import load_scenario

from .runner import simulate

PROBLEMS = ("attitude_local", "attitude_global", "position_global")
WINDOW = (40.0, 160.0)

__all__ = ["PROBLEMS", "WINDOW", "ship_scenario", "arm_record", "scores"]


def ship_scenario(case: str, problem: str = "attitude_global", *, seed: int = 0, **overrides):
    """The ship-at-sea scenario of ``case`` and ``problem`` (base encoder unless overridden; the
    overrides are :func:`obm_plant.scenario.load_scenario`'s)."""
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


def scores(qhat, rec) -> dict:
    """{"window": RMSE of q̂b − qb over :data:`WINDOW`, "all": over the whole run} [deg], 4 decimals."""
    t, e = rec["t"], np.asarray(qhat) - rec["qb"]
    win = (t >= WINDOW[0]) & (t <= WINDOW[1])
    return {"window": round(_rmse(e, win), 4), "all": round(_rmse(e, np.ones_like(t, dtype=bool)), 4)}
