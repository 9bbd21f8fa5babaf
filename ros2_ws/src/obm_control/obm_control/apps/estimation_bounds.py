"""``obm estimate bounds``: reference points for the base-angle estimators, what tuning or model knowledge buys.

    obm estimate bounds [--seed N] [--case A1|…|all] [--json]

On the study's data (``obm estimate``: ship roll, gyro σ = 8 °/s at Δt = 0.1 s, same seeds, RMSE over
the same samples as the proposed method) prints, per case, the whole-run RMSE [deg] of the proposed
and resonant methods and of the references of :mod:`obm_estimation.bounds`: ``fixed_resonator``
(one damped oscillator tuned offline per case on the truth; also tuned and scored on t ≥ 20 s only),
``exact_model`` (ship A only: a Kalman filter on the true ship and wave-line model), with every line
frequency 0.2 % / 0.5 % too high, and ``ship_force_oracle`` (all cases: ship oscillator driven by a
narrowband force, every parameter from the truth).
"""
from __future__ import annotations

import json
import sys

from obm_estimation.bounds import CASES, bounds_case

from ..cli.args import run_main
from . import flags

PROG = "obm estimate bounds"


def run(*, case: str = "all", seed: int = 0) -> list[dict]:
    """One :func:`obm_estimation.bounds.bounds_case` dict per case."""
    return [bounds_case(c, seed) for c in (CASES if case == "all" else (case,))]


def format_text(out: list[dict]) -> str:
    lines = ["whole-run RMSE of q̂b [deg] (same samples as the proposed method)",
             f"{'case':6}{'proposed':>10}{'resonant':>10}{'fixed res.':>12}{'(t>=20 s)':>11}{'exact model':>13}"
             f"{'w+0.2%':>8}{'w+0.5%':>8}{'ship+force':>12}   fixed (ω, ζ, s)"]
    for o in out:
        em, e2, e5 = ("-" if o.get(k) is None else f"{o[k]:.2f}"
                      for k in ("exact_model", "exact_model_w+0.2%", "exact_model_w+0.5%"))
        lines.append(f"{o['case']:6}{o['proposed']:10.2f}{o['resonant']:10.2f}{o['fixed_resonator']:12.2f}"
                     f"{o['fixed_resonator_after_20s']:11.2f}{em:>13}{e2:>8}{e5:>8}{o['ship_force_oracle']:12.2f}"
                     f"   {o['fixed_resonator_params']}")
    return "\n".join(lines)


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("--case", default="all", choices=list(CASES) + ["all"],
                    help="ship and wave case (A1..C2) or all (default all)")
    flags.add_seed(ap, help="seed of the ship phases and gyro noise, >= 0 (default 0)")
    flags.add_json(ap)
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    flags.check_common(args)
    out = run(case=args.case, seed=args.seed)
    print(json.dumps(out, indent=1) if args.json else format_text(out))
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
