"""``obm campaign``: run a campaign: every cell a headless run, one Parquet row per run (docs/campaigns.md).

    obm campaign CONFIG [--out DIR] [--workers N] [--dask local|ADDRESS] [--resume] [--json]
                        [--list] [--chunk N] [--no-progress] [--ensemble N] [--rig-profile ideal|lab]

CONFIG is a YAML path or a name under config/campaigns/ (robust, smc). Results go to
DIR/results.parquet (default results/campaigns/<name>/); finished chunks are stored as they
complete, so an interrupted campaign (Ctrl-C, SIGTERM, kill -9) keeps its rows and ``--resume`` runs
only the missing cells. ``--rig-profile lab`` runs every cell on the lab rig (docs/lab.md) into
results/campaigns/<name>-lab/ by default. ``--json`` prints n_runs, wall_s, runs_per_s, engine, out (and more).
"""
from __future__ import annotations

import sys
from pathlib import Path

from obm_msgs_py.errors import UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm campaign"


def cells(config, on_note=None, rig_profile: str | None = None) -> list:
    """The campaign's cells (index, cell_id, values), without running them."""
    from obm_control.campaign.spec import load_campaign
    camp = load_campaign(config, rig_profile=rig_profile)
    for msg, _ in camp.skipped if on_note is not None else ():
        on_note(msg)
    return camp.cells


def run(*, config, out=None, workers=None, dask=None, resume: bool = False, progress: bool = True,
        chunk: int | None = None, ensemble: int | None = None, rig_profile: str | None = None,
        on_note=None) -> dict:
    """Run the missing cells of the campaign ``config`` into ``out`` (default
    results/campaigns/<name>, or <name>-<rig_profile> with ``rig_profile``: rows of another rig never
    share a results file); the engine's summary dict plus ``out``. ``on_note(message)`` is called
    for each cell the campaign skips, before the run."""
    from obm_control.campaign.engine import run_campaign
    from obm_control.campaign.spec import load_campaign
    for flag, v in (("--workers", workers), ("--ensemble", ensemble), ("--chunk", chunk)):
        if v is not None and v < 1:
            raise UsageError(f"{flag} {v}: must be >= 1")
    camp = load_campaign(config, rig_profile=rig_profile)
    for msg, _ in camp.skipped if on_note is not None else ():
        on_note(msg)
    default = camp.name if rig_profile is None else f"{camp.name}-{rig_profile}"
    out = Path(out) if out else Path("results") / "campaigns" / default
    summary = run_campaign(camp, out, workers=workers, dask=dask, resume=resume, progress=progress, chunk=chunk,
                           ensemble=ensemble)
    return {**summary, "out": str(out)}


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("config", help="campaign YAML path or name under config/campaigns/")
    ap.add_argument("--out", type=Path, help="output directory (default results/campaigns/<name>)")
    flags.add_workers(ap)
    ap.add_argument("--dask", metavar="local|ADDRESS", help="run on a Dask LocalCluster or a scheduler address")
    ap.add_argument("--resume", action="store_true", help="keep the stored rows and run only the missing cells")
    flags.add_json(ap, "print the summary as one JSON object")
    ap.add_argument("--list", action="store_true", help="print the cells and exit")
    ap.add_argument("--chunk", type=int, help="cells per task (default: ~8 tasks per worker, at most 32)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--ensemble", type=int, metavar="N",
                    help="N perturbed copies per cell (obm_control.ensemble); rows get rmse_median, rmse_p05, "
                         "rmse_p95, rmse_min, rmse_max beside the unperturbed rmse")
    flags.add_rig_profile(ap)
    return ap


def _main(argv) -> int:
    from obm_control.campaign.engine import CampaignInterrupted
    from obm_msgs_py.jsonable import dumps
    args = parser().parse_args(argv)
    flags.check_common(args)
    note = lambda msg: print(f"note: {msg}", file=sys.stderr)      # noqa: E731
    if args.list:
        for c in cells(args.config, note, rig_profile=args.rig_profile):
            print(c.index, c.cell_id, dumps(c.values))
        return 0
    try:
        summary = run(config=args.config, out=args.out, workers=args.workers, dask=args.dask, resume=args.resume,
                      progress=not args.no_progress, chunk=args.chunk, ensemble=args.ensemble,
                      rig_profile=args.rig_profile, on_note=note)
    except CampaignInterrupted as exc:
        print(str(exc), file=sys.stderr)
        return 130
    if args.json:
        print(dumps({k: v for k, v in summary.items() if k != "out"}))
    else:
        print(f"campaign {summary['campaign']}: {summary['n_runs']} runs ({summary['n_resumed']} already stored, "
              f"{summary['n_errors']} stopped) in {summary['wall_s']:.2f} s = {summary['runs_per_s']:.1f} runs/s "
              f"on {summary['engine']} ({summary['workers']} workers) -> {Path(summary['out']) / 'results.parquet'}")
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
