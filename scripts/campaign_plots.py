#!/usr/bin/env python3
"""Figures of a campaign table: RMSE vs payload width, heat maps, worst case and mean per controller.

    scripts/campaign_plots.py TABLE --out DIR [--json]

TABLE is a campaign output directory or a results.parquet file. Writes PNGs to DIR and prints the
worst-case and mean RMSE per problem and controller (over widths and the oscillations it flies).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def plots_main(argv=None) -> int:
    from obm_control.campaign.analysis import plot_campaign, worst_and_mean, ok_rows
    from obm_control.campaign.store import read_table
    from obm_msgs_py.jsonable import dumps

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("table", type=Path, help="campaign output directory or results.parquet")
    ap.add_argument("--out", type=Path, required=True, help="directory of the PNGs")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = ap.parse_args(argv)
    table = read_table(args.table)
    paths = plot_campaign(table, args.out)
    summary = worst_and_mean(ok_rows(table))
    if args.json:
        print(dumps({"figures": [str(p) for p in paths],
                     "summary": [{"problem": k[0], "controller": k[1], **v} for k, v in summary.items()]}))
    else:
        for (prob, ctrl), v in summary.items():
            print(f"{prob:16s} {ctrl:10s} worst {v['worst']:.4f} mean {v['mean']:.4f} {v['unit']} ({v['n']} runs)")
        for p in paths:
            print(f"figure  {p}")
    return 0


if __name__ == "__main__":
    from obm_control.cli.args import run_main
    sys.exit(run_main(plots_main))
