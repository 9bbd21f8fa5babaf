"""``obm robustness``: robustness report of the H∞ designs (spec §7.2, §7.6).

    obm robustness [--json] [--plot DIR] [--designs DIR] [--only K11,K22] [--mu] [--muc] [--sdc]

Reports the inertia-uncertainty model (ΔI1, ΔI2, ε1, ε2, ranges of ΔI_ij over widths
0–10 mm and q2 ∈ [0°, 180°]) and, for each design file, the peak gains of S, SP, Ta, T
per joint (exact H∞ norms, slycot ab13dd).  ``--plot DIR`` writes Bode plots of the
controllers (continuous and discrete) and of S, SP, Ta, T as PNG.

μ-synthesis analyses (docs/mu.md; functions: mu_report, muc_report, sdc_report):

* ``--mu``: peak μ bracket [lower, upper] for robust performance with the 1b structure
  (F_l(Paug1b, K), Δ = blockdiag(δ1 I2, δ2 I2, Δ_P)) of every design found (K11…K23, K1b1…K2b3,
  K1b1red…K2b3red), and μ(ω) plots with ``--plot``;
* ``--muc``: constant-scaling μc [4.90]–[4.94]: the exact norm (ab13dd) of the loop with the best
  constant scaling found (fast optimiser, two starts, and the LMI's scaling), certified by the scaled
  bounded-real-lemma LMI (``*`` = certified: feasible above, infeasible 0.5 % below), for the twelve
  controllers K1j, K2j, K1bjred, K2bjred: (a) robust_stability, (b) rp_no_wn, (c) rp_wn;
* ``--sdc``: [4.95]–[4.105] max Re λ(A(x)) and Theorem 4.5's q̄2 per payload width 0…10 mm.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import control
import numpy as np

from obm_msgs_py.errors import UsageError
from obm_control.design import sensitivity
from obm_control.design.designfile import DesignFileError, load_design
from obm_control.design.inertia import inertia_uncertainty
from obm_control.design.synthesis import CONTROLLER_NAMES
from obm_control.laws.hinf import HINF_NAMES
from obm_plant.params import load_rig_params
from obm_plant.paths import config_dir

from ..cli.args import run_main
from . import flags

PROG = "obm robustness"


def load_controllers(directory: Path, names) -> dict:
    out = {}
    for name in names:
        try:
            out[name] = load_design(directory / f"{name}.json")
        except DesignFileError as exc:
            raise UsageError(str(exc)) from None
    return out


def sensitivity_report(designs: dict, params) -> dict:
    """The inertia-uncertainty model [4.42]–[4.50] and the per-joint peak gains of S, SP, Ta, T of each design."""
    unc = inertia_uncertainty(params)
    res = unc.as_dict()
    res["sensitivity"], res["sensitivity_w_peak"] = {}, {}
    for name, d in designs.items():
        K = control.ss(d.Ac, d.Bc, d.Cc, d.Dc)
        pj = sensitivity.peak_gains_per_joint(K)
        res["sensitivity"][name] = {j: {k: v["peak"] for k, v in fs.items()} for j, fs in pj.items()}
        res["sensitivity_w_peak"][name] = {j: {k: v["w_peak"] for k, v in fs.items()} for j, fs in pj.items()}
    return res


#: the twelve controllers of the μc and SDC analyses (spec §7.6)
TWELVE = CONTROLLER_NAMES + tuple(f"K{c}b{j}red" for c in "12" for j in "123")


def _model(d) -> str:
    return d.data.get("oscillation_model") or {"1": "single", "2": "double", "3": "bretschneider"}[d.name[-1]]


def mu_report(designs: dict, params) -> dict:
    """{name: {"mu_upper", "mu_lower", "w_peak", "w", "upper", "lower"}}: robust performance μ with the
    1b structure for every loaded design (SISO designs as diag(K, K))."""
    from obm_control.design import dk, muc
    from obm_control.design.inertia import vertex_matrices
    dI1, dI2 = vertex_matrices(params)
    out = {}
    for name, d in designs.items():
        G, st = muc.loop_for("rp_no_wn", muc.as_mimo(d), dI1, dI2, _model(d), d.F)
        r = dk.MU.mu_curve(G, st, dk.analysis_grid(G))
        out[name] = {"mu_upper": r["peak_upper"], "mu_lower": r["peak_lower"], "w_peak": r["w_peak"],
                     "w": r["w"].tolist(), "upper": r["upper"].tolist(), "lower": r["lower"].tolist()}
    return out


def muc_report(designs: dict, params) -> dict:
    """{"robust_stability": {name: μc}, "rp_no_wn": {…}, "rp_wn": {…}, "details": {…}} (LMI value;
    details hold the ab13dd check, the fast estimate, the scaling and the LMI status)."""
    from obm_control.design import muc
    from obm_control.design.inertia import vertex_matrices
    dI1, dI2 = vertex_matrices(params)
    res = muc.muc_all({n: (muc.as_mimo(d), _model(d)) for n, d in designs.items()}, dI1, dI2)
    return {**{a: {n: v["muc"] for n, v in r.items()} for a, r in res.items()}, "details": res}


def sdc_report(designs: dict, params) -> dict:
    """{name: {"max_re_lambda": [11], "q2_bar": [11]}} plus "grid" (ranges, ξ range) [4.95]–[4.105]."""
    from obm_control.design import muc, sdc
    Ks = {}
    for n, d in designs.items():
        K = muc.as_mimo(d)
        Ks[n] = (K.A, K.B, K.C, K.D)
    return {**sdc.sdc_report(Ks, params), "grid": sdc.grid_description()}


def plot_mu(mu: dict, directory: Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    directory.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(9, 5))
    for name, r in mu.items():
        line, = ax.loglog(r["w"], r["upper"], label=f"{name} ({r['mu_lower']:.3g}–{r['mu_upper']:.3g})", lw=1)
        ax.loglog(r["w"], r["lower"], ":", color=line.get_color(), lw=0.8)
    ax.set_xlabel("ω [rad/s]")
    ax.set_ylabel("μ (robust performance, 1b structure)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=6, ncol=2)
    ax.set_title("μ(ω): upper bound (solid), lower bound (dotted)")
    path = directory / "mu_robust_performance.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


def plot_bode(designs: dict, directory: Path) -> list[Path]:
    """Bode plots of the controllers (continuous, discrete) and of S, SP, Ta, T; the PNG paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    directory.mkdir(parents=True, exist_ok=True)
    files = []
    w = np.logspace(-2, np.log10(np.pi / 0.01), 800)
    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(8, 7))
    for name, d in designs.items():
        K = control.ss(d.Ac, d.Bc, d.Cc, d.Dc)
        Kd = control.ss(d.Ad, d.Bd, d.Cd, d.Dd, d.Ts)
        wd = w[w < np.pi / d.Ts]
        kc = np.asarray(K(1j * w)).ravel()
        kz = np.asarray(Kd(np.exp(1j * wd * d.Ts))).ravel()
        line, = ax_m.semilogx(w, 20 * np.log10(np.abs(kc)), label=f"{name} (continuous)")
        ax_m.semilogx(wd, 20 * np.log10(np.abs(kz)), "--", color=line.get_color(), lw=0.8)
        ax_p.semilogx(w, np.degrees(np.unwrap(np.angle(kc))), color=line.get_color())
        ax_p.semilogx(wd, np.degrees(np.unwrap(np.angle(kz))), "--", color=line.get_color(), lw=0.8)
    ax_m.set_ylabel("|K| [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("ω [rad/s]  (dashed: discrete, up to the Nyquist frequency)")
    ax_m.legend(fontsize=7)
    ax_m.grid(True, which="both", lw=0.3)
    ax_p.grid(True, which="both", lw=0.3)
    fig.suptitle("H∞ controllers K11…K23 (per joint, ū = K e)")
    files.append(directory / "hinf_controllers_bode.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    w = np.logspace(-2, 3, 800)
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    for name, d in designs.items():
        fr = sensitivity.frequency_responses(control.ss(d.Ac, d.Bc, d.Cc, d.Dc), w)
        for ax, key in zip(axes.ravel(), sensitivity.NAMES):
            ax.semilogx(w, 20 * np.log10(np.abs(fr[key])), label=name)
    for ax, key in zip(axes.ravel(), sensitivity.NAMES):
        ax.set_title(key)
        ax.set_ylabel("gain [dB]")
        ax.grid(True, which="both", lw=0.3)
    for ax in axes[1]:
        ax.set_xlabel("ω [rad/s]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("S = (1+PK)⁻¹, SP, Ta = K S, T = P K S (per joint, nominal)")
    fig.tight_layout()
    files.append(directory / "hinf_sensitivities_bode.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return files


def run(*, only: str | None = None, designs=None, mu: bool = False, muc: bool = False, sdc: bool = False,
        plot=None) -> dict:
    """The report of the design files in ``designs`` (default config/controllers/) named by ``only``:
    the inertia model and the sensitivity peaks, plus the μ, μc and SDC analyses asked for."""
    robust = mu or muc or sdc
    default = (TWELVE + tuple(f"K{c}b{j}" for c in "12" for j in "123")) if robust else CONTROLLER_NAMES
    names = flags.parse_names(only, HINF_NAMES, default)
    directory = Path(designs) if designs else config_dir() / "controllers"
    if robust and not only:                     # designs not generated yet are skipped
        names = [n for n in names if (directory / f"{n}.json").is_file()]
    loaded = load_controllers(directory, names)
    params = load_rig_params()
    siso = {n: d for n, d in loaded.items() if not d.mimo}
    res = sensitivity_report(siso, params)
    if mu:
        res["mu"] = mu_report(loaded, params)
    twelve = {n: d for n, d in loaded.items() if n in TWELVE}
    if muc:
        res["muc"] = muc_report(twelve, params)
    if sdc:
        res["sdc"] = sdc_report(twelve, params)
    if plot:
        res["plots"] = [str(p) for p in plot_bode(siso, Path(plot))]
        if mu:
            res["plots"] += [str(p) for p in plot_mu(res["mu"], Path(plot))]
    return res


def format_text(res: dict) -> str:
    np.set_printoptions(precision=5, suppress=False)
    lines = ["Inertia uncertainty (widths 0–10 mm, q2 ∈ [0°, 180°]), ΔI ≈ ν3 (ν1 ΔI1 + ν2 ΔI2) [4.42]",
             f"  ΔI1 (10 mm, q2 = 0°)   = {np.array(res['dI1']).tolist()}",
             f"  ΔI2 (10 mm, q2 = 180°) = {np.array(res['dI2']).tolist()}",
             f"  ε1 = {res['eps1']:.4g}   ε2 = {res['eps2']:.4g}   [4.49]–[4.50]"]
    for k, (lo, hi) in res["dI_range"].items():
        lines.append(f"  {k}: [{lo:+.5f}, {hi:+.5f}]")
    lines += ["", "Peak gains (H∞ norm) per joint [S, SP, Ta, T]; joints identical under [4.32]",
              f"  {'':4s} {'joint':6s} {'S':>8s} {'SP':>10s} {'Ta':>10s} {'T':>8s}"]
    for name, joints in res["sensitivity"].items():
        for j, v in joints.items():
            lines.append(f"  {name:4s} {j[-1]:6s} {v['S']:8.4f} {v['SP']:10.4g} {v['Ta']:10.4g} {v['T']:8.4f}")
    if "mu" in res:
        lines += ["", "Robust performance μ (1b structure): peak bracket [lower, upper] at ω"]
        for n, r in res["mu"].items():
            lines.append(f"  {n:8s} [{r['mu_lower']:.4f}, {r['mu_upper']:.4f}] at {r['w_peak']:.3f} rad/s")
    if "muc" in res:
        lines += ["", "Constant-scaling μc (exact norm of the best constant scaling; * = LMI-certified to 0.5 %)",
                  f"  {'':8s} {'(a) RS':>16s} {'(b) RP no Wn':>18s} {'(c) RP with Wn':>18s}"]
        det = res["muc"]["details"]
        for n in det["robust_stability"]:
            cells = [f"{det[a][n]['muc']:.4g}" + ("*" if det[a][n].get("certified") else " ") for a in
                     ("robust_stability", "rp_no_wn", "rp_wn")]
            lines.append(f"  {n:8s} {cells[0]:>16s} {cells[1]:>18s} {cells[2]:>18s}")
    if "sdc" in res:
        lines += ["", "SDC [4.95]-[4.105] per width 0..10 mm: max Re λ(A(x)); q̄2 [deg] (Theorem 4.5)"]
        for n, r in res["sdc"].items():
            if n == "grid":
                continue
            lines.append(f"  {n:8s} maxRe {' '.join(f'{v:6.2f}' for v in r['max_re_lambda'])}")
            lines.append(f"  {'':8s} q2bar "
                         f"{' '.join('  none' if v is None else f'{np.degrees(v):6.1f}' for v in r['q2_bar'])}")
    lines += [f"figure {p}" for p in res.get("plots", [])]
    return "\n".join(lines)


def parser():
    ap = flags.parser_for(PROG, __doc__)
    flags.add_json(ap)
    flags.add_plot(ap, "write Bode plots (PNG) to DIR")
    ap.add_argument("--designs", type=Path, default=None, help="design directory (default config/controllers/)")
    ap.add_argument("--only", help="comma-separated controller names (default K11..K23; with --mu/--muc/--sdc "
                                   "the twelve K1j, K2j, K1bjred, K2bjred, and for --mu also K1bj, K2bj)")
    ap.add_argument("--mu", action="store_true", help="peak mu bracket (robust performance, 1b structure)")
    ap.add_argument("--muc", action="store_true", help="constant-scaling mu_c [4.90]-[4.94], analyses (a)(b)(c)")
    ap.add_argument("--sdc", action="store_true", help="SDC analysis [4.95]-[4.105] per payload width")
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    res = run(only=args.only, designs=args.designs, mu=args.mu, muc=args.muc, sdc=args.sdc, plot=args.plot)
    print(json.dumps(res, indent=1) if args.json else format_text(res))
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
