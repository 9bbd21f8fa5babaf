"""``obm sensitivity``: sensitivity of the quantised closed loop: ensemble spread against perturbation size, encoder resolution and sampling period, and the divergence of nearby runs.

    obm sensitivity [--scenario NAME] [--controller K22,PID] [--n 16] [--json]

The study is :func:`obm_control.chaos.run` (definitions there and in docs/findings.md).
"""
from __future__ import annotations

import sys

from obm_msgs_py.errors import UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm sensitivity"


def run(*, scenario: str = "attitude_global_double", controllers=("K22", "PID"), n: int = 16) -> dict:
    """:func:`obm_control.chaos.run` for ``controllers`` with ``n`` ensemble members per point."""
    from obm_control.chaos import run as chaos_run
    if n < 1:
        raise UsageError(f"--n {n}: must be >= 1")
    for c in controllers:
        flags.check_controller(c)
    return chaos_run(scenario=scenario, controllers=tuple(controllers), n=n)


def format_text(res: dict) -> str:
    lines = []
    for c, r in res["controllers"].items():
        lines.append(f"{c} on {res['scenario']}, N = {res['n']}")
        for x in r["by_size"]:
            lines.append(f"  q0 ±{x['q0_rad']:.0e} rad    ē median {x['rmse_median']:.4f} [{x['rmse_p05']:.4f}–"
                         f"{x['rmse_p95']:.4f}]  spread {100 * x['spread']:.1f} %")
        for x in r["by_resolution"]:
            lines.append(f"  encoder {x['encoder_resolution_deg']:g} deg  ē median {x['rmse_median']:.5f} "
                         f"[{x['rmse_p05']:.5f}–{x['rmse_p95']:.5f}]  spread {100 * x['spread']:.2f} %")
        for x in r["by_period"]:
            lines.append(f"  Ts {x['Ts']:g} s         ē median {x['rmse_median']:.4f} [{x['rmse_p05']:.4f}–"
                         f"{x['rmse_p95']:.4f}]  spread {100 * x['spread']:.1f} %")
        for x in r["divergence"]:
            ff = "none" if x["first_flip_s"] is None else f"{x['first_flip_s']:.2f} s"
            g = "—" if x["growth_before_flip_1_s"] is None else f"{x['growth_before_flip_1_s']:.1f}"
            lines.append(f"  δ0 {x['delta0_rad']:.0e} rad: first encoder flip {ff}, growth before it {g} 1/s, "
                         f"final |Δq| {x['final_separation_rad']:.2e} rad, λ(20 s) = {x['lyapunov_1_s']:.2f} 1/s")
    return "\n".join(lines)


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("--scenario", default="attitude_global_double",
                    help="scenario YAML path or name (default attitude_global_double)")
    flags.add_controller(ap, "K22,PID", "comma-separated laws (default K22,PID)")
    ap.add_argument("--n", type=int, default=16, help="ensemble members per point (default 16)")
    flags.add_json(ap)
    return ap


def _main(argv) -> int:
    from obm_msgs_py.jsonable import dumps
    args = parser().parse_args(argv)
    res = run(scenario=args.scenario, controllers=tuple(args.controller.split(",")), n=args.n)
    print(dumps(res) if args.json else format_text(res))
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
