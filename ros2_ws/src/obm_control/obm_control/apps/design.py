"""``obm design``: regenerate the γ-iteration H∞ controllers K11…K23 (spec §7.1–§7.5) as design files.

    obm design [--only K11,K22] [--out DIR] [--json] [--margin 0.1] [--Ts 0.01]
    obm design --only K1b2,K2b2 [--out DIR] [--json] [--max-iter 20] [--max-order 3]
    obm design --search-F [--F1 20:90:1] [--F2 20:90:1] [--workers N] [--json]

Writes DIR/<name>.json (default config/controllers/) with the continuous and discrete state
space, Ts, discretisation, weights, γ, order, poles, zeros and the creation parameters.
``--json`` prints per controller: name, gamma, order, poles, zeros (continuous, [re, im]).
``--Ts`` (γ-iteration designs): the sampling period the continuous controller is discretised at
(default 0.01 s, the rig's); the synthesis is continuous, so γ and the continuous controller do not
depend on it. E.g. ``--only K22 --Ts 0.001 --out DIR`` for a loop at the book's 1 ms (select the
file with ``controller.design``: ``obm controller set hinf --design DIR/K22.json``).

μ-synthesis names K1b1…K2b3 (spec §7.5, obm_control.design.dk) run the D–K iteration with a
progress line per iteration on stderr, then the balanced truncation K<name>red; both files are
written.  Their JSON entries add mu_iterations, mu_upper, mu_lower, order_full, order, wall_s (the
reduced entry: its own loop's μ bracket and order, plus hankel_singular_values, apriori_bound).
A design that fails is reported by name with the reason, writes no file, and the others continue
(exit status 1 at the end).

``--search-F`` reruns the monograph's direct search for the linear state feedback F [4.62]
(:func:`obm_control.apps.tune.search_F`, ``obm tune F`` without refinement, into a temporary store):
for every (F1, F2) of the grid, design K22 with that F and fly it on attitude-global, double
frequency; report the F minimising the steady-state error norm ‖e_s‖_F (no files written).
The full grid 20…90 × 20…90 is 5041 design+simulation pairs.
"""
from __future__ import annotations

import json
import math
import sys
import tempfile
import time
from pathlib import Path

from obm_msgs_py.errors import UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm design"


def parse_names(text: str | None) -> list[str]:
    """The controller names of ``--only`` (default: the γ-iteration designs K11..K23)."""
    from obm_control.design.dk import MU_NAMES
    from obm_control.design.synthesis import CONTROLLER_NAMES
    return flags.parse_names(text, CONTROLLER_NAMES + MU_NAMES, CONTROLLER_NAMES)


def generate_mu(names, out: Path, max_iter: int | None = None, Ts: float | None = None,
                max_order: int | None = None) -> tuple[list[dict], list[str]]:
    """D–K design + balanced truncation of each μ-synthesis name; (summaries, failures)."""
    from obm_control.design import dk
    from obm_control.design.synthesis import DEFAULT_TS
    Ts = DEFAULT_TS if Ts is None else Ts
    max_iter = dk.DEFAULT_MAX_ITER if max_iter is None else max_iter
    summary, failed = [], []
    for name in names:
        try:
            d = dk.dk_iteration(name, max_iter=max_iter, Ts=Ts, **({} if max_order is None else
                                                                  {"max_order": max_order}))
            r = dk.reduce_design(d)
        except dk.DesignError as exc:
            msg = str(exc) if str(exc).startswith(name) else f"{name}: {exc}"
            print(f"design failed: {msg}", file=sys.stderr)
            failed.append(msg)
            continue
        for x in (d, r):
            dk.write_mu_design(x, out / f"{x.name}.json")
            summary.append({"name": x.name, "gamma": x.hinf_scaled, "order": x.order,
                            "poles": [[z.real, z.imag] for z in x.poles()],
                            "zeros": [], "mu_iterations": x.mu_iterations, "mu_upper": x.mu_upper,
                            "mu_lower": x.mu_lower, "order_full": x.order_full,
                            "wall_s": d.wall_s + (r.wall_s if x is r else 0.0), "design_wall_s": x.wall_s,
                            **({"hankel_singular_values": r.reduction["hankel_singular_values"],
                                "apriori_bound": r.reduction["apriori_bound_2sum_discarded"],
                                "hinf_error": r.reduction["hinf_error"]} if x is r else {})})
    return summary, failed


def generate(names, out: Path, margin: float | None = None, Ts: float | None = None) -> list[dict]:
    """Design and write each γ-iteration controller; return the per-controller summaries."""
    from obm_control.design.designfile import write_design
    from obm_control.design.synthesis import DEFAULT_MARGIN, DEFAULT_TS, design_checks, design_siso
    margin = DEFAULT_MARGIN if margin is None else margin
    Ts = DEFAULT_TS if Ts is None else Ts
    summary = []
    for name in names:
        t0 = time.perf_counter()
        d = design_siso(name, margin=margin, Ts=Ts)
        wall = time.perf_counter() - t0
        params = {"script": "scripts/design_controllers.py", "Ts": Ts}
        write_design(d, out / f"{name}.json", parameters=params, checks=design_checks(d))
        summary.append({"name": name, "gamma": d.gamma, "gamma_opt": d.gamma_opt, "gamma_bound": d.gamma_bound,
                        "order": d.order,
                        "poles": [[z.real, z.imag] for z in d.poles()],
                        "zeros": [[z.real, z.imag] for z in d.zeros()],
                        "design_wall_s": wall})
    return summary


def search_F(F1_values, F2_values, name: str = "K22", scenario: str = "attitude_global_double",
             margin: float | None = None, workers=None) -> dict:
    """Direct search over F (spec §7.1) on the full grid, no refinement, no files kept: the result of
    :func:`obm_control.apps.tune.search_F` (``F_best``, ``cost_best`` = ‖e_s‖_F, the grid's costs)."""
    from .tune import search_F as tune_search_F
    with tempfile.TemporaryDirectory() as tmp:
        res = tune_search_F(F1=list(F1_values), F2=list(F2_values), controller=name, scenario=scenario, refine=0,
                            margin=margin, out=Path(tmp) / "F", workers=workers, progress=False)
    res.pop("out")
    if res["no_controller"]:
        f = res["no_controller"][0]
        print(f"note: no admissible controller for {len(res['no_controller'])} of "
              f"{len(res['F1']) * len(res['F2'])} F values (first: F = {f['F']}, {f['reason']})", file=sys.stderr)
    return res


def run(*, only: str | None = None, out=None, margin: float | None = None, max_iter: int | None = None,
        max_order: int | None = None, Ts: float | None = None) -> dict:
    """Design and write the controllers of ``only`` into ``out``: {"designs": summaries, "failed": [...]}.
    A μ design that fails is listed in ``failed`` and the others continue. ``Ts``: the γ-iteration
    designs' sampling period (default the rig's 0.01 s); refused for the μ designs (their D–K loop
    is run at the rig's period)."""
    from obm_control.design.dk import MU_NAMES
    from obm_control.design.synthesis import CONTROLLER_NAMES, DEFAULT_MARGIN
    from obm_plant.paths import config_dir
    margin = DEFAULT_MARGIN if margin is None else margin
    if not margin > 0.0:
        raise UsageError(f"--margin {margin:g}: must be > 0")
    if max_iter is not None and max_iter < 1:
        raise UsageError(f"--max-iter {max_iter}: must be >= 1")
    if max_order is not None and not 0 <= max_order <= 12:
        raise UsageError(f"--max-order {max_order}: must be between 0 and 12")
    names = parse_names(only)
    if Ts is not None:
        if not (math.isfinite(Ts) and 0.0 < Ts <= 0.1):
            raise UsageError(f"--Ts {Ts:g}: must be > 0 and <= 0.1 s")
        if any(n in MU_NAMES for n in names):
            raise UsageError("--Ts applies to the gamma-iteration designs K11..K23 only (pick them with --only)")
    out = Path(out) if out else config_dir() / "controllers"
    summary = generate([n for n in names if n in CONTROLLER_NAMES], out, margin=margin, Ts=Ts)
    mu_summary, failed = generate_mu([n for n in names if n in MU_NAMES], out, max_iter=max_iter,
                                     max_order=max_order)
    return {"out": str(out), "designs": summary, "mu_designs": mu_summary, "failed": failed}


MU_KEYS = ("mu_iterations", "mu_upper", "mu_lower", "order_full", "wall_s", "hankel_singular_values",
           "apriori_bound", "hinf_error")


def format_json(res: dict) -> str:
    base = ("name", "gamma", "order", "poles", "zeros")
    return json.dumps([{k: s[k] for k in base} for s in res["designs"]]
                      + [{k: s[k] for k in base + MU_KEYS if k in s} for s in res["mu_designs"]], indent=1)


def format_text(res: dict) -> str:
    out = Path(res["out"])
    lines = [f"{s['name']}: gamma = {s['gamma']:.6g} (gamma_opt {s['gamma_opt']:.6g}, bound "
             f"{s['gamma_bound']:.6g}), order {s['order']}, {s['design_wall_s'] * 1e3:.0f} ms "
             f"-> {out / (s['name'] + '.json')}" for s in res["designs"]]
    lines += [f"{s['name']}: mu in [{s['mu_lower']:.4f}, {s['mu_upper']:.4f}], order {s['order']} "
              f"(full {s['order_full']}), mu per iteration {[round(m, 4) for m in s['mu_iterations']]}, "
              f"{s['wall_s']:.1f} s -> {out / (s['name'] + '.json')}" for s in res["mu_designs"]]
    return "\n".join(lines)


def parser():
    from obm_control.design.synthesis import DEFAULT_MARGIN
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("--only", help="comma-separated controller names (default: all of K11..K23)")
    ap.add_argument("--out", type=Path, default=None, help="output directory (default config/controllers/)")
    flags.add_json(ap, "print the summary as JSON")
    ap.add_argument("--margin", type=float, default=DEFAULT_MARGIN,
                    help=f"suboptimality margin: gamma = (1 + margin) gamma_opt (default {DEFAULT_MARGIN})")
    ap.add_argument("--max-iter", type=int, default=None,
                    help="maximum D-K iterations, the start included (K1b1..K2b3; default 20: they stop when "
                         "the peak mu decreases by less than 0.5 %%)")
    ap.add_argument("--max-order", type=int, default=None,
                    help="maximum order of each fitted D-scaling entry (K1b1..K2b3; default 3; the monograph's "
                         "full orders 92-98 come from high-order fits, e.g. 8)")
    ap.add_argument("--Ts", type=float, default=None,
                    help="sampling period the gamma-iteration designs are discretised at [s] (default 0.01)")
    ap.add_argument("--search-F", action="store_true", help="rerun the direct search for F = [F1, F2] [4.62]")
    ap.add_argument("--F1", default="20:90:1", help="F1 grid LO:HI[:STEP] [1/s^2] for --search-F (default 20:90:1)")
    ap.add_argument("--F2", default="20:90:1", help="F2 grid LO:HI[:STEP] [1/s] for --search-F (default 20:90:1)")
    flags.add_workers(ap, "--search-F: worker processes (default: one per core)")
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    flags.check_common(args)
    if args.search_F:
        if not args.margin > 0.0:
            raise UsageError(f"--margin {args.margin:g}: must be > 0")
        res = search_F(flags.parse_range(args.F1, "--F1"), flags.parse_range(args.F2, "--F2"), margin=args.margin,
                       workers=args.workers)
        if args.json:
            from obm_msgs_py.jsonable import dumps
            print(dumps(res))
        else:
            print(f"best F = {res['F_best']}  (||e_s||_F = {res['cost_best']:.4f} deg; "
                  f"{res['controller']} on {res['scenario']})")
        return 0
    res = run(only=args.only, out=args.out, margin=args.margin, max_iter=args.max_iter, max_order=args.max_order,
              Ts=args.Ts)
    text = format_json(res) if args.json else format_text(res)
    if text:
        print(text)
    for msg in res["failed"]:
        print(f"FAILED {msg}", file=sys.stderr)
    return 1 if res["failed"] else 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
