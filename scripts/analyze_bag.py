#!/usr/bin/env python3
"""Recompute a run's metrics from its MCAP bag alone and draw the standard figures.

    scripts/analyze_bag.py BAG [--json] [--plot DIR]

Figures: angles, errors on a fine scale, torques, base angle and its estimate, PSD of the
steady-state error.
"""
from __future__ import annotations

import argparse
import sys


def analyze_main(argv=None) -> int:
    from obm_control.baglog import read_run, run_metrics
    from obm_msgs_py.errors import UsageError
    from obm_msgs_py.jsonable import dumps

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bag")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--plot", metavar="DIR")
    args = ap.parse_args(argv)
    try:
        run = read_run(args.bag)
    except (OSError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    m = run_metrics(run)
    m["bag"] = args.bag
    if args.plot:
        m["plots"] = [str(p) for p in plot_bag(run, args.plot)]
    if args.json:
        print(dumps(m))
    else:
        from run_rig import print_summary
        print_summary(m)
        for name, c in m.get("completeness", {}).items():
            gaps = ", ".join(f"{a}-{b}" if a != b else str(a) for a, b in c["gaps"][:10]) or "none"
            print(f"complete    {name}: {c['recorded']}/{c['expected']} samples; gaps {gaps}"
                  + (" ..." if len(c["gaps"]) > 10 else ""))
        for p in m.get("plots", []):
            print(f"figure      {p}")
    return 0


def plot_bag(run: dict, outdir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from scipy.signal import welch

    from obm_control.metrics import steady_state_slice, tracking_error
    from obm_control.plots import _save, plot_run

    sc, log = run["scenario"], run["log"]
    tau_max = np.asarray(run["nominal"].tau_max) * sc.torque_limit_scale
    paths = plot_run(log, sc.problem, run["true_params"], tau_max, outdir, sc.name)
    t = log["t"]
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, np.rad2deg(log["qb"]), label="qb (true)")
    ax.plot(t, np.rad2deg(run["base_estimate"][:, 0]), "--", label="q̂b (estimator)")
    ax.plot(t, np.rad2deg(log["enc"][:, 0]), ":", label="qb (encoder)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("deg")
    ax.legend(loc="best")
    ax.set_title(f"{sc.name} base angle and its estimate")
    paths.append(_save(fig, __import__("pathlib").Path(outdir) / "base.png"))
    sl = steady_state_slice(t)
    e = tracking_error(sc.problem, run["true_params"], {k: log[k][sl] for k in ("q", "qb")} | {"goal": log["goal"][sl]})
    fig, ax = plt.subplots(figsize=(8, 4))
    cols = [e] if e.ndim == 1 else [e[:, 0], e[:, 1]]
    for i, col in enumerate(cols):
        f, P = welch(col - col.mean(), fs=1.0 / sc.Ts, nperseg=min(256, len(col)))
        ax.semilogy(f, P, label=f"e{i + 1}" if len(cols) > 1 else "e")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("PSD [unit²/Hz]")
    ax.legend(loc="best")
    ax.set_title(f"{sc.name} steady-state error PSD")
    paths.append(_save(fig, __import__("pathlib").Path(outdir) / "error_psd.png"))
    return paths


if __name__ == "__main__":
    sys.path.insert(0, __import__("os").path.dirname(__file__))
    from obm_control.cli.args import run_main
    sys.exit(run_main(analyze_main))
