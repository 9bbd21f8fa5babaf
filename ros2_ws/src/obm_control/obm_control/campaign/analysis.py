"""Queries and figures of a results table (no pandas: plain rows from pyarrow).

:func:`worst_and_mean` is the robustness summary of the monograph (worst-case and mean RMSE of a
controller over the payload widths); :func:`plot_campaign` writes the figures of
``scripts/campaign_plots.py``. PNGs are written without date or software metadata so that a rerun
on the same table gives the same bytes.
"""
from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

PROBLEM_ORDER = ("attitude_local", "attitude_global", "position_global")
OSC_ORDER = ("none", "single", "double", "bretschneider", "ship_roll")
PNG_METADATA = {"Software": None}


def ok_rows(table) -> list[dict]:
    """Rows of runs that finished (``error`` empty), as dicts."""
    return [r for r in table.to_pylist() if not r.get("error")]


def controller_key(name: str):
    """Table order: PID, the H∞ laws (K11 … K23, K1j, K2j), the μ designs (K1b1 …, K1bjred …), others."""
    import re
    if name == "PID":
        rank = 0
    elif re.fullmatch(r"K\d[\dj]", name):
        rank = 1
    elif re.fullmatch(r"K\db[\dj](red)?", name):
        rank = 2
    else:
        rank = 3
    return (rank, name)


def _order(values, order):
    return sorted(values, key=lambda v: (order.index(v) if v in order else len(order), v))


def rmse_value(row: dict) -> float:
    """A row's RMSE figure: the ensemble median when the row has one (``ensemble_n`` > 0), else ``rmse``."""
    if row.get("ensemble_n") and row.get("rmse_median") is not None:
        return float(row["rmse_median"])
    return float(row["rmse"])


def worst_and_mean(rows, by=("problem", "controller")) -> dict:
    """{group: {'worst', 'mean', 'n', 'unit', 'worst_at'}} of RMSE (:func:`rmse_value`) over the rows of each group."""
    groups = defaultdict(list)
    for r in rows:
        groups[tuple(r[k] for k in by)].append(r)
    out = {}
    for key, rs in groups.items():
        worst = max(rs, key=rmse_value)
        out[key] = {"worst": rmse_value(worst), "mean": math.fsum(map(rmse_value, rs)) / len(rs), "n": len(rs),
                    "unit": worst["rmse_unit"],
                    "worst_at": {k: worst.get(k) for k in ("oscillation", "payload_width_mm") if k in worst}}
    return dict(sorted(out.items(), key=lambda kv: tuple(
        (PROBLEM_ORDER.index(x) if x in PROBLEM_ORDER else 9, x) if i == 0 else controller_key(str(x))
        for i, x in enumerate(kv[0]))))


def save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=100, metadata=PNG_METADATA)
    import matplotlib.pyplot as plt
    plt.close(fig)
    return path


def plot_campaign(table, outdir) -> list[Path]:
    """RMSE vs payload width (per problem, one panel per oscillation; ensemble medians with their
    [p05, p95] band where the rows have ensembles), heat maps width × controller, worst-case and
    mean RMSE per controller. Returns the PNG paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    rows = [r for r in ok_rows(table) if "payload_width_mm" in r]
    paths = []
    problems = _order({r["problem"] for r in rows}, PROBLEM_ORDER)
    for prob in problems:
        pr = [r for r in rows if r["problem"] == prob]
        oscs = _order({r.get("oscillation", "") for r in pr}, OSC_ORDER)
        unit = pr[0]["rmse_unit"]
        fig, axes = plt.subplots(1, len(oscs), figsize=(4.5 * len(oscs), 3.8), squeeze=False, sharey=True)
        for ax, osc in zip(axes[0], oscs):
            sub = [r for r in pr if r.get("oscillation", "") == osc]
            for ctrl in sorted({r["controller"] for r in sub}, key=controller_key):
                rs = sorted((r for r in sub if r["controller"] == ctrl), key=lambda r: r["payload_width_mm"])
                line, = ax.plot([r["payload_width_mm"] for r in rs], [rmse_value(r) for r in rs], "o-", ms=3,
                                label=ctrl)
                if all(r.get("ensemble_n") and r.get("rmse_p05") is not None for r in rs):   # [p05, p95] band
                    ax.fill_between([r["payload_width_mm"] for r in rs], [r["rmse_p05"] for r in rs],
                                    [r["rmse_p95"] for r in rs], color=line.get_color(), alpha=0.15, lw=0)
            ax.set_title(f"{prob}, {osc}")
            ax.set_xlabel("payload width [mm]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
        ens = any(r.get("ensemble_n") for r in pr)
        axes[0][0].set_ylabel(f"RMSE {'median, band p05–p95 ' if ens else ''}[{unit}]")
        fig.tight_layout()
        paths.append(save(fig, out / f"rmse_vs_width_{prob}.png"))

        fig, axes = plt.subplots(1, len(oscs), figsize=(4.5 * len(oscs), 3.2), squeeze=False)
        for ax, osc in zip(axes[0], oscs):
            sub = [r for r in pr if r.get("oscillation", "") == osc]
            ctrls = sorted({r["controller"] for r in sub}, key=controller_key)
            widths = sorted({r["payload_width_mm"] for r in sub})
            Z = np.full((len(ctrls), len(widths)), np.nan)
            for r in sub:
                Z[ctrls.index(r["controller"]), widths.index(r["payload_width_mm"])] = rmse_value(r)
            im = ax.imshow(Z, aspect="auto", cmap="viridis", origin="lower")
            ax.set_yticks(range(len(ctrls)), ctrls)
            ax.set_xticks(range(len(widths)), [f"{w:g}" for w in widths], fontsize=7)
            ax.set_xlabel("payload width [mm]")
            ax.set_title(f"{prob}, {osc}", fontsize=9)
            fig.colorbar(im, ax=ax, label=f"RMSE [{unit}]")
        fig.tight_layout()
        paths.append(save(fig, out / f"heatmap_{prob}.png"))

    summary = worst_and_mean(rows)
    fig, axes = plt.subplots(1, len(problems), figsize=(4.5 * len(problems), 3.6), squeeze=False)
    for ax, prob in zip(axes[0], problems):
        items = [(k[1], v) for k, v in summary.items() if k[0] == prob]
        x = np.arange(len(items))
        ax.bar(x - 0.2, [v["worst"] for _, v in items], 0.4, label="worst case")
        ax.bar(x + 0.2, [v["mean"] for _, v in items], 0.4, label="mean")
        ax.set_xticks(x, [c for c, _ in items], rotation=45, fontsize=8)
        ax.set_title(prob)
        ax.set_ylabel(f"RMSE [{items[0][1]['unit']}]" if items else "RMSE")
        ax.legend(fontsize=7)
    fig.tight_layout()
    paths.append(save(fig, out / "worst_mean_per_controller.png"))
    return paths
