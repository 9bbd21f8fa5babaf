"""Fig. 5.31 in ensembles: the payload-width robustness of K22, K2b2red and PID, and why it fails.

The experiment (§5.3.2, OBM_SPEC §1.3): attitude control in global coordinates, double-frequency
base, payload widths 0, 2, 5, 8, 10 mm. On the experimental OBM K22 and K2b2red stayed flat over the
widths and PID deteriorated at small widths. :func:`fig531` measures the same cells as ensemble
medians [p05–p95] (:mod:`obm_control.ensemble`, compiled engine through
:func:`obm_control.runner.ensemble_rmse_fast`), in any of these *variants* of the rig:

* ``profile``: ``ideal`` or ``lab`` (config/rigs/lab.yaml);
* ``effects``: a ``rig.effects`` override (one lab effect off at a time: ``{"delay": False}``, or
  the I²t foldback alone: ``{"motor": {"i2t": False}}``);
* ``matched_model``: the law's nominal model [4.32] built for the payload actually carried
  (:func:`obm_plant.params.with_payload`) instead of the 5 mm nominal one. With it the virtual
  plant the H∞ controller sees [4.62] is the design plant at every width.

:func:`virtual_input_gain` is the input gain of that virtual plant with the nominal model,
(I + ΔI)⁻¹ = M(q)⁻¹ M_n(q) ([4.41], [4.74]); :func:`quantisation_noise_rms` is the linear
prediction of the error the encoder quantisation drives through the closed loop when the
quantisation error is modelled as white noise of variance res²/12 per encoder: the discrete loop
(ZOH of q̈ = X u per sample, u = −F1 y − F2 (y_k − y_{k−1})/Ts + K(−y), y = q + n) and its
stationary covariance from the discrete Lyapunov equation.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg as la

from obm_plant.params import load_rig_params, with_payload
from obm_plant.scenario import load_scenario

from .ensemble import EnsembleSpec, format_interval, member_scenarios, summarise

WIDTHS = (0.0, 2.0, 5.0, 8.0, 10.0)
CONTROLLERS = ("K22", "K2b2red", "PID")
SCENARIO = "attitude_global_double"
#: the lab effects switched off one at a time (``rig.effects`` overrides)
ABLATIONS = {"friction": {"friction": False}, "motor": {"motor": False}, "i2t": {"motor": {"i2t": False}},
             "delay": {"delay": False}, "encoder_noise": {"encoder_noise": False},
             "compliance": {"compliance": False},
             "all": {"friction": False, "motor": False, "delay": False, "encoder_noise": False,
                     "compliance": False}}


def _scenario(controller: str, width: float, profile: str, effects: dict | None):
    sc = load_scenario(SCENARIO, controller=controller, payload_width_mm=width)
    if profile == "lab":
        sc = sc.replace(rig={"profile": "lab", **({"effects": effects} if effects else {})})
    elif effects:
        raise ValueError("rig effects need the lab profile")
    return sc


def cell(*, controller: str, width: float, profile: str = "ideal", effects: dict | None = None,
         matched_model: bool = False, n: int = 16, seed: int = 0, design=None) -> dict:
    """Ensemble summary (:func:`obm_control.ensemble.summarise`) of one controller at one width;
    ``design``: fly this H∞ design (a ``ControllerDesign``) instead of the committed one."""
    from .laws import make_law
    from .laws.hinf import HinfLaw
    from .runner import ensemble_rmse_fast, simulate
    sc = _scenario(controller, width, profile, effects)
    nom = load_rig_params()
    if matched_model:
        nom = with_payload(nom, width)
    law = make_law(controller, sc, nom) if design is None else HinfLaw(design, nom, Ts=sc.Ts)
    members = member_scenarios(sc, EnsembleSpec(n=n, seed=seed))
    v = ensemble_rmse_fast(scenario=sc, members=members, nominal=nom, law=law)
    if v is None:                       # a law the compiled engine does not cover
        v = [simulate(scenario=m, nominal=nom, law=law).metrics["rmse"] for m in members]
    return summarise(v)


def fig531(*, variants: dict | None = None, controllers=CONTROLLERS, widths=WIDTHS, n: int = 16,
           seed: int = 0) -> dict:
    """Ensemble medians over the widths per variant and controller, with max/min of the medians and
    PID's (0 + 2 mm)/(8 + 10 mm) ratio.

    Parameters
    ----------
    variants : dict, optional
        name → {"profile": "ideal"|"lab", "effects": dict|None, "matched_model": bool}; default the
        two profiles.
    n, seed : int
        Ensemble size and seed (the same members in every cell).
    """
    variants = variants or {"ideal": {"profile": "ideal"}, "lab": {"profile": "lab"}}
    rows = []
    for vname, v in variants.items():
        for c in controllers:
            cells = {w: cell(controller=c, width=w, profile=v.get("profile", "ideal"), effects=v.get("effects"),
                             matched_model=bool(v.get("matched_model")), n=n, seed=seed) for w in widths}
            med = [cells[w]["rmse_median"] for w in widths]
            ok = all(m is not None for m in med)
            row = {"variant": vname, "controller": c, "cells": {f"{w:g}": cells[w] for w in widths},
                   "max_over_min": max(med) / min(med) if ok else None}
            if ok and all(w in cells for w in (0.0, 2.0, 8.0, 10.0)):
                row["small_over_large"] = ((cells[0.0]["rmse_median"] + cells[2.0]["rmse_median"])
                                           / (cells[8.0]["rmse_median"] + cells[10.0]["rmse_median"]))
            rows.append(row)
    return {"scenario": SCENARIO, "n": n, "seed": seed, "widths": list(widths), "variants": variants, "rows": rows}


def virtual_input_gain(width: float, q=(math.radians(30.0), math.radians(60.0))) -> np.ndarray:
    """(I + ΔI)⁻¹ = M(q)⁻¹ M_n(q): the input gain of the virtual plant [4.62] when the law's model
    [4.32] is the nominal (5 mm) one and the arm carries the payload of ``width`` mm ([3.3]–[3.6])."""
    from obm_plant.dynamics import mass_matrix
    nom = load_rig_params()
    return la.solve(mass_matrix(with_payload(nom, width), q), mass_matrix(nom, q))


def _controller_blocks(design):
    A, B, C, D = (np.atleast_2d(np.asarray(m, float)) for m in (design.Ad, design.Bd, design.Cd, design.Dd))
    if B.shape[1] == 2:                 # a 2×2 μ design
        return A, B, C, D
    return la.block_diag(A, A), la.block_diag(B, B), la.block_diag(C, C), la.block_diag(D, D)


def noise_loop(design, X: np.ndarray, Ts: float):
    """(A, B, C_err, (K_u, K_n)) of the linear discrete loop driven by the encoder noise n (2 inputs).

    State [q (2), q̇ (2), y_{k−1} (2), controller state]; C_err maps it to the global angle errors
    (q1, q1 + q2; the base angle is common and cancels); (K_u, K_n) give the virtual input
    u = K_u x + K_n n."""
    F1, F2 = design.F
    Ak, Bk, Ck, Dk = _controller_blocks(design)
    nk = Ak.shape[0]
    n = 6 + nk
    I2 = np.eye(2)
    Ku = np.zeros((2, n))
    Ku[:, 0:2] = -(F1 + F2 / Ts) * I2 - Dk
    Ku[:, 4:6] = F2 / Ts * I2
    Ku[:, 6:] = Ck
    Kn = -(F1 + F2 / Ts) * I2 - Dk
    A = np.zeros((n, n))
    B = np.zeros((n, 2))
    A[0:2, 0:2] = I2
    A[0:2, 2:4] = Ts * I2
    A[2:4, 2:4] = I2
    A[0:2] += 0.5 * Ts ** 2 * X @ Ku
    B[0:2] += 0.5 * Ts ** 2 * X @ Kn
    A[2:4] += Ts * X @ Ku
    B[2:4] += Ts * X @ Kn
    A[4:6, 0:2] = I2
    B[4:6] = I2
    A[6:, 6:] = Ak
    A[6:, 0:2] = -Bk
    B[6:] = -Bk
    Ce = np.zeros((2, n))
    Ce[0, 0] = Ce[1, 0] = Ce[1, 1] = 1.0
    return A, B, Ce, (Ku, Kn)


def quantisation_noise_rms(design, X: np.ndarray, Ts: float, res: float) -> dict:
    """Linear prediction of the global-angle error rms [deg] per link and of their rms (the ē of
    attitude_global), with white encoder noise of variance res²/12; ``rho`` the loop's spectral
    radius (None values when the loop is unstable)."""
    A, B, Ce, _ = noise_loop(design, X, Ts)
    rho = float(max(abs(np.linalg.eigvals(A))))
    if rho >= 1.0:
        return {"rho": rho, "link_rms_deg": None, "rms_deg": None}
    P = la.solve_discrete_lyapunov(A, (B @ B.T) * res ** 2 / 12.0)
    e = np.rad2deg(np.sqrt(np.diag(Ce @ P @ Ce.T)))
    return {"rho": rho, "link_rms_deg": [float(e[0]), float(e[1])], "rms_deg": float(np.sqrt(np.mean(e ** 2)))}


def noise_prediction(*, controllers=("K12", "K1b2red", "K22", "K2b2red"), widths=WIDTHS) -> list:
    """:func:`quantisation_noise_rms` of each design at each width with the nominal model."""
    from .laws import make_law
    nom = load_rig_params()
    rows = []
    for c in controllers:
        sc = load_scenario(SCENARIO, controller=c)
        d = make_law(c, sc, nom).design
        out = {f"{w:g}": quantisation_noise_rms(d, virtual_input_gain(w), sc.Ts, sc.encoder_res) for w in widths}
        r = [out[f"{w:g}"]["rms_deg"] for w in widths]
        rows.append({"controller": c, "cells": out, "max_over_min": max(r) / min(r) if None not in r else None})
    return rows


def to_markdown(result: dict, prediction: list | None = None) -> str:
    """The ensemble table (one row per variant and controller) and the linear noise prediction."""
    ws = result["widths"]
    lines = [f"Ensemble median [p05–p95] of ē [deg], N = {result['n']} (seed {result['seed']}), {result['scenario']}.", "",
             "| variant | controller | " + " | ".join(f"{w:g} mm" for w in ws) + " | max/min | PID (0+2)/(8+10) |",
             "|---|---|" + "---|" * (len(ws) + 2)]
    for r in result["rows"]:
        mm = f"{r['max_over_min']:.2f}" if r["max_over_min"] else "—"
        sl = f"{r['small_over_large']:.2f}" if r["controller"] == "PID" and r.get("small_over_large") else ""
        lines.append(f"| {r['variant']} | {r['controller']} | "
                     + " | ".join(format_interval(r["cells"][f"{w:g}"], 3) for w in ws) + f" | {mm} | {sl} |")
    if prediction:
        lines += ["", "Linear prediction (white quantisation noise, nominal model; rms of the two global-angle "
                  "errors [deg]):", "",
                  "| controller | " + " | ".join(f"{w:g} mm" for w in ws) + " | max/min |",
                  "|---|" + "---|" * (len(ws) + 1)]
        for r in prediction:
            lines.append(f"| {r['controller']} | " + " | ".join(
                f"{r['cells'][f'{w:g}']['rms_deg']:.4f}" for w in ws) + f" | {r['max_over_min']:.2f} |")
    return "\n".join(lines) + "\n"


def plot(result: dict, path, variants=("ideal", "lab", "lab, matched model")) -> str:
    """A figure like Fig. 5.31: ensemble median ē over the payload width with [p05, p95] bars, one
    panel per variant."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ws = result["widths"]
    fig, axes = plt.subplots(1, len(variants), figsize=(4 * len(variants), 3.6), sharey=True)
    for ax, v in zip(np.atleast_1d(axes), variants):
        for r, col in zip([r for r in result["rows"] if r["variant"] == v], ("C0", "C1", "C3", "C2")):
            c = [r["cells"][f"{w:g}"] for w in ws]
            if any(x["rmse_median"] is None for x in c):
                continue
            med = np.array([x["rmse_median"] for x in c])
            err = np.array([med - [x["rmse_p05"] for x in c], [x["rmse_p95"] for x in c] - med])
            ax.errorbar(ws, med, yerr=err, fmt="-o", color=col, capsize=3, label=r["controller"])
        ax.set_title(v, fontsize=9)
        ax.set_xlabel("payload width [mm]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel(f"ē [deg], median [p05–p95] of {result['n']}")
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.suptitle(f"{result['scenario']} over payload width (cf. Fig. 5.31)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


DEFAULT_VARIANTS = {
    "ideal": {"profile": "ideal"},
    "lab": {"profile": "lab"},
    **{f"lab, {k} off": {"profile": "lab", "effects": v} for k, v in ABLATIONS.items()},
    "ideal, matched model": {"profile": "ideal", "matched_model": True},
    "lab, matched model": {"profile": "lab", "matched_model": True},
}


def relaxed_gamma(*, gammas=(0.86, 1.2, 2.0), controller: str = "K22", n: int = 16, seed: int = 0) -> list:
    """Is a higher γ flatter? ``controller`` re-synthesised (:func:`~.design.synthesis.design_siso`) with
    its central controller at γ_bound = each of ``gammas`` (the committed K22 sits at 1.1 γ_opt =
    0.5343; the book's K22 has γ = 0.859, Table 4.2) and flown over the widths in both profiles.
    Returns one row per γ: ``gamma_bound``, ``gamma`` (achieved), ``fastest_pole`` [rad/s] and per
    profile the ensemble medians and their max/min."""
    from .design.designfile import design_from_dict, design_to_dict
    from .design.synthesis import design_siso
    g_opt = design_siso(controller).gamma_opt
    rows = []
    for g in gammas:
        if not g > g_opt:
            raise ValueError(f"γ = {g} is not above {controller}'s γ_opt = {g_opt:.4f}")
        d = design_siso(controller, margin=g / g_opt - 1.0)
        cd = design_from_dict(design_to_dict(d), where=f"{controller} at γ {g}")
        row = {"gamma_bound": d.gamma_bound, "gamma": d.gamma, "gamma_opt": g_opt,
               "fastest_pole": float(np.min(np.linalg.eigvals(d.K.A).real))}
        for prof in ("ideal", "lab"):
            med = [cell(controller=controller, width=w, profile=prof, n=n, seed=seed, design=cd)["rmse_median"]
                   for w in WIDTHS]
            row[prof] = {"medians": dict(zip((f"{w:g}" for w in WIDTHS), med)), "max_over_min": max(med) / min(med)}
        rows.append(row)
    return rows


def run(*, n: int = 16, seed: int = 0, variants: dict | None = None, controllers=CONTROLLERS) -> dict:
    """:func:`fig531` over ``variants`` (default: both profiles, every lab effect off in turn, and
    the matched model in both profiles) and :func:`noise_prediction`."""
    return {"fig531": fig531(variants=variants or DEFAULT_VARIANTS, controllers=controllers, n=n, seed=seed),
            "noise_prediction": noise_prediction()}


def main(argv=None) -> int:
    import argparse
    import time
    from pathlib import Path
    from obm_msgs_py.jsonable import dumps
    ap = argparse.ArgumentParser(prog="python -m obm_control.lab_width", description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=16, help="ensemble members per cell (default 16)")
    ap.add_argument("--seed", type=int, default=0, help="ensemble seed (default 0)")
    ap.add_argument("--out", help="directory for lab_width.{md,json} (default: print the table)")
    ap.add_argument("--relaxed-gamma", metavar="G[,G...]",
                    help="instead: K22 re-synthesised at these γ bounds, flown over the widths (relaxed_gamma)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.relaxed_gamma:
        rows = relaxed_gamma(gammas=[float(g) for g in args.relaxed_gamma.split(",")], n=args.n, seed=args.seed)
        print("| γ bound | γ achieved | fastest pole [rad/s] | ideal: ē at " + " / ".join(f"{w:g}" for w in WIDTHS)
              + " mm | max/min | lab: ē | max/min |\n|---|---|---|---|---|---|---|")
        for r in rows:
            cells = [" / ".join(f"{v:.3f}" for v in r[p]["medians"].values()) + f" | {r[p]['max_over_min']:.2f}"
                     for p in ("ideal", "lab")]
            print(f"| {r['gamma_bound']:.4g} | {r['gamma']:.3f} | {r['fastest_pole']:.0f} | {cells[0]} | {cells[1]} |")
        return 0
    r = run(n=args.n, seed=args.seed)
    r["wall_s"] = time.perf_counter() - t0
    md = to_markdown(r["fig531"], r["noise_prediction"])
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "lab_width.json").write_text(dumps(r) + "\n")
        plot(r["fig531"], out / "lab_width.png")
        (out / "lab_width.md").write_text("# Fig. 5.31 in ensembles: payload width, lab effects, model\n\n"
                                          "Generated by `python -m obm_control.lab_width --out docs/results` "
                                          f"({r['wall_s']:.0f} s; docs/lab.md).\n\n" + md
                                          + "\n![Fig. 5.31 in ensembles](lab_width.png)\n")
    print(md)
    return 0


if __name__ == "__main__":
    import sys
    sys.exit(main())
