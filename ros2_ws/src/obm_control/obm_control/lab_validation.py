"""Validation of the lab rig profile on what its calibration did not use (issue 20, item 3).

* Fig. 5.31 (§5.3.2): attitude control in global coordinates, double-frequency base, payload widths
  0, 2, 5, 8, 10 mm, three trials each (trial s = the perturbed member of ``EnsembleSpec(n=1, seed=s)``:
  encoder zero offsets, gyro and encoder-noise seeds), the mean reported; K22, K2b2red, PID; both
  rig profiles. The pattern the book reports on the experimental OBM: K22 and K2b2red flat over the
  widths (max/min ≤ 1.3), PID worse at small widths than at 8–10 mm, chattering in its torque
  (measured here as the rms of link 2's sample-to-sample torque change).
* Tables 5.1/5.2: every problem and base motion's designs (K1j, K1bj_red, K2j, K2bj_red, PID) in
  both profiles, ensemble medians [p05–p95] of N members.
"""
from __future__ import annotations

import math

import numpy as np

from obm_plant.scenario import load_scenario

from .ensemble import EnsembleSpec, member_scenarios, summarise
from .runner import SimulationError, simulate

WIDTHS = (0.0, 2.0, 5.0, 8.0, 10.0)
FIG531_CONTROLLERS = ("K22", "K2b2red", "PID")
MOTION_INDEX = {"single": "1", "double": "2", "bretschneider": "3"}
PROBLEMS = ("attitude_local", "attitude_global", "position_global")


def _lab(sc, profile):
    return sc.replace(rig={"profile": "lab"}) if profile == "lab" else sc


def _trial(sc, seed):
    m = member_scenarios(sc, EnsembleSpec(n=1, seed=seed))[0]
    try:
        r = simulate(scenario=m)
    except SimulationError:
        return None, None
    tau2 = r.log["tau"][r.log["t"] >= r.log["t"][-1] - 4.0 - 1e-9, 1]
    return r.metrics["rmse"], float(np.sqrt(np.mean(np.diff(tau2) ** 2)))


def fig531(*, widths=WIDTHS, seeds=(0, 1, 2), controllers=FIG531_CONTROLLERS, profiles=("ideal", "lab")) -> dict:
    """Rows (profile, controller, width, mean RMSE of the trials, trial RMSEs, mean torque chatter) and
    the pattern checks per profile (flatness max/min, PID small/large widths)."""
    rows = []
    for prof in profiles:
        for c in controllers:
            for w in widths:
                sc = _lab(load_scenario("attitude_global_double", controller=c, payload_width_mm=w), prof)
                out = [_trial(sc, s) for s in seeds]
                e = [o[0] for o in out]
                ok = all(v is not None and math.isfinite(v) for v in e)
                rows.append({"profile": prof, "controller": c, "width_mm": w, "rmse_trials": e,
                             "rmse_mean": float(np.mean(e)) if ok else None,
                             "tau2_chatter_Nm": float(np.mean([o[1] for o in out])) if ok else None})
    checks = {}
    for prof in profiles:
        ck = {}
        for c in controllers:
            m = [r["rmse_mean"] for r in rows if r["profile"] == prof and r["controller"] == c]
            ck[c] = {"max_over_min": (max(m) / min(m)) if all(v is not None for v in m) else None}
        pid = {r["width_mm"]: r["rmse_mean"] for r in rows if r["profile"] == prof and r["controller"] == "PID"}
        if "PID" in controllers and all(pid.get(w) is not None for w in (0.0, 2.0, 8.0, 10.0)):
            ck["PID"]["small_over_large"] = (pid[0.0] + pid[2.0]) / (pid[8.0] + pid[10.0])
        checks[prof] = ck
    return {"rows": rows, "checks": checks, "seeds": list(seeds)}


def tables_5_1_5_2(*, n: int = 8, seed: int = 0, problems=PROBLEMS, motions=tuple(MOTION_INDEX),
                   profiles=("ideal", "lab")) -> list:
    """Ensemble medians [p05–p95] of each design of Table 5.1 and PID, per problem and base motion."""
    rows = []
    for prob in problems:
        for mot in motions:
            j = MOTION_INDEX[mot]
            for c in (f"K1{j}", f"K1b{j}red", f"K2{j}", f"K2b{j}red", "PID"):
                for prof in profiles:
                    sc = _lab(load_scenario(f"{prob}_{mot}", controller=c), prof)
                    vals = []
                    for m in member_scenarios(sc, EnsembleSpec(n=n, seed=seed)):
                        try:
                            vals.append(simulate(scenario=m).metrics["rmse"])
                        except SimulationError:
                            vals.append(None)
                    rows.append({"problem": prob, "motion": mot, "controller": c, "profile": prof, **summarise(vals)})
    return rows


def run(*, n: int = 8, seeds=(0, 1, 2)) -> dict:
    """Both validations (:func:`fig531`, :func:`tables_5_1_5_2`)."""
    return {"fig531": fig531(seeds=seeds), "tables": tables_5_1_5_2(n=n)}
