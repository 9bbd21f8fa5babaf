"""``obm estimate``: the chapter-7 estimation study (OBM_SPEC §4 ship roll, §10 estimator, Table 7.3).

    obm estimate [--case A1|…|C2|all] [--seed N] [--seeds N] [--method M|all] [--json] [--plot DIR]

For each 160 s case A1…C2 (:mod:`obm_estimation.study`): the ship rolls by [7.28]–[7.29]
(Bretschneider phases from ``--seed``), a rate gyro (σ = 8°/s, gyro noise seed = seed + 10000) is
sampled every Δt = 0.1 s, and the streaming estimator runs on it. Printed per case: RMSE of q̂b [deg]
in periods 1–5 and over the whole run for the proposed selective combination, the best and the worst
single filter, and the drift-compensated integral of the raw gyro (no filter), over the samples from
the first one with drift compensation active (docs/estimation.md).

``--method gravity_aided`` runs instead the gravity-aided study (:mod:`obm_control.gravity_study`):
the arm is the sensor, so each case is a 160 s closed-loop run (``ship_<case>_attitude_global``, PID,
the base encoder in the loop so the task does not depend on the estimate; Ts = 0.01 s, gyro σ = 8°/s
per sample) and ``gravity_aided`` and ``resonant`` run causally on its encoder q1 q2, gyro and
commanded-torque samples; printed: base-angle RMSE over 40–160 s and over the whole run [deg]
(JSON key ``gravity``: one dict per case and seed).

Other methods (``--method resonant`` or ``all``, the default) run on the same gyro samples and are
scored on the same samples as the proposed one; each gets a key of its name with the same layout
as ``proposed`` (RMSE per period 1–5 and whole run, deg) and ``<name>_ratio`` = proposed / it per
column.

With ``--seeds N`` the seeds seed … seed + N − 1 are run and a summary per case and method is added
(mean, std (ddof 1), min, max, median, p05 and p95 of each column over the seeds; JSON: ``{"runs":
[...], "summary": {case: {method: {"mean", "std", "min", "max", "median", "p05", "p95", "n"}}}}``).
With ``--json`` one JSON object per case (a list for ``all``) with keys ``case``, ``periods``,
``proposed``, ``best_single``, ``worst_single``, ``integral_only`` (lists of 6, deg),
``best_single_filter``, ``worst_single_filter`` (filter index m per column, β_m = (m/N)²),
``selected_fraction`` (per filter, over the evaluated samples), ``eval_start_s``, ``status_counts``.
"""
from __future__ import annotations

import json
import sys
import time

import numpy as np

from obm_msgs_py.errors import UsageError
from obm_estimation.study import CASES, METHODS, PERIODS, run_case, summarize
from obm_plant.ship_roll import PERIOD_EDGES

from ..cli.args import run_main
from . import flags

PROG = "obm estimate"


def run(*, case: str = "all", seed: int = 0, seeds: int = 1, method: str = "all", plot=None) -> dict:
    """The study's results: {"runs": one dict per (seed, case), "summary": per case and method over
    the seeds (None for one seed), "plots": figure paths}."""
    if seeds < 1:
        raise UsageError(f"--seeds {seeds}: must be >= 1")
    if case != "all" and case not in CASES:
        raise UsageError(f"--case {case}: unknown; allowed: {', '.join(CASES)}, all")
    cases = CASES if case == "all" else (case,)
    if method == "gravity_aided":
        from .. import gravity_study
        runs = [r for s in range(seed, seed + seeds) for r in gravity_study.run(cases=cases, seed=s)]
        return {"runs": [], "summary": None, "plots": [], "methods": ["gravity_aided"], "gravity": runs}
    methods = METHODS if method == "all" else ("proposed", method)
    results = []
    for s in range(seed, seed + seeds):
        for c in cases:
            t0 = time.perf_counter()
            r = run_case(c, s, keep_traces=bool(plot) and s == seed, methods=methods)
            r["wall_s"] = round(time.perf_counter() - t0, 3)
            results.append(r)
    paths = plot_traces([r for r in results if "_traces" in r], plot) if plot else []
    return {"runs": results, "summary": summarize(results, methods) if seeds > 1 else None, "plots": paths,
            "methods": list(methods)}


def plot_traces(results, outdir) -> list[str]:
    """Angle traces and RMSE bars (PNG) of the results that kept their traces (``keep_traces``)."""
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


def format_json(res: dict, single: bool) -> str:
    if "gravity" in res:
        return json.dumps(res["gravity"][0] if single and len(res["gravity"]) == 1 else res["gravity"], indent=1)
    clean = [{k: v for k, v in r.items() if not k.startswith("_")} for r in res["runs"]]
    if res["summary"] is not None:
        return json.dumps({"runs": clean, "summary": res["summary"]}, indent=1)
    return json.dumps(clean[0] if single else clean, indent=1)


def format_text(res: dict) -> str:
    if "gravity" in res:
        lines = ["gravity-aided study (closed loop attitude_global, PID, base encoder in the loop): "
                 "base-angle RMSE [deg] 40–160 s / whole run"]
        for r in res["gravity"]:
            lines.append(f"  {r['case']}  seed {r['seed']}  gravity_aided {r['gravity_aided']['window']:.3f} / "
                         f"{r['gravity_aided']['all']:.3f}   resonant {r['resonant']['window']:.3f} / "
                         f"{r['resonant']['all']:.3f}   m2 {r['m2_final']:.5f} kg  wall {r['wall_s']:.1f} s")
        return "\n".join(lines)
    others = [m for m in res["methods"] if m != "proposed"]
    hdr = "  ".join(f"{p:>6}" for p in PERIODS)
    lines = []
    for r in res["runs"]:
        lines.append(f"case {r['case']}  seed {r['seed']}  RMSE of q̂b [deg] (from t = {r['eval_start_s']:.1f} s)"
                     f"  wall {r['wall_s']:.2f} s")
        lines.append(f"  {'':14}{hdr}")
        for k, lab in (("proposed", "proposed"), ("best_single", "best single"),
                       ("worst_single", "worst single"), ("integral_only", "raw integral"),
                       *[(m, m) for m in others], *[(f"{m}_ratio", f"prop/{m}") for m in others]):
            lines.append(f"  {lab:14}" + "  ".join(f"{v:6.2f}" for v in r[k]))
        lines.append("  best filter m " + "  ".join(f"{v:6d}" for v in r["best_single_filter"]))
        lines.append("  selected frac " + " ".join(f"{v:.2f}" for v in r["selected_fraction"]))
    if res["summary"] is not None:
        seeds = sorted({r["seed"] for r in res["runs"]})
        lines.append(f"summary over seeds {seeds[0]}…{seeds[-1]}: whole-run RMSE [deg] mean (min–max)")
        for c, d in res["summary"].items():
            lines.append(f"  {c}  " + "   ".join(f"{m} {v['mean'][-1]:.2f} ({v['min'][-1]:.2f}–{v['max'][-1]:.2f})"
                                               for m, v in d.items()))
    lines += [f"wrote {p}" for p in res["plots"]]
    return "\n".join(lines)


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("--case", default="all", choices=list(CASES) + ["all"],
                    help="ship and wave case (A1..C2) or all (default all)")
    flags.add_seed(ap, help="first seed of the ship phases and gyro noise, >= 0 (default 0)")
    ap.add_argument("--seeds", type=int, default=1, help="number of seeds from --seed (summary: mean, spread)")
    ap.add_argument("--method", default="all", choices=list(METHODS) + ["gravity_aided", "all"],
                    help="estimator method(s) reported beside the proposed one (default all: the gyro-only "
                         "ones); gravity_aided: the closed-loop gravity-aided study instead")
    flags.add_json(ap, "print JSON instead of tables")
    flags.add_plot(ap, "write angle traces and RMSE charts (PNG) into DIR")
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    flags.check_common(args)
    res = run(case=args.case, seed=args.seed, seeds=args.seeds, method=args.method, plot=args.plot)
    print(format_json(res, args.case != "all") if args.json else format_text(res))
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
