"""Calibration of the ``lab`` rig profile (issue 20): the parameters no table gives, chosen inside a
physically plausible box so that the lab rig reproduces the monograph's experiment on
attitude_global_double (§5.2.8): K22 0.1842° and PID 0.2303°, with PID's link 2 in sustained
oscillation.

Objective (ensemble medians, :mod:`obm_control.ensemble`, N members, the same members at every
point: common random numbers make the objective deterministic):

    f(θ) = (ln(ē_K22/0.1842)/ln 1.10)² + (ln(ē_PID/0.2303)/ln 1.15)² + (max(0, ln(3/r_osc))/ln 1.15)²

so f ≤ 1 on each term means inside the bands (K22 ± 10 %, PID ± 15 %), and

    r_osc = h_PID,lab / h_PID,ideal,   h = rms of link 2's global-angle error above 3 Hz (last 4 s)

the oscillation measure: PID's link 2 in the lab oscillates at ≥ 3× what quantisation alone gives it
on the ideal rig (the ratio to K22's, h_PID,lab / h_K22,lab, is reported beside it: K22's own
quantisation chatter on the ideal rig is larger than PID's, docs/lab.md).

θ (the box, :data:`BOX`): link-2 compliance stiffness, motor-side inertia and damping (log scale),
the loop delay as a fraction of Ts, the encoder edge noise in quanta, and a scale of the
datasheet-class friction :data:`FRICTION_REFERENCE` (log scale); every other value is the rig file's. The search is scipy's differential evolution
on the box normalised to [0, 1]⁶ (a fixed seed, a wall-time budget); the sensitivity is the change of
each median RMSE when one coordinate moves by +/− 10 % of its box from the optimum.
"""
from __future__ import annotations

import math
import time

import numpy as np

from obm_plant.scenario import load_scenario

from .ensemble import EnsembleSpec, member_scenarios, summarise
from .runner import SimulationError, simulate

SCENARIO = "attitude_global_double"
TARGETS = {"K22": (0.1842, 0.10), "PID": (0.2303, 0.15)}      # deg, relative band (§5.2.8)
OSC_MIN = 3.0
HF_CUTOFF_HZ = 3.0
#: (name, rig-file key path, lo, hi, scale, unit, why this box is plausible)
BOX = (
    ("stiffness", ("compliance", "stiffness_Nm_rad"), 0.2, 20.0, "log", "N m/rad",
     "link-2 shaft/coupling/link flexibility: with the motor inertia below, a mode of 10-300 Hz"),
    ("motor_inertia", ("compliance", "motor_inertia_kgm2"), 1e-6, 1e-4, "log", "kg m^2",
     "rotor + hub + coupling of a 4.5 W DC motor (rotor ~1e-6, hubs up to ~1e-4)"),
    ("damping", ("compliance", "damping_Nms_rad"), 1e-5, 3e-3, "log", "N m s/rad",
     "structural damping of the mode, zeta ~0.1-20 %"),
    ("delay", ("delay", "fraction"), 0.0, 0.5, "lin", "Ts",
     "computation + DAC/encoder latch of a 100 Hz PC loop: 0-5 ms"),
    ("edge_noise", ("encoder_noise", "sigma_quanta"), 0.0, 0.3, "lin", "quanta",
     "edge jitter of a 500-line quadrature encoder: up to a third of a count"),
    ("friction_scale", ("friction", "scale"), 0.25, 4.0, "log", "x reference",
     "Coulomb/breakaway torques 0.25-4x the datasheet-class FRICTION_REFERENCE (~1-2 % of the motors' stall)"),
)
#: the datasheet-class friction torques [N m] the friction scale multiplies (fixed here, not read from the
#: rig file, so a rerun after the rig file holds a calibrated friction means the same thing)
FRICTION_REFERENCE = {"coulomb_Nm": (2.0e-3, 0.4e-3), "breakaway_Nm": (3.0e-3, 0.6e-3)}


def link2_hf_rms(log, Ts: float, cutoff_hz: float = HF_CUTOFF_HZ, window_s: float = 4.0) -> float:
    """rms [deg] of link 2's global-angle error (goal2 − (qb + q1 + q2), true state) above ``cutoff_hz``
    over the last ``window_s`` seconds (FFT brick-wall high-pass of the mean-removed error)."""
    t = log["t"]
    m = t >= t[-1] - window_s - 1e-9
    e = log["goal"][m, 1] - (log["qb"][m] + log["q"][m, 0] + log["q"][m, 1])
    E = np.fft.rfft(e - e.mean())
    E[np.fft.rfftfreq(len(e), Ts) < cutoff_hz] = 0.0
    return float(np.degrees(np.sqrt(np.mean(np.fft.irfft(E, len(e)) ** 2))))


def to_values(u) -> dict:
    """Box coordinates u ∈ [0, 1]⁶ -> parameter values."""
    out = {}
    for (name, _, lo, hi, scale, *_), x in zip(BOX, u):
        x = min(max(float(x), 0.0), 1.0)
        out[name] = lo * (hi / lo) ** x if scale == "log" else lo + (hi - lo) * x
    return out


def to_unit(values: dict) -> np.ndarray:
    u = []
    for name, _, lo, hi, scale, *_ in BOX:
        v = values[name]
        u.append(math.log(v / lo) / math.log(hi / lo) if scale == "log" else (v - lo) / (hi - lo))
    return np.array(u)


def rig_block(values: dict) -> dict:
    """The scenario ``rig`` block of a parameter point (the friction scale applied to :data:`FRICTION_REFERENCE`;
    every other value is the rig file's)."""
    fr = FRICTION_REFERENCE
    s = values["friction_scale"]
    return {"profile": "lab", "effects": {
        "compliance": {"enabled": True, "stiffness_Nm_rad": values["stiffness"], "encoder": "link",
                       "motor_inertia_kgm2": values["motor_inertia"], "damping_Nms_rad": values["damping"]},
        "delay": {"enabled": True, "fraction": values["delay"]},
        "encoder_noise": {"enabled": True, "sigma_quanta": values["edge_noise"]},
        "friction": {"enabled": True, "coulomb_Nm": [s * v for v in fr["coulomb_Nm"]],
                     "breakaway_Nm": [s * v for v in fr["breakaway_Nm"]]}}}


class Evaluator:
    """Ensemble medians of both controllers at a parameter point (the same members every time)."""

    def __init__(self, n: int = 8, seed: int = 0, scenario: str = SCENARIO):
        self.spec = EnsembleSpec(n=n, seed=seed)
        self.base = {c: load_scenario(scenario, controller=c) for c in TARGETS}
        self.calls = 0
        self.ideal = {c: self._measure(sc) for c, sc in self.base.items()}

    def _measure(self, sc) -> dict:
        rmse, hf = [], []
        for m in member_scenarios(sc, self.spec):
            try:
                r = simulate(scenario=m)
                rmse.append(r.metrics["rmse"])
                hf.append(link2_hf_rms(r.log, m.Ts))
            except SimulationError:
                rmse.append(None)
                hf.append(None)
        ok = [h for h in hf if h is not None and math.isfinite(h)]
        return {**summarise(rmse), "hf_median": float(np.median(ok)) if len(ok) == len(hf) else None,
                "rmse_members": rmse}

    def __call__(self, values: dict) -> dict:
        self.calls += 1
        rig = rig_block(values)
        res = {c: self._measure(sc.replace(rig=rig)) for c, sc in self.base.items()}
        k, p = res["K22"], res["PID"]
        out = {"K22": k, "PID": p}
        if k["rmse_median"] is None or p["rmse_median"] is None or p["hf_median"] is None:
            out["objective"] = 1e6
            return out
        osc = p["hf_median"] / self.ideal["PID"]["hf_median"]
        out["osc_ratio_vs_ideal"] = osc
        out["osc_ratio_vs_K22"] = p["hf_median"] / k["hf_median"] if k["hf_median"] else None
        terms = [(math.log(res[c]["rmse_median"] / tgt) / math.log(1.0 + band)) ** 2 for c, (tgt, band) in TARGETS.items()]
        terms.append((max(0.0, math.log(OSC_MIN / osc)) / math.log(1.15)) ** 2)
        out["objective_terms"] = terms
        out["objective"] = float(sum(terms))
        return out


def _slim(ev: dict) -> dict:
    return {k: ({kk: vv for kk, vv in v.items() if kk != "rmse_members"} if isinstance(v, dict) else v)
            for k, v in ev.items()}


def run(*, n: int = 8, seed: int = 0, budget_s: float = 480.0, popsize: int = 5, maxiter: int = 30,
        final_n: int = 16, de_seed: int = 1, start: dict | None = None) -> dict:
    """Calibrate: differential evolution over :data:`BOX` (module docstring) within ``budget_s``.

    Parameters
    ----------
    n : int
        Ensemble members per controller during the search (N ≥ 8).
    seed : int
        Seed of the ensemble's draws.
    budget_s : float
        Wall-time budget of the search [s] (the sensitivity and the final check come after it).
    popsize, maxiter, de_seed
        ``scipy.optimize.differential_evolution`` settings (population = popsize × 6).
    final_n : int
        Ensemble size of the final check at the optimum (another draw of members, seed + 1).
    start : dict, optional
        A point (:data:`BOX` names) put into the initial population.

    Returns
    -------
    dict
        ``objective`` (text), ``box``, ``optimum``, ``achieved`` (search ensemble), ``final`` (final
        ensemble), ``sensitivity``, ``evaluations``, ``calibration_wall_s``, ``targets``.
    """
    from scipy.optimize import differential_evolution
    if n < 8:
        raise ValueError(f"n = {n}: calibration needs ensembles of N >= 8")
    wall0 = time.perf_counter()
    ev = Evaluator(n=n, seed=seed)
    best = {"f": math.inf, "u": None, "ev": None}
    history = []

    def f(u):
        r = ev(to_values(u))
        history.append((r["objective"], list(map(float, u))))
        if r["objective"] < best["f"]:
            best.update(f=r["objective"], u=np.array(u, dtype=float), ev=r)
        return r["objective"]

    deadline = wall0 + budget_s
    init = "latinhypercube"
    if start is not None:
        rng = np.random.default_rng(de_seed)
        pop = rng.uniform(0.0, 1.0, (popsize * len(BOX), len(BOX)))
        pop[0] = np.clip(to_unit(start), 0.0, 1.0)
        init = pop
    de = differential_evolution(f, [(0.0, 1.0)] * len(BOX), popsize=popsize, maxiter=maxiter, seed=de_seed,
                                polish=False, init=init, tol=1e-3, mutation=(0.5, 1.0), recombination=0.7,
                                callback=lambda *a, **k: time.perf_counter() > deadline or best["f"] < 0.05)
    u0 = best["u"]
    opt = to_values(u0)
    sens = {}
    for i, (name, _, lo, hi, scale, unit, _) in enumerate(BOX):
        row = {}
        for sgn in (-1, +1):
            u = u0.copy()
            u[i] = min(max(u[i] + 0.1 * sgn, 0.0), 1.0)
            r = ev(to_values(u))
            row["minus" if sgn < 0 else "plus"] = {"value": to_values(u)[name], "K22": r["K22"]["rmse_median"],
                                                  "PID": r["PID"]["rmse_median"],
                                                  "osc_ratio_vs_ideal": r.get("osc_ratio_vs_ideal")}
        sens[name] = row
    fin = Evaluator(n=final_n, seed=seed + 1)(opt)
    return {
        "scenario": SCENARIO,
        "targets": {c: {"rmse_deg": t, "band": b} for c, (t, b) in TARGETS.items()},
        "objective": ("sum of (ln(median_K22/0.1842)/ln 1.10)^2, (ln(median_PID/0.2303)/ln 1.15)^2 and "
                      "(max(0, ln(3/r_osc))/ln 1.15)^2; r_osc = PID link-2 global-error rms above 3 Hz, lab / ideal"),
        "oscillation_measure": {"cutoff_hz": HF_CUTOFF_HZ, "min_ratio_vs_ideal": OSC_MIN,
                                "ideal_hf_deg": {c: ev.ideal[c]["hf_median"] for c in TARGETS},
                                "ideal_rmse_median": {c: ev.ideal[c]["rmse_median"] for c in TARGETS}},
        "box": [{"name": b[0], "rig_key": ".".join(b[1]), "lo": b[2], "hi": b[3], "scale": b[4], "unit": b[5],
                 "why": b[6]} for b in BOX],
        "optimum": opt,
        "rig_block": rig_block(opt),
        "friction_reference": {k: list(v) for k, v in FRICTION_REFERENCE.items()},
        "objective_value": best["f"],
        "achieved": _slim(best["ev"]),
        "final": {"ensemble_n": final_n, "ensemble_seed": seed + 1, **_slim(fin)},
        "sensitivity": sens,
        "search": {"method": "scipy.optimize.differential_evolution", "popsize": popsize, "maxiter": maxiter,
                   "de_seed": de_seed, "ensemble_n": n, "ensemble_seed": seed, "nit": int(de.nit)},
        "evaluations": ev.calls,
        "calibration_wall_s": time.perf_counter() - wall0,
    }
