"""``obm calibrate``: calibrate the lab rig profile (issue 20) against the monograph's experiment.

    obm calibrate [--n N] [--seed S] [--budget S] [--popsize P] [--final-n N] [--out FILE] [--json]

Differential evolution over the box of :data:`obm_control.lab_calibration.BOX` (link-2 compliance,
loop delay, encoder edge noise, friction scale) on ensembles of N members (median, N >= 8) of
attitude_global_double so that K22 gives 0.1842 deg +- 10 %, PID 0.2303 deg +- 15 % and PID's link 2
oscillates (docs/lab.md). Prints (or writes to FILE) the objective, box, optimum, sensitivity and
the final ensemble check.
"""
from __future__ import annotations

import sys

from obm_msgs_py.errors import UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm calibrate"


def run(*, n: int = 8, seed: int = 0, budget_s: float = 480.0, popsize: int = 5, final_n: int = 16) -> dict:
    """The calibration result (:func:`obm_control.lab_calibration.run`)."""
    from obm_control.lab_calibration import run as calibrate
    return calibrate(n=n, seed=seed, budget_s=budget_s, popsize=popsize, final_n=final_n)


def format_text(r: dict) -> str:
    lines = [f"calibration of the lab rig on {r['scenario']} ({r['evaluations']} evaluations, "
             f"{r['calibration_wall_s']:.0f} s, objective {r['objective_value']:.3g})"]
    for b in r["box"]:
        lines.append(f"  {b['name']:15s} {r['optimum'][b['name']]:.4g} {b['unit']}   box [{b['lo']:g}, {b['hi']:g}]")
    f = r["final"]
    for c in ("K22", "PID"):
        s = f[c]
        lines.append(f"  {c:4s} RMSE {s['rmse_median']:.4f} [{s['rmse_p05']:.4f}-{s['rmse_p95']:.4f}] deg "
                     f"(target {r['targets'][c]['rmse_deg']} +- {100 * r['targets'][c]['band']:.0f} %, N = {f['ensemble_n']})")
    lines.append(f"  PID link-2 oscillation: {f.get('osc_ratio_vs_ideal', float('nan')):.2f}x its ideal-rig level, "
                 f"{f.get('osc_ratio_vs_K22', float('nan')):.2f}x K22's (rms above 3 Hz)")
    return "\n".join(lines)


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("--n", type=int, default=8, metavar="N", help="ensemble members per controller, >= 8 (default 8)")
    flags.add_seed(ap, help="seed of the ensemble's draws, >= 0 (default 0)")
    ap.add_argument("--budget", type=float, default=480.0, metavar="S", help="search wall-time budget [s] (default 480)")
    ap.add_argument("--popsize", type=int, default=5, metavar="P", help="population per parameter (default 5)")
    ap.add_argument("--final-n", type=int, default=16, metavar="N", help="members of the final check (default 16)")
    ap.add_argument("--out", metavar="FILE", help="write the JSON result to FILE")
    flags.add_json(ap)
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    flags.check_common(args)
    if args.n < 8:
        raise UsageError(f"--n {args.n}: must be >= 8")
    if not args.budget > 0:
        raise UsageError(f"--budget {args.budget:g}: must be > 0 s")
    if args.popsize < 2 or args.final_n < 1:
        raise UsageError(f"--popsize {args.popsize} / --final-n {args.final_n}: must be >= 2 / >= 1")
    r = run(n=args.n, seed=args.seed, budget_s=args.budget, popsize=args.popsize, final_n=args.final_n)
    flags.emit(r, args, format_text)
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
