"""How sensitive is the quantised closed loop? Spread against perturbation size, encoder resolution and
sampling period, and the divergence of two runs that start 1e-12 … 1e-3 rad apart.

    obm sensitivity [--controller K22,PID] [--scenario attitude_global_double] [--n 16] [--json]

Definitions (``docs/findings.md``, "The quantised loop is sensitive"):

* *spread* of an ensemble (:mod:`obm_control.ensemble`): (p95 − p05) / median of the members' ē;
* *divergence*: d(t) = max_j |q_j^a(t) − q_j^b(t)| of two runs whose initial q1 differ by δ0, and the
  time of the first sample at which their encoder readings differ (the loop is a smooth map of the
  state except where a reading flips, so a perturbation grows only through the plant's own dynamics
  until a flip, then jumps to the size of one quantum's effect);
* finite-time Lyapunov exponent λ(δ0) = ln(d(T)/δ0)/T at T = the end of the run; a loop that is
  chaotic in the classical sense has λ independent of δ0 as δ0 → 0, one that is only sensitive at
  the quantisation boundaries has λ → 0 as δ0 → 0 (T/ln(1/δ0) bounded by the first flip).
"""
from __future__ import annotations

import math

import numpy as np

from .ensemble import EnsembleSpec, run as run_ensemble


def _simulate(sc):
    from .runner import simulate
    return simulate(scenario=sc)


def spread(s: dict) -> float:
    """(p95 − p05) / median of an ensemble summary."""
    return float((s["rmse_p95"] - s["rmse_p05"]) / s["rmse_median"])


def divergence(scenario, delta0: float) -> dict:
    """Two runs, q1(0) = 0 and δ0: final separation, first differing encoder sample, λ(δ0)."""
    a = _simulate(scenario).log
    b = _simulate(scenario.replace(perturbation={"q0_rad": [float(delta0), 0.0]})).log
    d = np.max(np.abs(a["q"] - b["q"]), axis=1)
    flips = np.flatnonzero(np.any(a["enc"][:, 1:] != b["enc"][:, 1:], axis=1))
    T, t = float(a["t"][-1]), a["t"]
    growth = None
    if flips.size:                              # ln d(t) before the first flip: the smooth map's growth
        s = (t >= 0.05) & (t < t[flips[0]]) & (d > 0)
        if s.sum() >= 5:
            growth = float(np.polyfit(t[s], np.log(d[s]), 1)[0])
    return {"delta0_rad": float(delta0), "final_separation_rad": float(d[-1]),
            "max_separation_rad": float(d.max()),
            "first_flip_s": float(t[flips[0]]) if flips.size else None,
            "growth_before_flip_1_s": growth,
            "lyapunov_1_s": float(math.log(max(d[-1], 1e-300) / delta0) / T)}


def run(*, scenario: str = "attitude_global_double", controllers=("K22", "PID"), n: int = 16,
        sizes=(1e-12, 1e-9, 1e-6, 1e-3), resolutions=(0.18, 0.0018, 0.0), periods=(0.01, 0.005, 0.002)) -> dict:
    """The sensitivity study; one dict per controller (see the module docstring)."""
    from obm_plant.scenario import load_scenario
    out = {"scenario": scenario, "n": n, "controllers": {}}
    for c in controllers:
        sc = load_scenario(scenario, controller=c)
        r = {"by_size": [], "by_resolution": [], "by_period": [], "divergence": []}
        for eps in sizes:                       # initial-state perturbation only
            s = run_ensemble(scenario=sc, spec=EnsembleSpec(n=n, encoder_offset_quanta=0.0, q0_rad=eps))
            r["by_size"].append({"q0_rad": eps, "rmse": s["rmse"], "rmse_median": s["rmse_median"],
                                 "rmse_p05": s["rmse_p05"], "rmse_p95": s["rmse_p95"], "spread": spread(s)})
        for res in resolutions:
            s = run_ensemble(scenario=sc.replace(encoder_resolution_deg=res), spec=EnsembleSpec(n=n))
            r["by_resolution"].append({"encoder_resolution_deg": res, "rmse_median": s["rmse_median"],
                                       "rmse_p05": s["rmse_p05"], "rmse_p95": s["rmse_p95"],
                                       "spread": spread(s)})
        if c.upper() == "PID":                  # the H∞ designs are discretised for Ts = 0.01 s only
            for Ts in periods:
                s = run_ensemble(scenario=sc.replace(Ts=Ts), spec=EnsembleSpec(n=n))
                r["by_period"].append({"Ts": Ts, "rmse_median": s["rmse_median"], "rmse_p05": s["rmse_p05"],
                                       "rmse_p95": s["rmse_p95"], "spread": spread(s)})
        for eps in sizes:
            r["divergence"].append(divergence(sc, eps))
        out["controllers"][c] = r
    return out
