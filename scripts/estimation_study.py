#!/usr/bin/env python3
"""Chapter-7 estimation study (OBM_SPEC §4 ship roll, §10 estimator, Table 7.3 parameters).

For each 160 s case A1…C2: the ship rolls by [7.28]–[7.29] (Bretschneider phases from ``--seed``),
a rate gyro (σ = 8°/s, gyro noise seed = seed + 10000) is sampled every Δt = 0.1 s, and the
streaming estimator of ``obm_estimation`` runs on it. Printed per case: RMSE of q̂b [deg] in periods
1–5 and over the whole run for the proposed selective combination, the best and the worst single
filter (per column, over the N + 1 filters, each integrated and drift-compensated like the
combination), and the drift-compensated integral of the raw gyro (no filter). The RMSE is taken over
the samples from the first one with drift compensation active (j ≥ T_FFT/Δt + n_m − 1); earlier
samples are start-up (see docs/estimation.md).

Other methods (``--method resonant`` or ``all``, the default) run on the same gyro samples and are
scored on the same samples as the proposed one; each gets a key of its name with the same layout
as ``proposed`` (RMSE per period 1–5 and whole run, deg) and ``<name>_ratio`` = proposed / it per
column.

Usage: scripts/estimation_study.py [--case A1|…|C2|all] [--seed N] [--seeds N] [--method M|all]
                                   [--json] [--plot DIR]
With ``--seeds N`` the seeds seed … seed + N − 1 are run and a summary per case and method is added
(mean, std (ddof 1), min, max, median, p05 and p95 of each column over the seeds; JSON: ``{"runs":
[...], "summary": {case: {method: {"mean", "std", "min", "max", "median", "p05", "p95", "n"}}}}``).
With ``--json`` one JSON object per case (a list for ``all``) with keys ``case``, ``periods``,
``proposed``, ``best_single``, ``worst_single``, ``integral_only`` (lists of 6, deg),
``best_single_filter``, ``worst_single_filter`` (filter index m per column, β_m = (m/N)²),
``selected_fraction`` (per filter, over the evaluated samples), ``eval_start_s``, ``status_counts``.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from obm_estimation import METHODS, STATUSES, make_estimator
from obm_plant.sensors import RateGyro
from obm_plant.ship_roll import CASES, PERIOD_EDGES, make_ship_roll

PERIODS = ("P1", "P2", "P3", "P4", "P5", "all")
DT = 0.1                      # s, Table 7.3
DURATION = 160.0              # s
GYRO_SIGMA = np.deg2rad(8.0)  # rad/s, §5 / Table 7.3
GYRO_SEED_OFFSET = 10000


def _rmse_columns(err, t, mask):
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
    """Run one study case; returns the result dictionary (see module docstring).

    ``methods``: further estimator methods (besides ``proposed``) run on the same gyro samples.
    """
    motion = make_ship_roll(case, duration=duration, seed=seed)
    t = np.arange(int(round(duration / dt)) + 1) * dt
    qb, dqb, _ = motion.profile(t)
    gyro = RateGyro(GYRO_SIGMA, seed=seed + GYRO_SEED_OFFSET)
    y = np.array([gyro.sample(v, dt) for v in dqb])
    est = make_estimator(estimator_cfg, dt)
    rec = est.run(y)
    k0 = est.comp_start if est.comp_start is not None else len(t)
    mask = np.arange(len(t)) >= k0
    prop = _rmse_columns(rec["qb"] - qb, t, mask)
    single = _rmse_columns(rec["qb_single"] - qb[:, None], t, mask)
    raw = _rmse_columns(rec["qb_raw"] - qb, t, mask)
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
        rm = _rmse_columns(other["qb"] - qb, t, mask)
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


def _plot(results, outdir):
    import os

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(outdir, exist_ok=True)
    paths = []
    for r in results:
        tr = r["_traces"]
        t, d = tr["t"], np.rad2deg
        best = int(r["best_single_filter"][-1])
        fig, ax = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
        ax[0].plot(t, d(tr["qb"]), "k", lw=1.2, label="true $q_b$")
        ax[0].plot(t, d(tr["est"]["qb"]), "C0", lw=0.9, label="proposed")
        for i, (m, o) in enumerate(tr["others"].items()):
            ax[0].plot(t, d(o["qb"]), f"C{4 + i}", lw=0.9, label=m)
            ax[1].plot(t, d(o["qb"] - tr["qb"]), f"C{4 + i}", lw=0.8, label=f"{m} error")
        ax[0].plot(t, d(tr["est"]["qb_raw"]), "C3", lw=0.6, alpha=0.7, label="raw integral")
        ax[0].plot(t, d(tr["est"]["qb_single"][:, best]), "C2", lw=0.6, alpha=0.7,
                   label=f"best single (m={best})")
        ax[0].set_ylabel("angle [deg]")
        ax[0].legend(loc="upper right", fontsize=8, ncol=4)
        ax[1].plot(t, d(tr["est"]["qb"] - tr["qb"]), "C0", lw=0.8, label="proposed error")
        ax[1].plot(t, d(tr["est"]["qb_raw"] - tr["qb"]), "C3", lw=0.6, alpha=0.7, label="raw-integral error")
        ax[1].set_ylabel("error [deg]")
        ax[1].set_xlabel("t [s]")
        for a in ax:
            for e in PERIOD_EDGES[1:-1]:
                a.axvline(e, color="0.7", lw=0.5)
            a.axvspan(0.0, r["eval_start_s"], color="0.9", zorder=0)   # start-up: not in the RMSE
        ax[1].legend(loc="upper right", fontsize=8)
        fig.suptitle(f"Case {r['case']} (seed {r['seed']})")
        p = os.path.join(outdir, f"estimation_{r['case']}_traces.png")
        fig.savefig(p, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(p)
        fig, ax = plt.subplots(figsize=(8, 4))
        x = np.arange(len(PERIODS))
        bars = [("proposed", "proposed"), ("best_single", "best single"), ("worst_single", "worst single"),
                ("integral_only", "raw integral")] + [(m, m) for m in tr["others"]]
        wbar = 0.8 / len(bars)
        for i, (k, lab) in enumerate(bars):
            ax.bar(x + (i - (len(bars) - 1) / 2) * wbar, r[k], wbar, label=lab)
        ax.set_xticks(x, PERIODS)
        ax.set_ylabel("RMSE of $\\hat q_b$ [deg]")
        ax.set_title(f"Case {r['case']}: RMSE per period")
        ax.legend(fontsize=8)
        p = os.path.join(outdir, f"estimation_{r['case']}_rmse.png")
        fig.savefig(p, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(p)
    return paths


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", default="all", choices=list(CASES) + ["all"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, default=1, help="number of seeds from --seed (summary: mean, spread)")
    ap.add_argument("--method", default="all", choices=list(METHODS) + ["all"],
                    help="estimator method(s) reported beside the proposed one (default all)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of tables")
    ap.add_argument("--plot", metavar="DIR", help="write angle traces and RMSE charts (PNG) into DIR")
    a = ap.parse_args(argv)
    if a.seeds < 1:
        ap.error("--seeds must be >= 1")
    cases = CASES if a.case == "all" else (a.case,)
    methods = METHODS if a.method == "all" else ("proposed", a.method)
    others = [m for m in methods if m != "proposed"]
    results = []
    for seed in range(a.seed, a.seed + a.seeds):
        for c in cases:
            t0 = time.perf_counter()
            r = run_case(c, seed, keep_traces=bool(a.plot) and seed == a.seed, methods=methods)
            r["wall_s"] = round(time.perf_counter() - t0, 3)
            results.append(r)
    paths = _plot([r for r in results if "_traces" in r], a.plot) if a.plot else []
    summary = summarize(results, methods) if a.seeds > 1 else None
    if a.json:
        clean = [{k: v for k, v in r.items() if not k.startswith("_")} for r in results]
        if summary is not None:
            print(json.dumps({"runs": clean, "summary": summary}, indent=1))
        else:
            print(json.dumps(clean if a.case == "all" else clean[0], indent=1))
    else:
        hdr = "  ".join(f"{p:>6}" for p in PERIODS)
        for r in results:
            print(f"case {r['case']}  seed {r['seed']}  RMSE of q̂b [deg] (from t = {r['eval_start_s']:.1f} s)"
                  f"  wall {r['wall_s']:.2f} s")
            print(f"  {'':14}{hdr}")
            for k, lab in (("proposed", "proposed"), ("best_single", "best single"),
                           ("worst_single", "worst single"), ("integral_only", "raw integral"),
                           *[(m, m) for m in others], *[(f"{m}_ratio", f"prop/{m}") for m in others]):
                print(f"  {lab:14}" + "  ".join(f"{v:6.2f}" for v in r[k]))
            print("  best filter m " + "  ".join(f"{v:6d}" for v in r["best_single_filter"]))
            print("  selected frac " + " ".join(f"{v:.2f}" for v in r["selected_fraction"]))
        if summary is not None:
            print(f"summary over seeds {a.seed}…{a.seed + a.seeds - 1}: whole-run RMSE [deg] mean (min–max)")
            for c, d in summary.items():
                print(f"  {c}  " + "   ".join(f"{m} {v['mean'][-1]:.2f} ({v['min'][-1]:.2f}–{v['max'][-1]:.2f})"
                                           for m, v in d.items()))
        for p in paths:
            print("wrote", p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
