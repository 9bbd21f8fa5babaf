"""Standard figures of a run log (angles, errors on a fine scale, torques, base angle)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .metrics import tracking_error


def plot_run(log: dict, problem: str, params, tau_max, outdir, title: str = "") -> list[Path]:
    """Write PNG figures of a run; returns the paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    t = log["t"]
    paths = []

    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for i in range(2):
        ax[i].plot(t, np.rad2deg(log["q"][:, i]), label=f"q{i + 1} (true)")
        ax[i].plot(t, np.rad2deg(log["r"][:, i]), "--", label=f"r{i + 1} (joint reference)")
        ax[i].set_ylabel("deg")
        ax[i].legend(loc="best")
    ax[2].plot(t, np.rad2deg(log["qb"]), label="qb (true)")
    ax[2].plot(t, np.rad2deg(log["qb_ctrl"]), ":", label="qb (controller's view)")
    ax[2].set_ylabel("deg")
    ax[2].set_xlabel("t [s]")
    ax[2].legend(loc="best")
    fig.suptitle(f"{title} angles")
    paths.append(_save(fig, out / "angles.png"))

    e = tracking_error(problem, params, log)
    fig, ax = plt.subplots(figsize=(8, 4))
    if problem == "position_global":
        ax.plot(t, 1e3 * e, label="|pp − final goal|")
        ax.set_ylabel("mm")
    else:
        for i in range(2):
            ax.plot(t, np.rad2deg(e[:, i]), label=f"e{i + 1}")
        ax.set_ylabel("deg")
    k0 = int(np.searchsorted(t, t[-1] - 4.0))
    lim = np.max(np.abs(e[k0:])) * (1e3 if problem == "position_global" else 180 / np.pi)
    ax.set_ylim(-1.5 * lim if problem != "position_global" else 0, 1.5 * lim)
    ax.set_xlabel("t [s]")
    ax.legend(loc="best")
    ax.set_title(f"{title} tracking error (fine scale)")
    paths.append(_save(fig, out / "errors.png"))

    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i in range(2):
        ax[i].plot(t, log["tau"][:, i], label=f"τ{i + 1}")
        ax[i].axhline(tau_max[i], color="r", lw=0.5)
        ax[i].axhline(-tau_max[i], color="r", lw=0.5)
        ax[i].set_ylabel("N m")
        ax[i].legend(loc="best")
    ax[1].set_xlabel("t [s]")
    fig.suptitle(f"{title} torques")
    paths.append(_save(fig, out / "torques.png"))
    return paths


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_bag(run: dict, outdir) -> list[Path]:
    """The figures of a recorded run (``obm_control.baglog.read_run``): :func:`plot_run`'s, the base
    angle with its estimate and encoder reading, and the PSD of the steady-state error."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.signal import welch

    from .metrics import steady_state_slice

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
    paths.append(_save(fig, Path(outdir) / "base.png"))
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
    paths.append(_save(fig, Path(outdir) / "error_psd.png"))
    return paths
