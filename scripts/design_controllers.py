#!/usr/bin/env python3
"""Regenerate the γ-iteration H∞ controllers K11…K23 (spec §7.1–§7.5) as design files.

    scripts/design_controllers.py [--only K11,K22] [--out DIR] [--json] [--margin 0.1]
    scripts/design_controllers.py --only K1b2,K2b2 [--out DIR] [--json] [--max-iter 6]
    scripts/design_controllers.py --search-F [--F1 20:90:1] [--F2 20:90:1] [--json]

Writes DIR/<name>.json (default config/controllers/) with the continuous and discrete state
space, Ts, discretisation, weights, γ, order, poles, zeros and the creation parameters.
``--json`` prints per controller: name, gamma, order, poles, zeros (continuous, [re, im]).

μ-synthesis names K1b1…K2b3 (spec §7.5, obm_control.design.dk) run the D–K iteration with a
progress line per iteration on stderr, then the balanced truncation K<name>red; both files are
written.  Their JSON entries add mu_iterations, mu_upper, mu_lower, order_full, order, wall_s (the
reduced entry: its own loop's μ bracket and order, plus hankel_singular_values, apriori_bound).
A design that fails is reported by name with the reason, writes no file, and the others continue
(exit status 1 at the end).

``--search-F`` reruns the monograph's direct search for the linear state feedback F [4.62]:
for every (F1, F2) of the grid, design K22 with that F and fly it on attitude-global, double
frequency; report the F minimising the steady-state error norm ‖e_s‖_F (no files written).
The full grid 20…90 × 20…90 is 5041 design+simulation pairs (≈ 5 min on one core).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from obm_control.design.designfile import write_design
from obm_control.design.dk import MU_NAMES
from obm_control.design.synthesis import (CONTROLLER_NAMES, DEFAULT_MARGIN, DEFAULT_TS, design_checks,
                                          design_siso)
from obm_plant.paths import config_dir


def parse_names(text: str | None) -> list[str]:
    if not text:
        return list(CONTROLLER_NAMES)
    names = [n.strip() for n in text.replace(" ", ",").split(",") if n.strip()]
    allowed = CONTROLLER_NAMES + MU_NAMES
    bad = [n for n in names if n not in allowed]
    if bad:
        raise SystemExit(f"--only: unknown controller(s) {', '.join(bad)}; allowed: {', '.join(allowed)}")
    return names


def generate_mu(names, out: Path, max_iter: int = 6, Ts: float = DEFAULT_TS) -> tuple[list[dict], list[str]]:
    """D–K design + balanced truncation of each μ-synthesis name; (summaries, failures)."""
    from obm_control.design import dk
    summary, failed = [], []
    for name in names:
        try:
            d = dk.dk_iteration(name, max_iter=max_iter, Ts=Ts)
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


def generate(names, out: Path, margin: float = DEFAULT_MARGIN, Ts: float = DEFAULT_TS) -> list[dict]:
    """Design and write each controller; return the per-controller summaries."""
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


def parse_range(text: str) -> list[float]:
    """'20:90:5' → [20, 25, …, 90] (inclusive)."""
    try:
        lo, hi, *step = (float(x) for x in text.split(":"))
    except ValueError:
        raise SystemExit(f"range {text!r} must be LO:HI[:STEP]") from None
    step = step[0] if step else 1.0
    if step <= 0 or hi < lo:
        raise SystemExit(f"range {text!r}: need LO <= HI and STEP > 0")
    return [float(x) for x in np.arange(lo, hi + 0.5 * step, step)]


def search_F(F1_values, F2_values, name: str = "K22", scenario: str = "attitude_global_double",
             margin: float = DEFAULT_MARGIN) -> dict:
    """Direct search over F (spec §7.1): minimise ‖e_s‖_F = RMSE·sqrt(802) of the scenario."""
    from obm_control.design.designfile import design_from_dict, design_to_dict
    from obm_control.laws.hinf import HinfLaw
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    from obm_plant.params import load_rig_params

    sc = load_scenario(scenario, controller=name)
    params = load_rig_params()
    cost = np.full((len(F1_values), len(F2_values)), np.nan)
    failed: list[dict] = []
    for i, F1 in enumerate(F1_values):
        for j, F2 in enumerate(F2_values):
            try:
                d = design_siso(name, margin=margin, Ts=sc.Ts, F=(F1, F2))
            except (RuntimeError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:   # slycot, unstable
                failed.append({"F": [F1, F2], "reason": f"{type(exc).__name__}: {exc}"})     # no controller here
                continue
            law = HinfLaw(design_from_dict(design_to_dict(d)), params, local=(sc.problem == "attitude_local"))
            cost[i, j] = simulate(scenario=sc, law=law).metrics["rmse"] * np.sqrt(802)
    if failed:
        print(f"note: no admissible controller for {len(failed)} of {cost.size} F values "
              f"(first: F = {failed[0]['F']}, {failed[0]['reason']})", file=sys.stderr)
    if np.all(np.isnan(cost)):
        raise SystemExit(f"no admissible controller anywhere on the F grid ({failed[0]['reason']})")
    i, j = np.unravel_index(np.nanargmin(cost), cost.shape)
    return {"controller": name, "scenario": scenario, "F_best": [F1_values[i], F2_values[j]], "no_controller": failed,
            "cost_best": float(cost[i, j]), "cost_unit": "deg (Frobenius norm of the 802 steady-state errors)",
            "F1": list(F1_values), "F2": list(F2_values), "cost": cost.tolist()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", help="comma-separated controller names (default: all of K11..K23)")
    ap.add_argument("--out", type=Path, default=None, help="output directory (default config/controllers/)")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    ap.add_argument("--margin", type=float, default=DEFAULT_MARGIN,
                    help=f"suboptimality margin: gamma = (1 + margin) gamma_opt (default {DEFAULT_MARGIN})")
    ap.add_argument("--max-iter", type=int, default=6, help="maximum D-K iterations (K1b1..K2b3; default 6)")
    ap.add_argument("--search-F", action="store_true", help="rerun the direct search for F = [F1, F2] [4.62]")
    ap.add_argument("--F1", default="20:90:1", help="F1 grid LO:HI[:STEP] for --search-F (default 20:90:1)")
    ap.add_argument("--F2", default="20:90:1", help="F2 grid LO:HI[:STEP] for --search-F (default 20:90:1)")
    args = ap.parse_args(argv)
    if not args.margin > 0.0:
        raise SystemExit("--margin must be > 0")
    if args.search_F:
        res = search_F(parse_range(args.F1), parse_range(args.F2), margin=args.margin)
        if args.json:
            print(json.dumps(res))
        else:
            print(f"best F = {res['F_best']}  (||e_s||_F = {res['cost_best']:.4f} deg; "
                  f"{res['controller']} on {res['scenario']})")
        return 0
    out = args.out or config_dir() / "controllers"
    if args.max_iter < 1:
        raise SystemExit("--max-iter must be >= 1")
    names = parse_names(args.only)
    summary = generate([n for n in names if n in CONTROLLER_NAMES], out, margin=args.margin)
    mu_summary, failed = generate_mu([n for n in names if n in MU_NAMES], out, max_iter=args.max_iter)
    mu_keys = ("mu_iterations", "mu_upper", "mu_lower", "order_full", "wall_s", "hankel_singular_values",
               "apriori_bound", "hinf_error")
    if args.json:
        print(json.dumps([{k: s[k] for k in ("name", "gamma", "order", "poles", "zeros")} for s in summary]
                         + [{k: s[k] for k in ("name", "gamma", "order", "poles", "zeros") + mu_keys if k in s}
                            for s in mu_summary], indent=1))
    else:
        for s in summary:
            print(f"{s['name']}: gamma = {s['gamma']:.6g} (gamma_opt {s['gamma_opt']:.6g}, bound "
                  f"{s['gamma_bound']:.6g}), order {s['order']}, {s['design_wall_s'] * 1e3:.0f} ms "
                  f"-> {out / (s['name'] + '.json')}")
        for s in mu_summary:
            print(f"{s['name']}: mu in [{s['mu_lower']:.4f}, {s['mu_upper']:.4f}], order {s['order']} "
                  f"(full {s['order_full']}), mu per iteration {[round(m, 4) for m in s['mu_iterations']]}, "
                  f"{s['wall_s']:.1f} s -> {out / (s['name'] + '.json')}")
    for msg in failed:
        print(f"FAILED {msg}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
