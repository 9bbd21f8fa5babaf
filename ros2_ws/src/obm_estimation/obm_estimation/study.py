"""The chapter-7 estimation study (OBM_SPEC §4 ship roll, §10 estimator, Table 7.3 parameters).

For each 160 s case A1…C2: the ship rolls by [7.28]–[7.29] (Bretschneider phases from ``seed``),
a rate gyro (σ = 8°/s, gyro noise seed = seed + 10000) is sampled every Δt = 0.1 s, and the
streaming estimator runs on it. :func:`run_case` scores, per period 1–5 and over the whole run, the
RMSE of q̂b [deg] of the proposed selective combination, the best and the worst single filter (per
column, over the N + 1 filters, each integrated and drift-compensated like the combination), the
drift-compensated integral of the raw gyro (no filter) and any other estimator method on the same
gyro samples. The RMSE is taken over the samples from the first one with drift compensation active
(j ≥ T_FFT/Δt + n_m − 1); earlier samples are start-up (docs/estimation.md).
"""
from __future__ import annotations

import time

import numpy as np

from obm_plant.sensors import RateGyro
from obm_plant.ship_roll import CASES, PERIOD_EDGES, make_ship_roll

from .estimator import ARM_METHODS, METHODS as ALL_METHODS, STATUSES, make_estimator

#: the gyro-only methods this study runs (``gravity_aided`` needs the arm: obm_control.gravity_study)
METHODS = tuple(m for m in ALL_METHODS if m not in ARM_METHODS)

PERIODS = ("P1", "P2", "P3", "P4", "P5", "all")
DT = 0.1                      # s, Table 7.3
DURATION = 160.0              # s
GYRO_SIGMA = np.deg2rad(8.0)  # rad/s, §5 / Table 7.3
GYRO_SEED_OFFSET = 10000

__all__ = ["CASES", "METHODS", "PERIODS", "DT", "DURATION", "GYRO_SIGMA", "GYRO_SEED_OFFSET", "study_data",
           "rmse_columns", "run_case", "summarize"]


def study_data(case: str, seed: int = 0, *, dt: float = DT, duration: float = DURATION):
    """(t, motion, qb, y) of one case: sample times [s], the ship-roll motion, the true base angle
    [rad] and the gyro readings [rad/s] (σ = :data:`GYRO_SIGMA`, seed ``seed`` + :data:`GYRO_SEED_OFFSET`)."""
    motion = make_ship_roll(case, duration=duration, seed=seed)
    t = np.arange(int(round(duration / dt)) + 1) * dt
    qb, dqb, _ = motion.profile(t)
    gyro = RateGyro(GYRO_SIGMA, seed=seed + GYRO_SEED_OFFSET)
    return t, motion, qb, np.array([gyro.sample(v, dt) for v in dqb])


def rmse_columns(err, t, mask):
    """RMSE [deg] of err (K,) or (K, F) per period 1…5 and whole run over samples in ``mask``."""
    out = []
    last = len(PERIOD_EDGES) - 2
    for p, (a, b) in enumerate(zip(PERIOD_EDGES[:-1], PERIOD_EDGES[1:])):
        s = mask & (t >= a) & ((t <= b) if p == last else (t < b))
        out.append(np.sqrt(np.mean(err[s] ** 2, axis=0)))
    out.append(np.sqrt(np.mean(err[mask] ** 2, axis=0)))
    return np.rad2deg(np.array(out))


def run_case(case: str, seed: int = 0, *, dt: float = DT, duration: float = DURATION,
             estimator_cfg: dict | None = None, keep_traces: bool = False, methods=()) -> dict:
    """Run one study case; returns the result dictionary.

    Keys ``case``, ``periods``, ``proposed``, ``best_single``, ``worst_single``, ``integral_only``
    (lists of 6, deg), ``best_single_filter``, ``worst_single_filter`` (filter index m per column,
    β_m = (m/N)²), ``selected_fraction`` (per filter, over the evaluated samples), ``eval_start_s``,
    ``status_counts``, ``seed``; per further method of ``methods`` (besides ``proposed``, run on the
    same gyro samples) ``<m>`` (RMSE per column), ``<m>_ratio`` (proposed / it) and ``<m>_wall_s``.
    """
    t, _, qb, y = study_data(case, seed, dt=dt, duration=duration)
    est = make_estimator(estimator_cfg, dt)
    rec = est.run(y)
    k0 = est.comp_start if est.comp_start is not None else len(t)
    mask = np.arange(len(t)) >= k0
    prop = rmse_columns(rec["qb"] - qb, t, mask)
    single = rmse_columns(rec["qb_single"] - qb[:, None], t, mask)
    raw = rmse_columns(rec["qb_raw"] - qb, t, mask)
    sel = rec["selected_mask"][mask]
    F = est.n_filters
    res = {
        "case": case,
        "periods": list(PERIODS),
        "proposed": prop.round(4).tolist(),
        "best_single": single.min(axis=1).round(4).tolist(),
        "worst_single": single.max(axis=1).round(4).tolist(),
        "integral_only": raw.round(4).tolist(),
        "best_single_filter": single.argmin(axis=1).tolist(),
        "worst_single_filter": single.argmax(axis=1).tolist(),
        "selected_fraction": [round(float(((sel >> f) & 1).mean()), 4) for f in range(F)],
        "eval_start_s": float(k0 * dt),
        "status_counts": {s: int(np.sum(rec["status"] == i)) for i, s in enumerate(STATUSES)},
        "seed": seed,
    }
    others = {}
    for m in methods:
        if m == "proposed":
            continue
        w0 = time.perf_counter()
        other = make_estimator({"method": m}, dt).run(y)
        res[f"{m}_wall_s"] = round(time.perf_counter() - w0, 4)
        rm = rmse_columns(other["qb"] - qb, t, mask)
        res[m] = rm.round(4).tolist()
        res[f"{m}_ratio"] = (prop / rm).round(3).tolist()
        others[m] = other
    if keep_traces:
        res["_traces"] = {"t": t, "qb": qb, "est": rec, "single_rmse": single, "others": others}
    return res


def summarize(results, methods) -> dict:
    """Mean, std (ddof 1; 0 for one run), min, max, median, p05 and p95 per column over the runs, per
    case and method (and the best single, worst single filter and the integral-only reference)."""
    out = {}
    for c in dict.fromkeys(r["case"] for r in results):
        rows = [r for r in results if r["case"] == c]
        out[c] = {}
        for m in ("proposed", *[m for m in methods if m != "proposed"], "best_single", "worst_single",
                  "integral_only"):
            if not all(m in r for r in rows):
                continue
            a = np.array([r[m] for r in rows])
            p05, p50, p95 = np.percentile(a, [5, 50, 95], axis=0)
            out[c][m] = {"mean": a.mean(0).round(4).tolist(),
                         "std": (a.std(0, ddof=1) if len(a) > 1 else np.zeros(a.shape[1])).round(4).tolist(),
                         "min": a.min(0).round(4).tolist(), "max": a.max(0).round(4).tolist(),
                         "median": p50.round(4).tolist(), "p05": p05.round(4).tolist(),
                         "p95": p95.round(4).tolist(), "n": len(a)}
    return out
