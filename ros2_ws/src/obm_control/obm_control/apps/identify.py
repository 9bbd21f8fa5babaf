"""``obm identify``: identify the lab rig's hardware effects from the bag of an excitation run (issue 20).

    obm identify BAG [--window N] [--skip S] [--order rigid|compliant|both] [--max-nfev N] [--out FILE] [--json]

Reads only what a real rig records (encoders, commanded torques); fits friction (Coulomb, breakaway,
Stribeck velocity, viscous), the loop delay, the current-loop lag, the torque-constant ratio and,
with ``--order compliant``/``both``, link-2 compliance, by output-error least squares on windows of
the record (:mod:`obm_control.identify`). Prints each estimate with its 95 % interval, which ones the
excitation does not determine and why, and (``both``) the model order BIC chooses.
"""
from __future__ import annotations

import sys

from obm_msgs_py.errors import UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm identify"
ORDERS = {"rigid": ("rigid",), "compliant": ("compliant",), "both": ("rigid", "compliant")}


def run(*, bag, window: int = 20, skip_s: float = 2.0, order: str = "both", max_nfev: int = 60) -> dict:
    """The identification result (:func:`obm_control.identify.run`) of ``bag``."""
    from obm_control.baglog import BagError
    from obm_control.identify import run as identify

    from ..cli.bag import bag_file
    path = bag_file(bag)
    try:
        return identify(bag=path, window=window, skip_s=skip_s, orders=ORDERS[order], max_nfev=max_nfev)
    except (OSError, BagError) as exc:
        raise UsageError(str(exc)) from None


def format_text(r: dict) -> str:
    lines = [f"identification of {r['bag']} ({r['scenario']}): {r['method']}; {r['wall_s']:.0f} s"]
    for order, m in r["models"].items():
        w = ", ".join(f"{k} Q {v['Q']:.0f} (p {v['p_value']:.2g})" for k, v in m["whiteness"].items())
        lines.append(f"model {order}: BIC {m['bic']:.1f}, rms residual {m['rms_residual_counts']:.3f} counts, "
                     f"Ljung-Box {w}")
        for name, e in m["estimates"].items():
            flag = "" if e["identifiable"] else f"   NOT IDENTIFIABLE: {e['why_not']}"
            lines.append(f"  {name:24s} {e['value']:.4g} [{e['ci95'][0]:.4g}, {e['ci95'][1]:.4g}] {e['unit']}{flag}")
    if "delta_bic_rigid_minus_compliant" in r:
        lines.append(f"BIC(rigid) - BIC(compliant) = {r['delta_bic_rigid_minus_compliant']:.1f}: "
                     f"model order {r['chosen_model']}")
    return "\n".join(lines)


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("bag", help="MCAP bag of an excitation run (config/scenarios/identify.yaml)")
    ap.add_argument("--window", type=int, default=20, metavar="N", help="samples per shooting window, >= 5 (default 20)")
    ap.add_argument("--skip", type=float, default=2.0, metavar="S", help="seconds left out at the start (default 2)")
    ap.add_argument("--order", choices=tuple(ORDERS), default="both",
                    help="model order(s) fitted: rigid, compliant (link-2 compliance) or both (BIC chooses)")
    ap.add_argument("--max-nfev", type=int, default=60, metavar="N", help="evaluations per fit, >= 1 (default 60)")
    ap.add_argument("--out", metavar="FILE", help="write the JSON result to FILE")
    flags.add_json(ap)
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    if args.window < 5:
        raise UsageError(f"--window {args.window}: must be >= 5")
    if args.max_nfev < 1:
        raise UsageError(f"--max-nfev {args.max_nfev}: must be >= 1")
    if not args.skip >= 0:
        raise UsageError(f"--skip {args.skip:g}: must be >= 0 s")
    r = run(bag=args.bag, window=args.window, skip_s=args.skip, order=args.order, max_nfev=args.max_nfev)
    flags.emit(r, args, format_text)
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
