"""``obm campaign plots``: figures of a campaign table: RMSE vs payload width, heat maps, worst case and mean per controller.

    obm campaign plots TABLE --out DIR [--json]

TABLE is a campaign output directory or a results.parquet file. Writes PNGs to DIR and prints the
worst-case and mean RMSE per problem and controller (over widths and the oscillations it flies).
"""
from __future__ import annotations

import sys
from pathlib import Path

from ..cli.args import run_main
from . import flags

PROG = "obm campaign plots"


def run(*, table, out) -> dict:
    """{"figures": PNG paths, "summary": [{"problem", "controller", "worst", "mean", "unit", "n"}]}."""
    from obm_control.campaign.analysis import ok_rows, plot_campaign, worst_and_mean
    from obm_control.campaign.store import read_table
    t = read_table(Path(table))
    paths = plot_campaign(t, Path(out))
    summary = worst_and_mean(ok_rows(t))
    return {"figures": [str(p) for p in paths],
            "summary": [{"problem": k[0], "controller": k[1], **v} for k, v in summary.items()]}


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("table", type=Path, help="campaign output directory or results.parquet")
    ap.add_argument("--out", type=Path, required=True, help="directory of the PNGs")
    flags.add_json(ap, "print the summary as JSON")
    return ap


def _main(argv) -> int:
    from obm_msgs_py.jsonable import dumps
    args = parser().parse_args(argv)
    res = run(table=args.table, out=args.out)
    if args.json:
        print(dumps(res))
        return 0
    for s in res["summary"]:
        print(f"{s['problem']:16s} {s['controller']:10s} worst {s['worst']:.4f} mean {s['mean']:.4f} {s['unit']} "
              f"({s['n']} runs)")
    for p in res["figures"]:
        print(f"figure  {p}")
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
