"""Validation of the lab rig profile on what its calibration did not use (issue 20, item 3).

* Fig. 5.31 (§5.3.2): attitude control in global coordinates, double-frequency base, payload widths
  0, 2, 5, 8, 10 mm, three trials each (trial s = :func:`obm_control.ensemble.trial_scenario` with seed s, as `obm simulate --seed s`:
  encoder zero offsets, gyro and encoder-noise seeds), the mean reported; K22, K2b2red, PID; both
  rig profiles. The pattern the book reports on the experimental OBM: K22 and K2b2red flat over the
  widths (max/min ≤ 1.3), PID worse at small widths than at 8–10 mm, chattering in its torque
  (measured here as the rms of link 2's sample-to-sample torque change).
* Tables 5.1/5.2: every problem and base motion's designs (K1j, K1bj_red, K2j, K2bj_red, PID) in
  both profiles, ensemble medians [p05–p95] of N members.
"""
from __future__ import annotations

import math

import numpy as np

from obm_plant.scenario import load_scenario

from .ensemble import EnsembleSpec, member_scenarios, summarise, trial_scenario
from .runner import SimulationError, simulate

WIDTHS = (0.0, 2.0, 5.0, 8.0, 10.0)
FIG531_CONTROLLERS = ("K22", "K2b2red", "PID")
MOTION_INDEX = {"single": "1", "double": "2", "bretschneider": "3"}
PROBLEMS = ("attitude_local", "attitude_global", "position_global")


def _lab(sc, profile):
    return sc.replace(rig={"profile": "lab"}) if profile == "lab" else sc


def _trial(sc, seed):
    m = trial_scenario(sc, seed)              # what `obm simulate --seed S` runs
    try:
        r = simulate(scenario=m)
    except SimulationError:
        return None, None
    tau2 = r.log["tau"][r.log["t"] >= r.log["t"][-1] - 4.0 - 1e-9, 1]
    return r.metrics["rmse"], float(np.sqrt(np.mean(np.diff(tau2) ** 2)))


def fig531(*, widths=WIDTHS, seeds=(0, 1, 2), controllers=FIG531_CONTROLLERS, profiles=("ideal", "lab")) -> dict:
    """Rows (profile, controller, width, mean RMSE of the trials, trial RMSEs, mean torque chatter) and
    the pattern checks per profile (flatness max/min, PID small/large widths)."""
    rows = []
    for prof in profiles:
        for c in controllers:
            for w in widths:
                sc = _lab(load_scenario("attitude_global_double", controller=c, payload_width_mm=w), prof)
                out = [_trial(sc, s) for s in seeds]
                e = [o[0] for o in out]
                ok = all(v is not None and math.isfinite(v) for v in e)
                rows.append({"profile": prof, "controller": c, "width_mm": w, "rmse_trials": e,
                             "rmse_mean": float(np.mean(e)) if ok else None,
                             "tau2_chatter_Nm": float(np.mean([o[1] for o in out])) if ok else None})
    checks = {}
    for prof in profiles:
        ck = {}
        for c in controllers:
            m = [r["rmse_mean"] for r in rows if r["profile"] == prof and r["controller"] == c]
            ck[c] = {"max_over_min": (max(m) / min(m)) if all(v is not None for v in m) else None}
        pid = {r["width_mm"]: r["rmse_mean"] for r in rows if r["profile"] == prof and r["controller"] == "PID"}
        if "PID" in controllers and all(pid.get(w) is not None for w in (0.0, 2.0, 8.0, 10.0)):
            ck["PID"]["small_over_large"] = (pid[0.0] + pid[2.0]) / (pid[8.0] + pid[10.0])
        checks[prof] = ck
    return {"rows": rows, "checks": checks, "seeds": list(seeds)}


def tables_5_1_5_2(*, n: int = 8, seed: int = 0, problems=PROBLEMS, motions=tuple(MOTION_INDEX),
                   profiles=("ideal", "lab")) -> list:
    """Ensemble medians [p05–p95] of each design of Table 5.1 and PID, per problem and base motion."""
    rows = []
    for prob in problems:
        for mot in motions:
            j = MOTION_INDEX[mot]
            for c in (f"K1{j}", f"K1b{j}red", f"K2{j}", f"K2b{j}red", "PID"):
                for prof in profiles:
                    sc = _lab(load_scenario(f"{prob}_{mot}", controller=c), prof)
                    vals = []
                    for m in member_scenarios(sc, EnsembleSpec(n=n, seed=seed)):
                        try:
                            vals.append(simulate(scenario=m).metrics["rmse"])
                        except SimulationError:
                            vals.append(None)
                    rows.append({"problem": prob, "motion": mot, "controller": c, "profile": prof, **summarise(vals)})
    return rows


def run(*, n: int = 8, seeds=(0, 1, 2)) -> dict:
    """Both validations (:func:`fig531`, :func:`tables_5_1_5_2`)."""
    return {"fig531": fig531(seeds=seeds), "tables": tables_5_1_5_2(n=n)}


BOOK_EXPERIMENT = {("attitude_global", "double", "K22"): 0.1842, ("attitude_global", "double", "PID"): 0.2303}


def _fmt(r: dict) -> str:
    if r.get("rmse_median") is None:
        return "stopped"
    return f"{r['rmse_median']:.4f} [{r['rmse_p05']:.4f}–{r['rmse_p95']:.4f}]"


def to_markdown(result: dict) -> str:
    """docs/results/lab_validation.md: the Fig. 5.31 table and checks, the Tables 5.1/5.2 table."""
    f = result["fig531"]
    lines = ["# The lab rig profile against the ideal rig", "",
             "Generated by `python -m obm_control.lab_validation --out docs/results` (lab profile of "
             "config/rigs/lab.yaml; docs/lab.md).", "",
             "## Fig. 5.31: attitude_global_double over payload widths", "",
             f"Mean RMSE [deg] of three trials (ensemble members of seeds {', '.join(map(str, f['seeds']))}); in "
             "brackets the rms sample-to-sample change of link 2's torque [mN m] (chattering).", "",
             "| profile | controller | " + " | ".join(f"{w:g} mm" for w in WIDTHS) + " | max/min |",
             "|---|---|" + "---|" * (len(WIDTHS) + 1)]
    for prof in ("ideal", "lab"):
        for c in FIG531_CONTROLLERS:
            rs = {r["width_mm"]: r for r in f["rows"] if r["profile"] == prof and r["controller"] == c}
            cells = [f"{rs[w]['rmse_mean']:.3f} ({1e3 * rs[w]['tau2_chatter_Nm']:.1f})" if rs[w]["rmse_mean"] else "stopped"
                     for w in WIDTHS]
            mm = f["checks"][prof][c]["max_over_min"]
            lines.append(f"| {prof} | {c} | " + " | ".join(cells) + f" | {mm:.2f} |" if mm else " | — |")
    ck = f["checks"]
    lines += ["", "Pattern of the experiment (§5.3.2): K22 and K2b2red flat (max/min ≤ 1.3), PID worse at small "
              "widths than at 8–10 mm.", "",
              f"* lab: K2b2red max/min {ck['lab']['K2b2red']['max_over_min']:.2f}, K22 "
              f"{ck['lab']['K22']['max_over_min']:.2f}, PID (0 + 2 mm)/(8 + 10 mm) {ck['lab']['PID']['small_over_large']:.2f}",
              f"* ideal: K2b2red {ck['ideal']['K2b2red']['max_over_min']:.2f}, K22 {ck['ideal']['K22']['max_over_min']:.2f}, "
              f"PID small/large {ck['ideal']['PID']['small_over_large']:.2f}", "",
              "## Tables 5.1/5.2 in both profiles", "",
              f"Ensemble median [p05–p95] of N = {result['tables'][0]['ensemble_n']} members; deg (attitude), mm "
              "(position). Book experiment: §5.2.8 (attitude_global, double frequency, K22 and PID only).", "",
              "| problem | base | controller | ideal | lab | lab/ideal | book experiment |", "|---|---|---|---|---|---|---|"]
    rows = result["tables"]
    for r in rows:
        if r["profile"] != "ideal":
            continue
        lab = next(x for x in rows if x["profile"] == "lab" and all(x[k] == r[k] for k in ("problem", "motion", "controller")))
        ratio = (f"{lab['rmse_median'] / r['rmse_median']:.2f}" if lab["rmse_median"] and r["rmse_median"] else "—")
        book = BOOK_EXPERIMENT.get((r["problem"], r["motion"], r["controller"]))
        lines.append(f"| {r['problem']} | {r['motion']} | {r['controller']} | {_fmt(r)} | {_fmt(lab)} | {ratio} | "
                     f"{book if book is not None else ''} |")
    return "\n".join(lines) + "\n"


def plot_fig531(result: dict, path) -> str:
    """A figure like Fig. 5.31: mean RMSE over the payload width, both profiles."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    for c, col in zip(FIG531_CONTROLLERS, ("C0", "C1", "C3")):
        for prof, ls in (("lab", "-o"), ("ideal", "--x")):
            rs = [r for r in result["fig531"]["rows"] if r["profile"] == prof and r["controller"] == c]
            ax.plot([r["width_mm"] for r in rs], [r["rmse_mean"] for r in rs], ls, color=col, label=f"{c} ({prof})")
    ax.set_xlabel("payload width [mm]")
    ax.set_ylabel("RMSE [deg] (mean of 3 trials)")
    ax.set_title("attitude_global_double over payload width (cf. Fig. 5.31)")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)


def main(argv=None) -> int:
    import argparse
    import json
    from pathlib import Path
    from obm_msgs_py.jsonable import dumps
    ap = argparse.ArgumentParser(prog="python -m obm_control.lab_validation", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="docs/results", help="directory of lab_validation.{md,json,png}")
    ap.add_argument("--n", type=int, default=8, help="ensemble members of the tables (default 8)")
    ap.add_argument("--campaign", metavar="PARQUET",
                    help="instead: the survivors of a lab_robust campaign table into NAME.{md,csv}")
    ap.add_argument("--name", default="lab_robust", choices=sorted(CAMPAIGN_INTROS),
                    help="the campaign: file stem and title of --campaign's tables (default lab_robust)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.campaign:
        import csv
        import time
        import pyarrow.parquet as pq
        table = pq.read_table(args.campaign)
        t0 = time.perf_counter()
        osc = limit_cycle_ratios(campaign_survivors(table)["cells"], n=3)
        wall = time.perf_counter() - t0
        s = campaign_survivors(table, osc)
        n = len(s["cells"])
        md = survivors_markdown(s, name=args.name) + (f"\nLimit-cycle pass: {n} cells × 2 profiles × 3 members ({6 * n} runs) in "
                                      f"{wall:.0f} s, one process (`python -m obm_control.lab_validation --campaign "
                                      "PARQUET`).\n")
        (out / f"{args.name}.md").write_text(md)
        with open(out / f"{args.name}.csv", "w", newline="") as f:
            wr = csv.DictWriter(f, fieldnames=list(s["cells"][0]))
            wr.writeheader()
            for c in s["cells"]:
                wr.writerow(c)
        print(json.dumps({k: v["survives"] for k, v in s["controllers"].items()}))
        return 0
    r = run(n=args.n)
    (out / "lab_validation.json").write_text(dumps(r))
    plot_fig531(r, out / "lab_fig531.png")
    (out / "lab_validation.md").write_text(to_markdown(r) + "\n![Fig. 5.31 in both profiles](lab_fig531.png)\n")
    print(json.dumps(r["fig531"]["checks"]))
    return 0



# ----------------------------------------------------------------------------- the lab robust campaign
RATIO_MAX = 2.0            # lab / ideal ensemble median of a cell
SATURATION_MAX = 0.02      # fraction of samples with a saturated command (unperturbed lab run)


OSC_RATIO_MAX = 3.0        # a limit cycle: link-2 error rms above 3 Hz, lab / ideal


def link2_hf(log, problem: str, params, Ts: float, cutoff_hz: float = 3.0, window_s: float = 4.0) -> float:
    """rms above ``cutoff_hz`` of link 2's error in the problem's coordinates over the last ``window_s``
    (attitude: link 2's angle error [deg]; position: the payload's distance from the goal [mm])."""
    from .metrics import tracking_error
    t = log["t"]
    m = t >= t[-1] - window_s - 1e-9
    e = tracking_error(problem, params, {k: log[k][m] for k in ("q", "qb", "goal")})
    e = np.degrees(e[:, 1]) if e.ndim == 2 else 1e3 * e
    E = np.fft.rfft(e - e.mean())
    E[np.fft.rfftfreq(len(e), Ts) < cutoff_hz] = 0.0
    return float(np.sqrt(np.mean(np.fft.irfft(E, len(e)) ** 2)))


def limit_cycle_ratios(cells, n: int = 3, seed: int = 0) -> dict:
    """{(problem, oscillation, controller, width): lab/ideal ratio of the median :func:`link2_hf` of n
    ensemble members} for the cells of :func:`campaign_survivors`."""
    from obm_plant.params import load_rig_params, with_payload
    nominal = load_rig_params()
    out = {}
    for c in cells:
        base = load_scenario(f"{c['problem']}_{c['oscillation']}", controller=c.get("law", c["controller"]),
                             payload_width_mm=c["width_mm"])
        if c.get("Ts"):                              # a campaign's own sampling period (1 kHz laws)
            base = base.replace(Ts=float(c["Ts"]))
        if c.get("encoder_resolution_deg"):
            base = base.replace(encoder_resolution_deg=float(c["encoder_resolution_deg"]))
        params = with_payload(nominal, c["width_mm"])
        med = {}
        for prof in ("ideal", "lab"):
            vals = []
            for m in member_scenarios(_lab(base, prof), EnsembleSpec(n=n, seed=seed)):
                try:
                    vals.append(link2_hf(simulate(scenario=m).log, m.problem, params, m.Ts))
                except SimulationError:
                    vals.append(math.inf)
            med[prof] = float(np.median(vals))
        out[(c["problem"], c["oscillation"], c["controller"], c["width_mm"])] = \
            med["lab"] / med["ideal"] if med["ideal"] > 0 else math.inf
    return out


def campaign_survivors(table, osc_ratios: dict | None = None) -> dict:
    """Which controllers survive the hardware effects in a ``lab_robust`` campaign table (rows with
    ``rig_profile`` ideal and lab, ``--ensemble``): a cell survives when its lab ensemble median is at
    most :data:`RATIO_MAX` × the ideal one and its lab run saturates in at most :data:`SATURATION_MAX`
    of the samples; a controller survives when every one of its cells does. Also the ranking of the
    controllers by worst-case (over payload widths) median RMSE per problem and base motion, in both
    profiles. With ``osc_ratios`` (:func:`limit_cycle_ratios`) a cell whose ratio reaches
    :data:`OSC_RATIO_MAX` (a limit cycle of link 2) does not survive either."""
    rows = table.to_pylist() if hasattr(table, "to_pylist") else list(table)
    resolutions = sorted({r.get("encoder_resolution_deg") for r in rows} - {None})
    # with several encoder resolutions in one table a controller's label carries its resolution
    label = (lambda r: f"{r['controller_axis']} {r['encoder_resolution_deg']:g}°") if len(resolutions) > 1 \
        else (lambda r: r["controller_axis"])
    key = lambda r: (r["problem"], r["oscillation"], label(r), float(r["payload_width_mm"]))
    ideal = {key(r): r for r in rows if r["rig_profile"] == "ideal"}
    lab = {key(r): r for r in rows if r["rig_profile"] == "lab"}
    cells = []
    for k, rl in sorted(lab.items()):
        ri = ideal.get(k)
        if ri is None:
            continue
        mi, ml = ri.get("rmse_median"), rl.get("rmse_median")
        ratio = ml / mi if mi and ml else math.inf
        sat = float(rl.get("saturated_fraction_any") or 0.0)
        osc = None if osc_ratios is None else osc_ratios.get(k)
        cells.append({"problem": k[0], "oscillation": k[1], "controller": k[2], "width_mm": k[3],
                      "law": rl["controller_axis"], "Ts": rl.get("Ts"),
                      "encoder_resolution_deg": rl.get("encoder_resolution_deg"), "ideal": mi,
                      "lab": ml, "ratio": ratio, "saturated": sat, "osc_ratio": osc,
                      "survives": ratio <= RATIO_MAX and sat <= SATURATION_MAX
                      and (osc is None or osc < OSC_RATIO_MAX)})
    per = {}
    for c in cells:
        p = per.setdefault(c["controller"], {"cells": 0, "survived": 0, "worst_ratio": 0.0, "max_saturated": 0.0,
                                             "limit_cycles": 0, "worst_osc_ratio": None})
        p["cells"] += 1
        if c["osc_ratio"] is not None:
            p["limit_cycles"] += int(c["osc_ratio"] >= OSC_RATIO_MAX)
            p["worst_osc_ratio"] = max(p["worst_osc_ratio"] or 0.0, c["osc_ratio"])
        p["survived"] += int(c["survives"])
        p["worst_ratio"] = max(p["worst_ratio"], c["ratio"])
        p["max_saturated"] = max(p["max_saturated"], c["saturated"])
    for p in per.values():
        p["survives"] = p["survived"] == p["cells"]
    ranking = {}
    for prob in PROBLEMS:
        for mot in MOTION_INDEX:
            sub = [c for c in cells if c["problem"] == prob and c["oscillation"] == mot]
            if not sub:
                continue
            worst = {}
            for c in sub:
                w = worst.setdefault(c["controller"], {"ideal": 0.0, "lab": 0.0})
                w["ideal"] = max(w["ideal"], c["ideal"] or math.inf)
                w["lab"] = max(w["lab"], c["lab"] or math.inf)
            order = {prof: sorted(worst, key=lambda n: worst[n][prof]) for prof in ("ideal", "lab")}
            ranking[f"{prob}/{mot}"] = {"worst": worst, "order": order}
    return {"cells": cells, "controllers": per, "ranking": ranking,
            "criteria": {"ratio_max": RATIO_MAX, "saturation_max": SATURATION_MAX,
                         "osc_ratio_max": OSC_RATIO_MAX if osc_ratios is not None else None}}


#: what a campaign's survivor table covers (``--name``): its title and first sentence
CAMPAIGN_INTROS = {
    "lab_robust": ("The robust campaign in the lab rig profile",
                   "`obm campaign lab_robust --ensemble 8 --workers 2` (config/campaigns/lab_robust.yaml): every "
                   "100 Hz controller × payload width 0–10 mm × base motion × problem, both rig profiles"),
    "lab_smc_1khz": ("The explicit SMC-RSSI at 1 kHz in the lab rig profile",
                     "`obm campaign lab_smc_1khz --ensemble 8 --workers 2` (config/campaigns/lab_smc_1khz.yaml): "
                     "SMC-RSSI and SMC-RSSI-robust at Ts = 1 ms (the lab loop delay 0.2 Ts = 0.2 ms) × payload "
                     "width 0–10 mm × base "
                     "motion × problem × encoder (the rig's 0.18°, chapter 6's 0.0018°), both rig profiles"),
}


def survivors_markdown(s: dict, wall: dict | None = None, name: str = "lab_robust") -> str:
    title, intro = CAMPAIGN_INTROS[name]
    lines = [f"# {title}", "",
             f"{intro}, ensemble medians of 8 members per cell. A cell survives the hardware effects when its lab median is at most "
             f"{s['criteria']['ratio_max']:g}× the ideal one and the lab run saturates in at most "
             f"{100 * s['criteria']['saturation_max']:g} % of its samples"
             + (f", and link 2 shows no limit cycle: its error rms above 3 Hz (attitude: link 2's angle in the "
                "problem's coordinates; position: the payload's distance) stays below "
                f"{s['criteria']['osc_ratio_max']:g}× the ideal rig's (medians of 3 members)."
                if s["criteria"].get("osc_ratio_max") else ". Limit cycles are not assessed."), ""]
    if wall:
        lines += [f"Campaign: {wall['n_cells']} cells × 9 runs in {wall['wall_s']:.0f} s on 2 workers.", ""]
    else:
        n = len({(c["problem"], c["oscillation"], c["controller"], c["width_mm"]) for c in s["cells"]})
        lines += [f"{n} cells per profile.", ""]
    lines += ["| controller | cells | survived | worst lab/ideal | max saturated | limit cycles | worst hf lab/ideal "
              "| survives |", "|---|---|---|---|---|---|---|---|"]
    for name, p in sorted(s["controllers"].items(), key=lambda kv: (not kv[1]["survives"], kv[1]["worst_ratio"])):
        wo = "—" if p.get("worst_osc_ratio") is None else f"{p['worst_osc_ratio']:.2f}"
        lines.append(f"| {name} | {p['cells']} | {p['survived']} | {p['worst_ratio']:.2f} | "
                     f"{100 * p['max_saturated']:.1f} % | {p.get('limit_cycles', 0)} | {wo} | "
                     f"{'yes' if p['survives'] else 'no'} |")
    lines += ["", "Ranking by worst-case median RMSE over the widths (best first):", "",
              "| problem / base | ideal | lab |", "|---|---|---|"]
    for k, r in s["ranking"].items():
        fmt = lambda prof: ", ".join(f"{n} {r['worst'][n][prof]:.3g}" for n in r["order"][prof])
        lines.append(f"| {k} | {fmt('ideal')} | {fmt('lab')} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
