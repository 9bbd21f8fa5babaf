#!/usr/bin/env python3
"""Generate the reproduction report: the monograph's result tables as Markdown + PNG + CSV.

    scripts/report.py [--out docs/results] [--from DIR] [--tune DIR] [--workers N] [--ensemble N]

Runs the campaigns it needs (robust, resolution; into a temporary directory, or reuses
DIR/<campaign>/ with ``--from DIR``), the estimation study, and whatever optional studies exist
(μ design keys, ``scripts/smc_study.py --table 6.3``, ``scripts/robustness_report.py --muc``),
and writes OUT/README.md, one CSV of cited campaign rows per campaign table and the figures.
Gain searches are read from the ``scripts/tune.py`` stores in ``--tune`` (default results/tune).
The monograph's printed values come from ``config/book/book_values.json`` (``--book``): the book
value and the ratio ours/book stand beside every cell of Tables 4.1–4.4, 4.7–4.9, 5.1 and 5.2.
Campaign RMSE cells are ``median [p05–p95]`` where the stores have ensembles, else the single run.
Rerunning on the same commit gives byte-identical files.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def campaign_rows(name: str, from_dir: Path | None, tmp: Path, workers, ensemble: int = 16):
    """Rows of a campaign: the stored ones in FROM/<name> (resumed to completion) or a fresh run, each
    cell with ``ensemble`` perturbed copies (obm_control.ensemble)."""
    from obm_control.campaign.analysis import ok_rows
    from obm_control.campaign.engine import run_campaign
    from obm_control.campaign.spec import load_campaign
    from obm_control.campaign.store import Store
    camp = load_campaign(name)
    out = (from_dir / name) if from_dir else tmp / name
    run_campaign(camp, out, workers=workers, resume=True, progress=False, ensemble=ensemble)
    ids = {c.cell_id for c in camp.cells}
    table = Store(out).read()
    return [r for r in ok_rows(table) if r["cell_id"] in ids], table


def run_tune(search: str, store: Path, plot: Path, workers) -> None:
    """scripts/tune.py SEARCH with its defaults into STORE (resumed), cost-surface figure into PLOT."""
    cmd = [sys.executable, str(ROOT / "scripts" / "tune.py"), search, "--out", str(store), "--resume", "--plot",
           str(plot), "--json"] + (["--workers", str(workers)] if workers else [])
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        print(f"note: tune.py {search} failed: {(r.stderr.strip().splitlines() or [''])[-1]}", file=sys.stderr)


def report_main(argv=None) -> int:
    from obm_control.campaign import report as rp
    from obm_control.campaign.analysis import plot_campaign
    from obm_plant.params import load_rig_params

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "results", help="output directory (docs/results)")
    ap.add_argument("--from", dest="from_dir", type=Path, help="campaign stores DIR/<name>/ to reuse (resumed)")
    ap.add_argument("--tune", type=Path, default=ROOT / "results" / "tune", help="tune.py stores (results/tune)")
    ap.add_argument("--workers", type=int, help="campaign processes (default: the number of cores)")
    ap.add_argument("--skip-tune", action="store_true", help="do not run missing gain searches (tables say so)")
    ap.add_argument("--book", type=Path, default=rp.BOOK_FILE,
                    help="the monograph's printed values (config/book/book_values.json)")
    ap.add_argument("--ensemble", type=int, default=16, metavar="N",
                    help="perturbed copies per campaign cell, N >= 16 (default 16): RMSE cells are median [p05–p95]")
    args = ap.parse_args(argv)
    if args.ensemble < 16:
        from obm_msgs_py.errors import UsageError
        raise UsageError(f"--ensemble = {args.ensemble}: a report's intervals need N >= 16")
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    book = rp.load_book(args.book)
    if not book:
        print(f"note: no book values in {args.book}: the book columns say —", file=sys.stderr)
    designs = rp.design_files()
    tables = [rp.table_polytope(load_rig_params(), book), rp.table_gamma(designs, book), rp.table_mu(designs, book),
              rp.table_orders(designs, book), rp.table_muc(book)]
    with tempfile.TemporaryDirectory() as tmp:
        robust, robust_table = campaign_rows("robust", args.from_dir, Path(tmp), args.workers, args.ensemble)
        resolution, _ = campaign_rows("resolution", args.from_dir, Path(tmp), args.workers, args.ensemble)
    tables.append(rp.table_nominal(robust, "robust", "table_5_1", "Table 5.1 — nominal RMSE, attitude control",
                                   ("attitude_local", "attitude_global"), book))
    tables.append(rp.table_nominal(robust, "robust", "table_5_2", "Table 5.2 — nominal RMSE, position control",
                                   ("position_global",), book))
    rob = rp.table_robust(robust, "robust")
    rob.figures = [p.name for p in plot_campaign(robust_table, out)]
    tables += [rob, rp.table_resolution(resolution, "resolution"), rp.table_smc(), rp.table_estimation()]
    if not args.skip_tune:
        for search in ("pid", "F"):          # resumed: instant when the store is complete
            run_tune(search, args.tune / search, out, args.workers)
    tune = rp.table_tune(args.tune)
    for t, fig in zip(tune, ("F_cost_surface.png", "pid_cost_surface.png")):
        if (out / fig).is_file() and t.rows:
            t.figures = [fig]
    tables += tune
    paths = rp.write_report(tables, out)
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    from obm_control.cli.args import run_main
    sys.exit(run_main(report_main))
