#!/usr/bin/env python3
"""Run a campaign: every cell a headless run, one Parquet row per run (docs/campaigns.md).

    scripts/campaign.py CONFIG [--out DIR] [--workers N] [--dask local|ADDRESS] [--resume] [--json]
                               [--list] [--chunk N] [--no-progress] [--ensemble N]

CONFIG is a YAML path or a name under config/campaigns/ (robust, smc). Results go to
DIR/results.parquet (default results/campaigns/<name>/); finished chunks are stored as they
complete, so an interrupted campaign (Ctrl-C, SIGTERM, kill -9) keeps its rows and ``--resume`` runs
only the missing cells. ``--json`` prints n_runs, wall_s, runs_per_s, engine, out (and more).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def campaign_main(argv=None) -> int:
    from obm_control.campaign.engine import CampaignInterrupted, run_campaign
    from obm_control.campaign.spec import load_campaign
    from obm_msgs_py.errors import UsageError
    from obm_msgs_py.jsonable import dumps

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("config", help="campaign YAML path or name under config/campaigns/")
    ap.add_argument("--out", type=Path, help="output directory (default results/campaigns/<name>)")
    ap.add_argument("--workers", type=int, help="processes (default: the number of cores)")
    ap.add_argument("--dask", metavar="local|ADDRESS", help="run on a Dask LocalCluster or a scheduler address")
    ap.add_argument("--resume", action="store_true", help="keep the stored rows and run only the missing cells")
    ap.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    ap.add_argument("--list", action="store_true", help="print the cells and exit")
    ap.add_argument("--chunk", type=int, help="cells per task (default: ~8 tasks per worker, at most 32)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--ensemble", type=int, metavar="N",
                    help="N perturbed copies per cell (obm_control.ensemble); rows get rmse_median, rmse_p05, "
                         "rmse_p95, rmse_min, rmse_max beside the unperturbed rmse")
    args = ap.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers = {args.workers} must be >= 1")
    if args.ensemble is not None and args.ensemble < 1:
        raise UsageError(f"--ensemble = {args.ensemble} must be >= 1")
    if args.chunk is not None and args.chunk < 1:
        raise UsageError(f"--chunk = {args.chunk} must be >= 1")
    camp = load_campaign(args.config)
    for msg, _ in camp.skipped:
        print(f"note: {msg}", file=sys.stderr)
    if args.list:
        for c in camp.cells:
            print(c.index, c.cell_id, dumps(c.values))
        return 0
    out = args.out or Path("results") / "campaigns" / camp.name
    try:
        summary = run_campaign(camp, out, workers=args.workers, dask=args.dask, resume=args.resume,
                               progress=not args.no_progress, chunk=args.chunk, ensemble=args.ensemble)
    except CampaignInterrupted as exc:
        print(str(exc), file=sys.stderr)
        return 130
    if args.json:
        print(dumps(summary))
    else:
        print(f"campaign {summary['campaign']}: {summary['n_runs']} runs ({summary['n_resumed']} already stored, "
              f"{summary['n_errors']} stopped) in {summary['wall_s']:.2f} s = {summary['runs_per_s']:.1f} runs/s "
              f"on {summary['engine']} ({summary['workers']} workers) -> {out / 'results.parquet'}")
    return 0


if __name__ == "__main__":
    from obm_control.cli.args import run_main
    sys.exit(run_main(campaign_main))
