#!/usr/bin/env python3
"""Gain searches through the campaign engine and store: F of the H∞ laws [4.62] and the PID gains (§8).

    scripts/tune.py F   [--F1 20:90:5] [--F2 20:90:5] [--refine 4] [--controller K22]
                        [--scenario attitude_global_double] [common options]
    scripts/tune.py pid [--scenario attitude_global_double] [--iterations 40] [--surface 15] [common options]
    common options: [--out DIR] [--workers N] [--dask local|ADDRESS] [--resume] [--json] [--plot DIR]

``F``: the direct search of design_controllers.py --search-F, one campaign cell per (F1, F2): the
worker designs the controller with that F and flies it; the cost is ‖e_s‖_F = RMSE·√802 [deg].
``--refine R`` adds a step-1 grid of ±R around the coarse optimum. ``pid``: a compass search over
the six gains in log space (each generation one batch of cells: every gain × and ÷ the step), then
a cost-surface grid over (FP1, FI1) at the optimum. Rows go to DIR/results.parquet (default
results/tune/<F|pid>); ``--plot DIR`` writes the cost surface as PNG.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

PID_KEYS = (("FP", 0), ("FP", 1), ("FD", 0), ("FD", 1), ("FI", 0), ("FI", 1))
N_STEADY = 802    # 2 links x 401 steady-state samples: ||e_s||_F = RMSE * sqrt(802)


def parse_range(text: str) -> list[float]:
    from obm_msgs_py.errors import UsageError
    try:
        lo, hi, *step = (float(x) for x in text.split(":"))
    except ValueError:
        raise UsageError(f"range {text!r} must be LO:HI[:STEP]") from None
    step = step[0] if step else 1.0
    if step <= 0 or hi < lo:
        raise UsageError(f"range {text!r}: need LO <= HI and STEP > 0")
    return [float(x) for x in np.arange(lo, hi + 0.5 * step, step)]


class Evaluator:
    """Runs batches of cells into one store; remembers every cost by cell_id."""

    def __init__(self, name, scenario, args):
        from obm_control.campaign.store import Store
        self.name, self.scenario, self.args = name, scenario, args
        self.out = args.out or Path("results") / "tune" / name
        self.n_runs, self.wall = 0, 0.0
        self.first = not args.resume

    def run(self, values_list) -> list[dict]:
        from obm_control.campaign.engine import run_campaign
        from obm_control.campaign.spec import Campaign, Cell
        from obm_control.campaign.store import Store
        cells = [Cell(i, v) for i, v in enumerate(values_list)]
        camp = Campaign(self.name, "", self.scenario, cells)
        resume = not self.first or self.args.resume
        s = run_campaign(camp, self.out, workers=self.args.workers, dask=self.args.dask, resume=resume,
                         progress=not self.args.json)
        self.first = False
        self.n_runs += s["n_runs"]
        self.wall += s["wall_s"]
        by_id = {r["cell_id"]: r for r in Store(self.out).read().to_pylist()}
        return [by_id[c.cell_id] for c in cells]


def cost(row) -> float:
    return row["rmse"] * math.sqrt(N_STEADY) if not row.get("error") and row.get("rmse") is not None else math.nan


def search_F(args) -> dict:
    ev = Evaluator("F", args.scenario, args)
    F1, F2 = parse_range(args.F1), parse_range(args.F2)
    grid = [{"controller": args.controller, "F1": a, "F2": b} for a in F1 for b in F2]
    rows = ev.run(grid)
    C = np.array([cost(r) for r in rows]).reshape(len(F1), len(F2))
    if np.all(np.isnan(C)):
        from obm_msgs_py.errors import UsageError
        raise UsageError("no admissible design on the F grid")
    i, j = np.unravel_index(np.nanargmin(C), C.shape)
    best = (F1[i], F2[j])
    fine = None
    if args.refine:
        r = range(-args.refine, args.refine + 1)
        fF1 = [best[0] + d for d in r if F1[0] <= best[0] + d <= F1[-1]]
        fF2 = [best[1] + d for d in r if F2[0] <= best[1] + d <= F2[-1]]
        frows = ev.run([{"controller": args.controller, "F1": a, "F2": b} for a in fF1 for b in fF2])
        fine = (fF1, fF2, np.array([cost(x) for x in frows]).reshape(len(fF1), len(fF2)))
        fi, fj = np.unravel_index(np.nanargmin(fine[2]), fine[2].shape)
        if fine[2][fi, fj] < C[i, j]:
            best = (fF1[fi], fF2[fj])
    best_cost = min(np.nanmin(C), np.nanmin(fine[2]) if fine else np.inf)
    res = {"search": "F", "controller": args.controller, "scenario": args.scenario, "F_best": list(best),
           "cost_best": float(best_cost), "cost_unit": "deg (Frobenius norm of the 802 steady-state errors)",
           "n_runs": ev.n_runs, "wall_s": ev.wall, "out": str(ev.out), "n_inadmissible": int(np.isnan(C).sum())}
    if args.plot:
        res["figure"] = str(plot_F(F1, F2, C, fine, best, args))
    return res


def plot_F(F1, F2, C, fine, best, args) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from obm_control.campaign.analysis import save
    out = Path(args.plot)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 5))
    cs = ax.contourf(F2, F1, np.log10(C), 30, cmap="viridis")
    fig.colorbar(cs, ax=ax, label="log10 ||e_s||_F [deg]")
    ax.plot(best[1], best[0], "r*", ms=12, label=f"optimum F = ({best[0]:g}, {best[1]:g})")
    ax.set_xlabel("F2")
    ax.set_ylabel("F1")
    ax.set_title(f"F search [4.62]: {args.controller} on {args.scenario}")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return save(fig, out / "F_cost_surface.png")


def _gains_value(g) -> dict:
    return {k: [float(v) for v in g[k]] for k in ("FP", "FD", "FI")}


def search_pid(args) -> dict:
    from obm_control.laws.pid import DEFAULT_GAINS
    ev = Evaluator("pid", args.scenario, args)
    x = np.log([DEFAULT_GAINS[k][j] for k, j in PID_KEYS])
    step = math.log(1.5)

    def cell(logx):
        g = {k: [0.0, 0.0] for k in ("FP", "FD", "FI")}
        for (k, j), v in zip(PID_KEYS, np.exp(logx)):
            g[k][j] = float(f"{v:.6g}")
        return {"controller": "PID", "controller.gains": _gains_value(g)}

    best_row = ev.run([cell(x)])[0]
    best = cost(best_row)
    start = best
    history = [best]
    for _ in range(args.iterations):
        if step < math.log(1.01):
            break
        cand = []
        for i in range(len(x)):
            for s in (step, -step):
                y = x.copy()
                y[i] += s
                cand.append(y)
        rows = ev.run([cell(y) for y in cand])
        costs = [cost(r) for r in rows]
        k = int(np.nanargmin(costs))
        if costs[k] < best:
            best, x, best_row = costs[k], cand[k], rows[k]
        else:
            step *= 0.5
        history.append(best)
    gains = cell(x)["controller.gains"]
    res = {"search": "pid", "scenario": args.scenario, "gains_best": gains, "cost_best": best,
           "cost_default": start, "rmse_best_deg": best_row["rmse"],
           "cost_unit": "deg (Frobenius norm of the 802 steady-state errors)", "history": history}
    if args.surface:
        fp = np.exp(x[0]) * np.logspace(-0.5, 0.5, args.surface)
        fi = np.exp(x[4]) * np.logspace(-0.5, 0.5, args.surface)
        vals = []
        for a in fp:
            for b in fi:
                g = {k: list(v) for k, v in gains.items()}
                g["FP"][0], g["FI"][0] = float(f"{a:.6g}"), float(f"{b:.6g}")
                vals.append({"controller": "PID", "controller.gains": g})
        S = np.array([cost(r) for r in ev.run(vals)]).reshape(len(fp), len(fi))
        if args.plot:
            res["figure"] = str(plot_pid(fp, fi, S, gains, history, args))
    res.update(n_runs=ev.n_runs, wall_s=ev.wall, out=str(ev.out))
    return res


def plot_pid(fp, fi, S, gains, history, args) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from obm_control.campaign.analysis import save
    out = Path(args.plot)
    out.mkdir(parents=True, exist_ok=True)
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(10, 4.2))
    cs = a0.contourf(fi, fp, np.log10(S), 30, cmap="viridis")
    fig.colorbar(cs, ax=a0, label="log10 ||e_s||_F [deg]")
    a0.plot(gains["FI"][0], gains["FP"][0], "r*", ms=12, label="compass-search optimum")
    a0.set_xscale("log")
    a0.set_yscale("log")
    from matplotlib.ticker import NullFormatter
    for axis, v in ((a0.xaxis, fi), (a0.yaxis, fp)):
        ticks = [v[0], v[len(v) // 2], v[-1]]
        axis.set_ticks(ticks, [f"{x:.3g}" for x in ticks])
        axis.set_minor_formatter(NullFormatter())
    a0.set_xlabel("FI1")
    a0.set_ylabel("FP1")
    a0.set_title("PID cost over (FP1, FI1), other gains at the optimum", fontsize=9)
    a0.legend(fontsize=8)
    a1.plot(history, "o-", ms=3)
    a1.set_xlabel("generation")
    a1.set_ylabel("best ||e_s||_F [deg]")
    a1.set_title(f"compass search on {args.scenario}", fontsize=9)
    a1.grid(True, alpha=0.3)
    fig.tight_layout()
    return save(fig, out / "pid_cost_surface.png")


def tune_main(argv=None) -> int:
    from obm_msgs_py.errors import UsageError
    from obm_msgs_py.jsonable import dumps
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("search", choices=("F", "pid"), help="F: H-infinity state feedback [4.62]; pid: PID gains")
    ap.add_argument("--scenario", default="attitude_global_double", help="scenario of the cost (default "
                    "attitude_global_double)")
    ap.add_argument("--controller", default="K22", help="H-infinity law of the F search (default K22)")
    ap.add_argument("--F1", default="20:90:5", help="F1 grid LO:HI[:STEP] (default 20:90:5)")
    ap.add_argument("--F2", default="20:90:5", help="F2 grid LO:HI[:STEP] (default 20:90:5)")
    ap.add_argument("--refine", type=int, default=4, help="step-1 refinement half-width around the optimum (0: none)")
    ap.add_argument("--iterations", type=int, default=40, help="PID compass-search generations (default 40)")
    ap.add_argument("--surface", type=int, default=15, help="PID cost-surface grid size per axis (0: none)")
    ap.add_argument("--out", type=Path, help="store directory (default results/tune/<search>)")
    ap.add_argument("--workers", type=int, help="processes (default: the number of cores)")
    ap.add_argument("--dask", metavar="local|ADDRESS", help="run on Dask")
    ap.add_argument("--resume", action="store_true", help="reuse the rows already in the store")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    ap.add_argument("--plot", metavar="DIR", help="write the cost-surface figure to DIR")
    args = ap.parse_args(argv)
    if args.refine < 0 or args.iterations < 0 or args.surface < 0:
        raise UsageError("--refine, --iterations and --surface must be >= 0")
    res = search_F(args) if args.search == "F" else search_pid(args)
    if args.json:
        print(dumps(res))
    elif args.search == "F":
        print(f"best F = {res['F_best']}  (||e_s||_F = {res['cost_best']:.4f} deg; {res['controller']} on "
              f"{res['scenario']}; {res['n_runs']} runs in {res['wall_s']:.1f} s) -> {res['out']}")
    else:
        print(f"best PID gains {res['gains_best']}  (||e_s||_F = {res['cost_best']:.4f} deg, default gains "
              f"{res['cost_default']:.4f}; {res['n_runs']} runs in {res['wall_s']:.1f} s) -> {res['out']}")
    return 0


if __name__ == "__main__":
    from obm_control.cli.args import run_main
    sys.exit(run_main(tune_main))
