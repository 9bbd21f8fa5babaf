"""``obm smc stability``: stability of the SMC-RSSI sliding surface: Lemma 6.1's definiteness test and Theorems 6.1–6.2.

    obm smc stability [--set NAME] [--sampling-period TS] [--json] [--plot DIR]

NAME: nominal (default), robust, example, or an obm-smc-parameters YAML file. Prints per joint the
bands of |e| where V = xᵀ(S_e⁻¹)ᵀS_e⁻¹x fails to be a Lyapunov function (fail_bands, rad and deg), the
invariant set of V's level sets (Theorem 6.1) and the energy-function check (Theorem 6.2)
(:mod:`obm_control.smc_stability`; docs/smc.md). ``--sampling-period TS`` also carries the analysis to the
discrete-time law SMC-RSSI-implicit at TS (key ``discrete``: frozen-gain contraction bands of V, the one-sample
change of W, the sliding eigenvalues at e = 0, the spectral radius of the linearised loop; docs/smc.md [D12]–[D14]).
"""
from __future__ import annotations

import sys

from ..cli.args import run_main
from . import flags

PROG = "obm smc stability"


def run(*, parameter_set: str = "nominal", plot=None, sampling_period: float | None = None) -> dict:
    """:func:`obm_control.smc_stability.analyse` of the parameter set, with the figure paths (``plot``) and,
    with ``sampling_period``, :func:`~obm_control.smc_stability.analyse_discrete` as ``discrete``."""
    from obm_control.laws.smc import load_parameter_set
    from obm_control.smc_stability import analyse, analyse_discrete, plot_stability
    params = load_parameter_set(parameter_set)
    res = analyse(params)
    if sampling_period is not None:
        if not (0.0 < sampling_period <= 1.0):
            from obm_msgs_py.errors import UsageError
            raise UsageError(f"--sampling-period {sampling_period!r}: must be in (0, 1] s")
        res["discrete"] = analyse_discrete(params, sampling_period)
    if plot:
        res["plots"] = plot_stability(params, res, plot)
    return res


def format_text(res: dict) -> str:
    lines = [f"SMC-RSSI parameter set {res['set']}: Lemma 6.1 over e in [0, pi] (grid 20001 + root refinement)"]
    for j, r in enumerate(res["joints"]):
        bands = ", ".join(f"[{lo:.6f}, {hi:.6f}] rad ([{dlo:.3f}, {dhi:.3f}] deg)"
                          for (lo, hi), (dlo, dhi) in zip(r["fail_bands"], r["fail_bands_deg"])) or "none"
        lines.append(f"joint {j + 1}: a(pi) = {r['a0']:.4g}, b(pi) = {r['b0']:.4g}, alpha = {r['alpha']:.4g}, "
                     f"beta = {r['beta']:.4g} ({r['eigenvalues']})")
        lines.append(f"  V fails (lambda_max(P_e'+P_e) >= 0) for |e| in: {bands}")
        inv = r["v_invariant_set"]
        if inv["level"] is None:
            lines.append(f"  Theorem 6.1: {inv['reason']}")
        else:
            lines.append(f"  Theorem 6.1: {{V <= {inv['level']:.4g}}} is invariant (|e| <= {inv['e_bound']:.4g} rad, "
                         f"|int e| <= {inv['z_bound']:.4g} rad s)")
        en = r["energy"]
        lines.append(f"  Theorem 6.2 (energy W = z^2/2 + int_0^e s/b(s) ds): max dW/dt on the grid "
                     f"{en['wdot_max']:.3g} (<= 0; finite-difference check {en['wdot_fd_max_abs_error']:.1e}); start "
                     f"(0, pi) has W = {en['level']:.4g}: |int e| <= {en['z_bound']:.4g} rad s")
        lines.append(f"  surface trajectory from e = pi: W monotone {en['trajectory_W_monotone']}, V rises by up to "
                     f"{en['trajectory_V_max_increase']:.3g}, |x(20 s)| = {en['trajectory_final_norm']:.2e}")
    d = res.get("discrete")
    if d:
        lines.append(f"discrete-time law (SMC-RSSI-implicit) at Ts = {d['Ts']:g} s; linearised loop spectral radius "
                     + ", ".join(f"{k} {v:.4f}" for k, v in d["loop_spectral_radius"].items()))
        for j, r in enumerate(d["joints"]):
            bands = ", ".join(f"[{lo:.4f}, {hi:.4f}] rad" for lo, hi in r["fail_bands"]) or "none"
            en = r["energy"]
            lines.append(f"joint {j + 1}: V does not contract over one sample (frozen gains) for |e| in {bands}; "
                         f"sliding eigenvalues at e = 0: {', '.join(f'{abs(v):.4f}' for v in r['sliding_eigenvalues_at_0'])}")
            lines.append(f"  W over one sample: max dW {en['dW_max']:.3g} (in the start's level set "
                         f"{en['dW_max_in_start_level']:.3g}; invariant {en['start_level_invariant']}); trajectory from "
                         f"(0, pi): W monotone {en['trajectory_W_monotone']}, |x| -> {en['trajectory_final_norm']:.1e}")
    lines += [f"figure  {p}" for p in res.get("plots", [])]
    return "\n".join(lines)


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("--set", default="nominal", metavar="NAME", help="nominal | robust | example | parameter file")
    ap.add_argument("--sampling-period", type=float, default=None, metavar="TS",
                    help="also analyse the discrete-time law SMC-RSSI-implicit at this sampling period [s]")
    flags.add_json(ap)
    flags.add_plot(ap)
    return ap


def _main(argv) -> int:
    from obm_msgs_py.jsonable import dumps
    args = parser().parse_args(argv)
    res = run(parameter_set=args.set, plot=args.plot, sampling_period=args.sampling_period)
    print(dumps(res) if args.json else format_text(res))
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
