#!/usr/bin/env python3
"""Robustness report of the H∞ designs (spec §7.2, §7.6; issue 3 scope).

    scripts/robustness_report.py [--json] [--plot DIR] [--designs DIR] [--only K11,K22]

Reports the inertia-uncertainty model (ΔI1, ΔI2, ε1, ε2, ranges of ΔI_ij over widths
0–10 mm and q2 ∈ [0°, 180°]) and, for each design file, the peak gains of S, SP, Ta, T
per joint (exact H∞ norms, slycot ab13dd).  ``--plot DIR`` writes Bode plots of the
controllers (continuous and discrete) and of S, SP, Ta, T as PNG.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import control
import numpy as np

from obm_control.cli import CliError, run_main
from obm_control.design import sensitivity
from obm_control.design.designfile import DesignFileError, load_design
from obm_control.design.inertia import inertia_uncertainty
from obm_control.design.synthesis import CONTROLLER_NAMES
from obm_plant.params import load_rig_params
from obm_plant.paths import config_dir


def load_controllers(directory: Path, names) -> dict:
    out = {}
    for name in names:
        try:
            out[name] = load_design(directory / f"{name}.json")
        except DesignFileError as exc:
            raise CliError(str(exc)) from None
    return out


def report(designs: dict, params) -> dict:
    unc = inertia_uncertainty(params)
    res = unc.as_dict()
    res["sensitivity"], res["sensitivity_w_peak"] = {}, {}
    for name, d in designs.items():
        K = control.ss(d.Ac, d.Bc, d.Cc, d.Dc)
        pj = sensitivity.peak_gains_per_joint(K)
        res["sensitivity"][name] = {j: {k: v["peak"] for k, v in fs.items()} for j, fs in pj.items()}
        res["sensitivity_w_peak"][name] = {j: {k: v["w_peak"] for k, v in fs.items()} for j, fs in pj.items()}
    return res


def plot(designs: dict, directory: Path) -> list[Path]:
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--plot", type=Path, metavar="DIR", help="write Bode plots (PNG) to DIR")
    ap.add_argument("--designs", type=Path, default=None, help="design directory (default config/controllers/)")
    ap.add_argument("--only", help="comma-separated controller names (default K11..K23)")
    args = ap.parse_args(argv)
    names = [n.strip() for n in args.only.split(",")] if args.only else list(CONTROLLER_NAMES)
    bad = [n for n in names if n not in CONTROLLER_NAMES]
    if bad:
        raise CliError(f"--only: unknown controller(s) {', '.join(bad)}; allowed: {', '.join(CONTROLLER_NAMES)}")
    designs = load_controllers(args.designs or config_dir() / "controllers", names)
    res = report(designs, load_rig_params())
    if args.plot:
        res["plots"] = [str(p) for p in plot(designs, args.plot)]
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    np.set_printoptions(precision=5, suppress=False)
    print("Inertia uncertainty (widths 0–10 mm, q2 ∈ [0°, 180°]), ΔI ≈ ν3 (ν1 ΔI1 + ν2 ΔI2) [4.42]")
    print(f"  ΔI1 (10 mm, q2 = 0°)   = {np.array(res['dI1']).tolist()}")
    print(f"  ΔI2 (10 mm, q2 = 180°) = {np.array(res['dI2']).tolist()}")
    print(f"  ε1 = {res['eps1']:.4g}   ε2 = {res['eps2']:.4g}   [4.49]–[4.50]")
    for k, (lo, hi) in res["dI_range"].items():
        print(f"  {k}: [{lo:+.5f}, {hi:+.5f}]")
    print("\nPeak gains (H∞ norm) per joint [S, SP, Ta, T]; joints identical under [4.32]")
    print(f"  {'':4s} {'joint':6s} {'S':>8s} {'SP':>10s} {'Ta':>10s} {'T':>8s}")
    for name, joints in res["sensitivity"].items():
        for j, v in joints.items():
            print(f"  {name:4s} {j[-1]:6s} {v['S']:8.4f} {v['SP']:10.4g} {v['Ta']:10.4g} {v['T']:8.4f}")
    for p in res.get("plots", []):
        print(f"figure {p}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
