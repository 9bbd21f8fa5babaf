"""``obm report``: generate the reproduction report: the monograph's result tables as Markdown + PNG + CSV.

    obm report [--out docs/results] [--from DIR] [--tune DIR] [--workers N] [--ensemble N]

Runs the campaigns it needs (robust, resolution; into a temporary directory, or reuses
DIR/<campaign>/ with ``--from DIR``), the estimation study, and whatever optional studies exist
(μ design keys, ``obm smc study --table 6.3``, ``obm robustness --muc``), and writes OUT/README.md,
one CSV of cited campaign rows per campaign table and the figures. Gain searches are read from the
``obm tune`` stores in ``--tune`` (default results/tune). The monograph's printed values come from
``config/book/book_values.json`` (``--book``): the book value and the ratio ours/book stand beside
every cell of Tables 4.1–4.4, 4.7–4.9, 5.1 and 5.2. Campaign RMSE cells are ``median [p05–p95]``
where the stores have ensembles, else the single run. Rerunning on the same commit gives
byte-identical files.
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

from obm_msgs_py.errors import UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm report"
MIN_ENSEMBLE = 16


def _root() -> Path:
    """The checkout: the directory holding config/."""
    from obm_plant.paths import config_dir
    return config_dir().parent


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


def run_tune(search: str, store: Path, plot: Path, workers) -> str | None:
    """``obm tune SEARCH`` with its defaults into STORE (resumed) in a fresh process, the cost-surface
    figure into PLOT; None, or the failure's last line."""
    cmd = [sys.executable, "-m", "obm_control.apps.tune", search, "--out", str(store), "--resume", "--plot", str(plot),
           "--json"] + (["--workers", str(workers)] if workers else [])
    r = subprocess.run(cmd, capture_output=True, text=True)
    return None if r.returncode == 0 else ((r.stderr.strip().splitlines() or [""])[-1])


def run(*, out=None, from_dir=None, tune=None, workers=None, skip_tune: bool = False, book=None,
        ensemble: int = 16, on_note=None) -> list[str]:
    """Write the report into ``out`` (default docs/results); the paths written. ``on_note(message)``
    hears what is missing (book values, a gain search that failed)."""
    from obm_control.campaign import report as rp
    from obm_control.campaign.analysis import plot_campaign
    from obm_plant.params import load_rig_params
    note = on_note or (lambda msg: None)
    if ensemble < MIN_ENSEMBLE:
        raise UsageError(f"--ensemble {ensemble}: a report's intervals need N >= {MIN_ENSEMBLE}")
    out = Path(out) if out else _root() / "docs" / "results"
    tune = Path(tune) if tune else _root() / "results" / "tune"
    book_file = Path(book) if book else rp.BOOK_FILE
    from_dir = Path(from_dir) if from_dir else None
    out.mkdir(parents=True, exist_ok=True)
    book_values = rp.load_book(book_file)
    if not book_values:
        note(f"no book values in {book_file}: the book columns say —")
    designs = rp.design_files()
    tables = [rp.table_polytope(load_rig_params(), book_values), rp.table_gamma(designs, book_values),
              rp.table_mu(designs, book_values), rp.table_orders(designs, book_values), rp.table_muc(book_values)]
    with tempfile.TemporaryDirectory() as tmp:
        robust, robust_table = campaign_rows("robust", from_dir, Path(tmp), workers, ensemble)
        resolution, _ = campaign_rows("resolution", from_dir, Path(tmp), workers, ensemble)
    tables.append(rp.table_nominal(robust, "robust", "table_5_1", "Table 5.1 — nominal RMSE, attitude control",
                                   ("attitude_local", "attitude_global"), book_values))
    tables.append(rp.table_nominal(robust, "robust", "table_5_2", "Table 5.2 — nominal RMSE, position control",
                                   ("position_global",), book_values))
    rob = rp.table_robust(robust, "robust")
    rob.figures = [p.name for p in plot_campaign(robust_table, out)]
    tables += [rob, rp.table_resolution(resolution, "resolution"), rp.table_smc(), rp.table_estimation()]
    if not skip_tune:
        for search in ("pid", "F"):          # resumed: instant when the store is complete
            failed = run_tune(search, tune / search, out, workers)
            if failed is not None:
                note(f"obm tune {search} failed: {failed}")
    tune_tables = rp.table_tune(tune)
    for t, fig in zip(tune_tables, ("F_cost_surface.png", "pid_cost_surface.png")):
        if (out / fig).is_file() and t.rows:
            t.figures = [fig]
    tables += tune_tables
    return [str(p) for p in rp.write_report(tables, out)]


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("--out", type=Path, help="output directory (default docs/results beside config/)")
    ap.add_argument("--from", dest="from_dir", type=Path, help="campaign stores DIR/<name>/ to reuse (resumed)")
    ap.add_argument("--tune", type=Path, help="obm tune stores (default results/tune beside config/)")
    flags.add_workers(ap, "campaign processes (default: one per core)")
    ap.add_argument("--skip-tune", action="store_true", help="do not run missing gain searches (tables say so)")
    ap.add_argument("--book", type=Path, help="the monograph's printed values (default config/book/book_values.json)")
    ap.add_argument("--ensemble", type=int, default=16, metavar="N",
                    help="perturbed copies per campaign cell, N >= 16 (default 16): RMSE cells are median [p05–p95]")
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    flags.check_common(args)
    paths = run(out=args.out, from_dir=args.from_dir, tune=args.tune, workers=args.workers, skip_tune=args.skip_tune,
                book=args.book, ensemble=args.ensemble, on_note=lambda msg: print(f"note: {msg}", file=sys.stderr))
    for p in paths:
        print(p)
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
