#!/usr/bin/env python3
"""Stability of the SMC-RSSI sliding surface: Lemma 6.1's definiteness test and Theorems 6.1–6.2.

    scripts/smc_stability.py [--set NAME] [--json] [--plot DIR]

NAME: nominal (default), robust, example, or an obm-smc-parameters YAML file. Prints per joint the
bands of |e| where V = xᵀ(S_e⁻¹)ᵀS_e⁻¹x fails to be a Lyapunov function (fail_bands, rad and deg), the
invariant set of V's level sets (Theorem 6.1) and the energy-function check (Theorem 6.2).
See docs/smc.md.
"""
from __future__ import annotations

import argparse
import sys


def stability_main(argv=None) -> int:
    from obm_msgs_py.jsonable import dumps
    from obm_control.laws.smc import load_parameter_set
    from obm_control.smc_stability import analyse, plot_stability

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", default="nominal", metavar="NAME", help="nominal | robust | example | parameter file")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--plot", metavar="DIR", help="write PNG figures to DIR")
    args = ap.parse_args(argv)
    params = load_parameter_set(args.set)
    res = analyse(params)
    if args.plot:
        res["plots"] = plot_stability(params, res, args.plot)
    if args.json:
        print(dumps(res))
        return 0
    print(f"SMC-RSSI parameter set {res['set']}: Lemma 6.1 over e in [0, pi] (grid 20001 + root refinement)")
    for j, r in enumerate(res["joints"]):
        bands = ", ".join(f"[{lo:.6f}, {hi:.6f}] rad ([{dlo:.3f}, {dhi:.3f}] deg)"
                          for (lo, hi), (dlo, dhi) in zip(r["fail_bands"], r["fail_bands_deg"])) or "none"
        print(f"joint {j + 1}: a(pi) = {r['a0']:.4g}, b(pi) = {r['b0']:.4g}, alpha = {r['alpha']:.4g}, "
              f"beta = {r['beta']:.4g} ({r['eigenvalues']})")
        print(f"  V fails (lambda_max(P_e'+P_e) >= 0) for |e| in: {bands}")
        inv = r["v_invariant_set"]
        if inv["level"] is None:
            print(f"  Theorem 6.1: {inv['reason']}")
        else:
            print(f"  Theorem 6.1: {{V <= {inv['level']:.4g}}} is invariant (|e| <= {inv['e_bound']:.4g} rad, "
                  f"|int e| <= {inv['z_bound']:.4g} rad s)")
        en = r["energy"]
        print(f"  Theorem 6.2 (energy W = z^2/2 + int_0^e s/b(s) ds): max dW/dt on the grid {en['wdot_max']:.3g} "
              f"(<= 0; finite-difference check {en['wdot_fd_max_abs_error']:.1e}); start (0, pi) has W = "
              f"{en['level']:.4g}: |int e| <= {en['z_bound']:.4g} rad s")
        print(f"  surface trajectory from e = pi: W monotone {en['trajectory_W_monotone']}, V rises by up to "
              f"{en['trajectory_V_max_increase']:.3g}, |x(20 s)| = {en['trajectory_final_norm']:.2e}")
    for p in res.get("plots", []):
        print(f"figure  {p}")
    return 0


if __name__ == "__main__":
    from obm_control.cli.args import run_main
    sys.exit(run_main(stability_main))
