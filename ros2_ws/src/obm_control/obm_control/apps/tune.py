"""``obm tune``: gain searches through the campaign engine and store: F of the H∞ laws [4.62] and the PID gains (§8).

    obm tune F   [--F1 20:90:5] [--F2 20:90:5] [--refine 4] [--controller K22]
                 [--scenario attitude_global_double] [common options]
    obm tune pid [--scenario attitude_global_double] [--iterations 40] [--surface 15] [common options]
    common options: [--out DIR] [--workers N] [--dask local|ADDRESS] [--resume] [--json] [--plot DIR]

``F``: the monograph's direct search for the linear state feedback F [4.62], one campaign cell per
(F1, F2): the worker designs the controller with that F and flies it; the cost is
‖e_s‖_F = RMSE·√802 [deg]. ``--refine R`` adds a step-1 grid of ±R around the coarse optimum.
``pid``: a compass search over the six gains in log space (each generation one batch of cells: every
gain × and ÷ the step), then a cost-surface grid over (FP1, FI1) at the optimum. Rows go to
DIR/results.parquet (default results/tune/<F|pid>); ``--plot DIR`` writes the cost surface as PNG.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from obm_msgs_py.errors import RunFailed, UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm tune"
PID_KEYS = (("FP", 0), ("FP", 1), ("FD", 0), ("FD", 1), ("FI", 0), ("FI", 1))
N_STEADY = 802    # 2 links x 401 steady-state samples: ||e_s||_F = RMSE * sqrt(802)
COST_UNIT = "deg (Frobenius norm of the 802 steady-state errors)"


class Evaluator:
    """Runs batches of cells into one store; remembers every cost by cell_id."""

    def __init__(self, name, scenario, *, out=None, workers=None, dask=None, resume=False, progress=True):
        self.name, self.scenario = name, scenario
        self.out = Path(out) if out else Path("results") / "tune" / name
        self.workers, self.dask, self.resume, self.progress = workers, dask, resume, progress
        self.n_runs, self.wall = 0, 0.0
        self.first = not resume

    def run(self, values_list) -> list[dict]:
        from obm_control.campaign.engine import run_campaign
        from obm_control.campaign.spec import Campaign, Cell
        from obm_control.campaign.store import Store
        cells = [Cell(i, v) for i, v in enumerate(values_list)]
        camp = Campaign(self.name, "", self.scenario, cells)
        resume = not self.first or self.resume
        s = run_campaign(camp, self.out, workers=self.workers, dask=self.dask, resume=resume, progress=self.progress)
        self.first = False
        self.n_runs += s["n_runs"]
        self.wall += s["wall_s"]
        by_id = {r["cell_id"]: r for r in Store(self.out).read().to_pylist()}
        return [by_id[c.cell_id] for c in cells]


def cost(row) -> float:
    """‖e_s‖_F of a stored row [deg]; NaN for a row without a run (no admissible design, a stop)."""
    return row["rmse"] * math.sqrt(N_STEADY) if not row.get("error") and row.get("rmse") is not None else math.nan


def search_F(*, F1, F2, controller: str = "K22", scenario: str = "attitude_global_double", refine: int = 4,
             margin: float | None = None, out=None, workers=None, dask=None, resume: bool = False,
             plot=None, progress: bool = True) -> dict:
    """Direct search over F = [F1, F2] [4.62] (spec §7.1): minimise ‖e_s‖_F = RMSE·√802 of ``scenario``
    over the grid ``F1`` × ``F2`` (lists), then a step-1 grid of ±``refine`` around the optimum.

    Returns the optimum (``F_best``, ``cost_best``), the coarse grid (``F1``, ``F2``, ``cost``: NaN
    where F admits no controller, listed in ``no_controller`` with the reason) and the store's
    bookkeeping (``n_runs``, ``wall_s``, ``out``).
    """
    ev = Evaluator("F", scenario, out=out, workers=workers, dask=dask, resume=resume, progress=progress)
    extra = {} if margin is None else {"margin": float(margin)}

    def cells(a_values, b_values):
        return [{"controller": controller, "F1": a, "F2": b, **extra} for a in a_values for b in b_values]

    rows = ev.run(cells(F1, F2))
    C = np.array([cost(r) for r in rows]).reshape(len(F1), len(F2))
    failed = [{"F": [r["F1"], r["F2"]], "reason": r["error"]} for r in rows if r.get("error")]
    if np.all(np.isnan(C)):
        raise RunFailed("no admissible controller anywhere on the F grid"
                        + (f" ({failed[0]['reason']})" if failed else ""))
    i, j = np.unravel_index(np.nanargmin(C), C.shape)
    best, best_cost = (F1[i], F2[j]), float(C[i, j])
    fine = None
    if refine:
        r = range(-refine, refine + 1)
        fF1 = [best[0] + d for d in r if F1[0] <= best[0] + d <= F1[-1]]
        fF2 = [best[1] + d for d in r if F2[0] <= best[1] + d <= F2[-1]]
        frows = ev.run(cells(fF1, fF2))
        fine = (fF1, fF2, np.array([cost(x) for x in frows]).reshape(len(fF1), len(fF2)))
        if not np.all(np.isnan(fine[2])):
            fi, fj = np.unravel_index(np.nanargmin(fine[2]), fine[2].shape)
            if fine[2][fi, fj] < best_cost:
                best, best_cost = (fF1[fi], fF2[fj]), float(fine[2][fi, fj])
    res = {"search": "F", "controller": controller, "scenario": scenario, "F_best": list(best),
           "cost_best": best_cost, "cost_unit": COST_UNIT, "n_runs": ev.n_runs, "wall_s": ev.wall,
           "out": str(ev.out), "n_inadmissible": int(np.isnan(C).sum()), "no_controller": failed,
           "F1": list(F1), "F2": list(F2), "cost": [[None if math.isnan(v) else float(v) for v in row] for row in C]}
    if plot:
        res["figure"] = str(plot_F(F1, F2, C, fine, best, plot, controller, scenario))
    return res


def plot_F(F1, F2, C, fine, best, outdir, controller, scenario) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from obm_control.campaign.analysis import save
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 5))
    cs = ax.contourf(F2, F1, np.log10(C), 30, cmap="viridis")
    fig.colorbar(cs, ax=ax, label="log10 ||e_s||_F [deg]")
    ax.plot(best[1], best[0], "r*", ms=12, label=f"optimum F = ({best[0]:g}, {best[1]:g})")
    ax.set_xlabel("F2")
    ax.set_ylabel("F1")
    ax.set_title(f"F search [4.62]: {controller} on {scenario}")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return save(fig, out / "F_cost_surface.png")


def _gains_value(g) -> dict:
    return {k: [float(v) for v in g[k]] for k in ("FP", "FD", "FI")}


def search_pid(*, scenario: str = "attitude_global_double", iterations: int = 40, surface: int = 15, out=None,
               workers=None, dask=None, resume: bool = False, plot=None, progress: bool = True) -> dict:
    """Compass search over the six PID gains in log space (§8) from the default gains, then a
    ``surface`` × ``surface`` cost grid over (FP1, FI1) at the optimum."""
    from obm_control.laws.pid import DEFAULT_GAINS
    ev = Evaluator("pid", scenario, out=out, workers=workers, dask=dask, resume=resume, progress=progress)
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
    for _ in range(iterations):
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
    res = {"search": "pid", "scenario": scenario, "gains_best": gains, "cost_best": best,
           "cost_default": start, "rmse_best_deg": best_row["rmse"], "cost_unit": COST_UNIT, "history": history}
    if surface:
        fp = np.exp(x[0]) * np.logspace(-0.5, 0.5, surface)
        fi = np.exp(x[4]) * np.logspace(-0.5, 0.5, surface)
        vals = []
        for a in fp:
            for b in fi:
                g = {k: list(v) for k, v in gains.items()}
                g["FP"][0], g["FI"][0] = float(f"{a:.6g}"), float(f"{b:.6g}")
                vals.append({"controller": "PID", "controller.gains": g})
        S = np.array([cost(r) for r in ev.run(vals)]).reshape(len(fp), len(fi))
        if plot:
            res["figure"] = str(plot_pid(fp, fi, S, gains, history, plot, scenario))
    res.update(n_runs=ev.n_runs, wall_s=ev.wall, out=str(ev.out))
    return res


def plot_pid(fp, fi, S, gains, history, outdir, scenario) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    from obm_control.campaign.analysis import save
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(10, 4.2))
    cs = a0.contourf(fi, fp, np.log10(S), 30, cmap="viridis")
    fig.colorbar(cs, ax=a0, label="log10 ||e_s||_F [deg]")
    a0.plot(gains["FI"][0], gains["FP"][0], "r*", ms=12, label="compass-search optimum")
    a0.set_xscale("log")
    a0.set_yscale("log")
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
    a1.set_title(f"compass search on {scenario}", fontsize=9)
    a1.grid(True, alpha=0.3)
    fig.tight_layout()
    return save(fig, out / "pid_cost_surface.png")


def run(*, search: str, scenario: str = "attitude_global_double", controller: str = "K22", F1: str = "20:90:5",
        F2: str = "20:90:5", refine: int = 4, iterations: int = 40, surface: int = 15, out=None, workers=None,
        dask=None, resume: bool = False, plot=None, progress: bool = True) -> dict:
    """One gain search, ``search`` = "F" (grids ``F1``, ``F2`` as LO:HI[:STEP]) or "pid"."""
    if search not in ("F", "pid"):
        raise UsageError(f"search {search!r} is unknown; allowed: F, pid")
    for flag, v in (("--refine", refine), ("--iterations", iterations), ("--surface", surface)):
        if v < 0:
            raise UsageError(f"{flag} {v}: must be >= 0")
    common = dict(scenario=scenario, out=out, workers=workers, dask=dask, resume=resume, plot=plot, progress=progress)
    if search == "F":
        return search_F(F1=flags.parse_range(F1, "--F1"), F2=flags.parse_range(F2, "--F2"), controller=controller,
                        refine=refine, **common)
    return search_pid(iterations=iterations, surface=surface, **common)


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("search", choices=("F", "pid"), help="F: H-infinity state feedback [4.62]; pid: PID gains")
    ap.add_argument("--scenario", default="attitude_global_double",
                    help="scenario of the cost (default attitude_global_double)")
    flags.add_controller(ap, "K22", "H-infinity law of the F search (default K22)")
    ap.add_argument("--F1", default="20:90:5", help="F1 grid LO:HI[:STEP] [1/s^2] (default 20:90:5)")
    ap.add_argument("--F2", default="20:90:5", help="F2 grid LO:HI[:STEP] [1/s] (default 20:90:5)")
    ap.add_argument("--refine", type=int, default=4, help="step-1 refinement half-width around the optimum (0: none)")
    ap.add_argument("--iterations", type=int, default=40, help="PID compass-search generations (default 40)")
    ap.add_argument("--surface", type=int, default=15, help="PID cost-surface grid size per axis (0: none)")
    ap.add_argument("--out", type=Path, help="store directory (default results/tune/<search>)")
    flags.add_workers(ap)
    ap.add_argument("--dask", metavar="local|ADDRESS", help="run on a Dask LocalCluster or a scheduler address")
    ap.add_argument("--resume", action="store_true", help="reuse the rows already in the store")
    flags.add_json(ap)
    flags.add_plot(ap, "write the cost-surface figure to DIR")
    return ap


def format_text(res: dict) -> str:
    if res["search"] == "F":
        return (f"best F = {res['F_best']}  (||e_s||_F = {res['cost_best']:.4f} deg; {res['controller']} on "
                f"{res['scenario']}; {res['n_runs']} runs in {res['wall_s']:.1f} s) -> {res['out']}")
    return (f"best PID gains {res['gains_best']}  (||e_s||_F = {res['cost_best']:.4f} deg, default gains "
            f"{res['cost_default']:.4f}; {res['n_runs']} runs in {res['wall_s']:.1f} s) -> {res['out']}")


def _main(argv) -> int:
    from obm_msgs_py.jsonable import dumps
    args = parser().parse_args(argv)
    flags.check_common(args)
    res = run(search=args.search, scenario=args.scenario, controller=args.controller, F1=args.F1, F2=args.F2,
              refine=args.refine, iterations=args.iterations, surface=args.surface, out=args.out,
              workers=args.workers, dask=args.dask, resume=args.resume, plot=args.plot, progress=not args.json)
    print(dumps(res) if args.json else format_text(res))
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
