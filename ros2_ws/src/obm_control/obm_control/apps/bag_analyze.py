"""``obm bag analyze``: recompute a run's metrics from its MCAP bag alone and draw the standard figures.

    obm bag analyze BAG [--json] [--plot DIR]

Figures: angles, errors on a fine scale, torques, base angle and its estimate, PSD of the
steady-state error (:func:`obm_control.plots.plot_bag`).
"""
from __future__ import annotations

import sys

from obm_msgs_py.errors import UsageError

from ..cli.args import run_main
from . import flags
from .rig import format_summary

PROG = "obm bag analyze"


def run(*, bag, plot=None) -> dict:
    """The metrics of the recorded run in ``bag`` (:func:`obm_control.baglog.run_metrics`), its path
    and the figure paths (``plot``)."""
    from obm_control.baglog import read_run, run_metrics
    try:
        recorded = read_run(bag)
    except (OSError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    m = run_metrics(recorded)
    m["bag"] = str(bag)
    if plot:
        from obm_control.plots import plot_bag
        m["plots"] = [str(p) for p in plot_bag(recorded, plot)]
    return m


def format_text(m: dict) -> str:
    lines = [format_summary(m)]
    for name, c in m.get("completeness", {}).items():
        gaps = ", ".join(f"{a}-{b}" if a != b else str(a) for a, b in c["gaps"][:10]) or "none"
        lines.append(f"complete    {name}: {c['recorded']}/{c['expected']} samples; gaps {gaps}"
                     + (" ..." if len(c["gaps"]) > 10 else ""))
    lines += [f"figure      {p}" for p in m.get("plots", [])]
    return "\n".join(lines)


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("bag", help="the run's .mcap file")
    flags.add_json(ap)
    flags.add_plot(ap)
    return ap


def _main(argv) -> int:
    from obm_msgs_py.jsonable import dumps
    args = parser().parse_args(argv)
    m = run(bag=args.bag, plot=args.plot)
    print(dumps(m) if args.json else format_text(m))
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
