"""Chapter-6 studies: Table 6.3, SMC-I against SMC-RSSI, encoder resolution and sampling period.

Every run is a headless :func:`obm_control.runner.simulate` of a nominal scenario (payload 5 mm);
the runs of a study go to a process pool (``concurrent.futures``, fork start, kernels loaded before
the fork). The functions return plain dictionaries (the ``--json`` of ``scripts/smc_study.py``):

* :func:`table_6_3` — ``{"cells": [{"problem", "oscillation", "column", "rmse", "rmse_unit",
  "sampling_period", "resolution_deg", "torque_limit_scale"}, ...]}`` over 3 problems × 3 base motions ×
  the columns :data:`TABLE_COLUMNS` (SMC-RSSI at 1 kHz, K2j at 100 Hz, K21/K22/K23 for
  single/double/Bretschneider).
* :func:`compare_smci` — SMC-I (the nominal set's maximal gains as constants) against SMC-RSSI:
  RMSE, peak torque and the chattering measure :func:`torque_hf_rms`, with time responses for plots.
* :func:`resolution_study` — K12, K22, SMC-RSSI at 0.18° and 0.0018° encoders, and SMC-RSSI at
  sampling periods 1, 2, 5, 10 ms (beyond the law's admissible period it is run anyway and flagged).

The 5× torque limits of the 0.18° SMC column are a study setting (§9); every cell says so in
``torque_limit_scale``.
"""
from __future__ import annotations

import concurrent.futures as cf
import os
import time

import numpy as np

from obm_plant.params import load_rig_params

from .forking import fork_context, worker_init
from .laws.smc import IMPLICIT_NAMES, SMC_NAMES, SmcLaw, load_parameter_set, sampling_period_limit
from .metrics import torque_rms_above, tracking_error
from .runner import simulate
from obm_plant.scenario import load_scenario

PROBLEMS = ("attitude_local", "attitude_global", "position_global")
OSCILLATIONS = ("single", "double", "bretschneider")
K2J = {"single": "K21", "double": "K22", "bretschneider": "K23"}
K1J = {"single": "K11", "double": "K12", "bretschneider": "K13"}
SMC_TS = 0.001
HINF_TS = 0.01
FINE, COARSE = 0.0018, 0.18
# column: (law family, Ts, encoder resolution [deg], torque-limit scale)
TABLE_COLUMNS = {
    "SMC-RSSI_0.18deg_5xTorque": ("SMC-RSSI", SMC_TS, COARSE, 5.0),
    "SMC-RSSI_0.0018deg": ("SMC-RSSI", SMC_TS, FINE, 1.0),
    "K2j_0.18deg": ("K2j", HINF_TS, COARSE, 1.0),
    "K2j_0.0018deg": ("K2j", HINF_TS, FINE, 1.0),
}
HF_CUTOFF_HZ = 20.0           # chattering measure: torque content above this frequency
SAMPLING_PERIODS = (0.001, 0.002, 0.005, 0.01)
TRANSIENT = {"attitude_local": (10.0, 16.0), "attitude_global": (10.0, 16.0), "position_global": (4.0, 10.0)}   # s


# ---------------------------------------------------------------- runs
def torque_hf_rms(t, tau, cutoff_hz: float = HF_CUTOFF_HZ) -> list[float]:
    """The chattering measure :func:`obm_control.metrics.torque_rms_above` (kept under its study name)."""
    return torque_rms_above(t, tau, cutoff_hz)


def job(problem: str, oscillation: str, controller: str, Ts: float, resolution_deg: float,
        torque_limit_scale: float = 1.0, *, check_Ts: bool = True, keep_log: bool = False,
        base_resolution_deg: float | None = None, base_filter: bool = False, **tags) -> dict:
    """One run description (a plain dict, picklable); ``base_resolution_deg``: the base encoder's quantum
    where it differs from the joints' ``resolution_deg`` (scenario key ``sensors.base_encoder_resolution_deg``);
    ``base_filter``: the base reading through :mod:`obm_control.base_filter` (scenario key ``base_filter``)."""
    return dict(problem=problem, oscillation=oscillation, controller=controller, Ts=Ts, resolution_deg=resolution_deg,
                torque_limit_scale=torque_limit_scale, check_Ts=check_Ts, keep_log=keep_log,
                base_resolution_deg=base_resolution_deg, base_filter=base_filter, tags=tags)


def _scenario(j, controller: bool = True):
    sc = load_scenario(f"{j['problem']}_{j['oscillation']}", controller=j["controller"] if controller else None,
                       Ts=j["Ts"], resolution_deg=j["resolution_deg"], torque_limit_scale=j["torque_limit_scale"])
    b = j.get("base_resolution_deg")
    if b is not None:
        sc = sc.replace(base_encoder_resolution_deg=float(b))
    return sc.replace(base_filter={"model": "resonator"}) if j.get("base_filter") else sc


def run_job(j: dict) -> dict:
    """Simulate one job; metrics, the chattering measure and (``keep_log``) decimated time responses."""
    nominal = load_rig_params()
    law = None
    if not j["check_Ts"] and j["controller"] in SMC_NAMES and j["controller"] not in IMPLICIT_NAMES:
        sc = _scenario(j, controller=False)
        name = j["controller"]
        law = SmcLaw(load_parameter_set(SMC_NAMES[name]), nominal, constant=(name == "SMC-I"), name=name,
                     Ts=sc.Ts, check_Ts=False)
    else:
        sc = _scenario(j)
    member = j["tags"].get("member")
    if member is not None:                # an ensemble member (obm_control.ensemble)
        from .ensemble import EnsembleSpec, member_scenarios
        sc = member_scenarios(sc, EnsembleSpec(n=member + 1))[member]
    try:
        res = simulate(scenario=sc, nominal=nominal, law=law)
    except Exception as exc:          # a diverging run is a result of the study, not a crash of it
        return {**j, "rmse": float("nan"), "rmse_unit": "", "error": str(exc)}
    m = res.metrics
    out = {**j, "rmse": m["rmse"], "rmse_unit": m["rmse_unit"], "peak_torque": m["peak_torque"],
           "saturated_fraction": m["saturated_fraction"], "tau_hf_rms": torque_hf_rms(res.log["t"], res.log["tau"]),
           "wall_time_s": m["wall_time_s"]}
    if j["keep_log"]:
        step = max(1, int(round(0.005 / sc.Ts)))
        from obm_plant.build import build_rig
        e = np.asarray(tracking_error(sc.problem, build_rig(sc, nominal)[0], res.log))
        t = res.log["t"]
        tr = (t >= TRANSIENT[sc.problem][0]) & (t < TRANSIENT[sc.problem][1])
        scale = 1e3 if sc.problem == "position_global" else np.rad2deg(1.0)
        out["rmse_transient"] = float(scale * np.sqrt(np.mean(e[tr] ** 2)))
        out["log"] = {"t": res.log["t"][::step].tolist(), "e": np.asarray(e)[::step].tolist(),
                      "tau": res.log["tau"][::step].tolist()}
    return out


def _warm_up(jobs) -> None:
    """Load every compiled kernel the jobs need in this process, before the workers fork."""
    for name in sorted({j["controller"] for j in jobs}):
        Ts = SMC_TS if name in SMC_NAMES else HINF_TS
        simulate(scenario=load_scenario("attitude_local_double", controller=name, Ts=Ts).replace(duration=10 * Ts))


def run_jobs(jobs, processes: int | None = None) -> list[dict]:
    """All jobs, in order, on a fork process pool (one worker per core)."""
    processes = processes or os.cpu_count() or 1
    if processes == 1 or len(jobs) < 2:
        return [run_job(j) for j in jobs]
    _warm_up(jobs)
    with cf.ProcessPoolExecutor(max_workers=processes, mp_context=fork_context(), initializer=worker_init) as pool:
        return list(pool.map(run_job, jobs, chunksize=1))


# ---------------------------------------------------------------- studies
def table_6_3(processes: int | None = None, ensemble: int = 0) -> dict:
    """Table 6.3: RMSE per problem × base motion × column (see :data:`TABLE_COLUMNS`).

    With ``ensemble`` = N > 0 each cell also runs N perturbed copies (:mod:`obm_control.ensemble`) and
    carries ``ensemble_n``, ``rmse_median``, ``rmse_p05``, ``rmse_p95``, ``rmse_min``, ``rmse_max``."""
    from .ensemble import summarise
    jobs = []
    for p in PROBLEMS:
        for o in OSCILLATIONS:
            for col, (fam, Ts, res, tls) in TABLE_COLUMNS.items():
                for m in [None, *range(ensemble)]:
                    jobs.append(job(p, o, K2J[o] if fam == "K2j" else fam, Ts, res, tls, column=col, member=m))
    cells, members = [], {}
    for r in run_jobs(jobs, processes):
        key = (r["problem"], r["oscillation"], r["tags"]["column"])
        if r["tags"]["member"] is not None:
            members.setdefault(key, []).append(r["rmse"])
            continue
        cells.append({"problem": r["problem"], "oscillation": r["oscillation"], "column": r["tags"]["column"],
                      "rmse": r["rmse"], "rmse_unit": r["rmse_unit"], "sampling_period": r["Ts"],
                      "resolution_deg": r["resolution_deg"], "torque_limit_scale": r["torque_limit_scale"]})
    if ensemble:
        for c in cells:
            c.update(summarise(members[(c["problem"], c["oscillation"], c["column"])]))
    return {"cells": cells}


def compare_smci(problem: str = "attitude_global", oscillation: str = "double", processes: int | None = None) -> dict:
    """SMC-I against SMC-RSSI (nominal set) at 1 kHz, 0.0018° encoders and 0.18° with 5× torque limits."""
    jobs = [job(problem, oscillation, law, SMC_TS, res, tls, keep_log=True)
            for res, tls in ((FINE, 1.0), (COARSE, 5.0)) for law in ("SMC-RSSI", "SMC-I")]
    rows = run_jobs(jobs, processes)
    return {"problem": problem, "oscillation": oscillation, "hf_cutoff_hz": HF_CUTOFF_HZ,
            "smci_gains": [{"a": g.a_max, "b": g.b_max, "k": g.k} for g in load_parameter_set("nominal").joints],
            "transient_window_s": list(TRANSIENT[problem]),
            "rows": [{k: r[k] for k in ("controller", "Ts", "resolution_deg", "torque_limit_scale", "rmse", "rmse_unit",
                                        "rmse_transient", "peak_torque", "saturated_fraction", "tau_hf_rms")}
                     for r in rows],
            "logs": [{"controller": r["controller"], "resolution_deg": r["resolution_deg"], **r.get("log", {})}
                     for r in rows]}


def resolution_study(oscillation: str = "double", processes: int | None = None) -> dict:
    """Encoder resolution (K12, K22 at 100 Hz; SMC-RSSI at 1 kHz, also with 5× torque limits at 0.18°) on the
    three problems, and SMC-RSSI's sensitivity to the sampling period (attitude_global, both encoders)."""
    res_jobs = []
    for p in PROBLEMS:
        for res in (COARSE, FINE):
            res_jobs += [job(p, oscillation, K1J[oscillation], HINF_TS, res), job(p, oscillation, K2J[oscillation], HINF_TS, res),
                         job(p, oscillation, "SMC-RSSI", SMC_TS, res)]
            if res == COARSE:
                res_jobs.append(job(p, oscillation, "SMC-RSSI", SMC_TS, res, 5.0))
    limit = sampling_period_limit(load_parameter_set("nominal"))
    ts_jobs = [job("attitude_global", oscillation, "SMC-RSSI", Ts, res, tls, check_Ts=False)
               for Ts in SAMPLING_PERIODS for res, tls in ((FINE, 1.0), (COARSE, 5.0))]
    rows = run_jobs(res_jobs + ts_jobs, processes)
    keys = ("problem", "controller", "Ts", "resolution_deg", "torque_limit_scale", "rmse", "rmse_unit", "peak_torque",
            "saturated_fraction", "tau_hf_rms")
    sampling = []
    for r in rows[len(res_jobs):]:
        sampling.append({**{k: r[k] for k in keys if k in r}, "admissible": r["Ts"] < limit,
                         **({"error": r["error"]} if "error" in r else {})})
    return {"oscillation": oscillation, "resolution": [{k: r[k] for k in keys} for r in rows[:len(res_jobs)]],
            "sampling": sampling, "sampling_period_limit": limit, "hf_cutoff_hz": HF_CUTOFF_HZ}


# ---------------------------------------------------------------- the discrete-time law (docs/smc.md)
IMPLICIT = "SMC-RSSI-implicit"
IMPLICIT_TS = 0.01
#: the Table 6.3 encoder / torque-limit settings of the implicit-law comparison: (label, resolution, scale)
IMPLICIT_CONFIGS = (("0.18deg_5xTorque", COARSE, 5.0), ("0.18deg_1xTorque", COARSE, 1.0), ("0.0018deg", FINE, 1.0))
SWEEP_TS = (0.001, 0.002, 0.005, 0.01, 0.02)


def _ensemble_rows(jobs, processes, ensemble: int) -> list[dict]:
    """Run ``jobs`` (each with its members 0 … ensemble−1) and summarise each: the unperturbed run's
    ``rmse`` and chatter, ``rmse_median``/``rmse_p05``/``rmse_p95`` (:func:`obm_control.ensemble.summarise`)
    and ``chatter_median`` (per joint, the members' median of ``tau_hf_rms``)."""
    from .ensemble import summarise
    full = [dict(j, tags={**j["tags"], "member": m}) for j in jobs for m in [None, *range(ensemble)]]
    out = run_jobs(full, processes)
    rows, i = [], 0
    for j in jobs:
        group = out[i:i + 1 + ensemble]
        i += 1 + ensemble
        base, members = group[0], group[1:]
        row = {k: base.get(k) for k in ("problem", "oscillation", "controller", "Ts", "resolution_deg",
                                        "torque_limit_scale", "rmse", "rmse_unit", "saturated_fraction")}
        row.update(j["tags"], chatter=base.get("tau_hf_rms"))
        row.pop("member", None)
        if "error" in base:
            row["error"] = base["error"]
        if ensemble:
            vals = [m["rmse"] for m in members]
            row.update(summarise([v if v == v else None for v in vals]))
            hf = [m["tau_hf_rms"] for m in members if m.get("tau_hf_rms")]
            row["chatter_median"] = np.median(np.array(hf), axis=0).tolist() if len(hf) == ensemble else None
        rows.append(row)
    return rows


def _chatter(row) -> list | None:
    return row.get("chatter_median") or row.get("chatter")


def _rmse(row) -> float:
    v = row.get("rmse_median")
    return row["rmse"] if v is None else v


#: which law's runs of :func:`implicit_table` read the base through the filter
BASE_FILTER_CHOICES = ("none", "implicit", "both")


def implicit_table(processes: int | None = None, ensemble: int = 16, explicit: str = "SMC-RSSI",
                   implicit: str = IMPLICIT, base_ratio: float | None = None, base_filter: str = "none") -> dict:
    """The nine Table 6.3 cells × :data:`IMPLICIT_CONFIGS`: SMC-RSSI at 1 ms against SMC-RSSI-implicit at
    10 ms, each an ensemble of ``ensemble`` perturbed copies (``explicit``, ``implicit``: other law names,
    e.g. SMC-RSSI-robust and SMC-RSSI-implicit-robust). ``base_ratio``: the base encoder's quantum over the
    cell's joint encoders' (0: an exact base reading; None: the same encoder). ``base_filter``: which law's
    runs read the base through :mod:`obm_control.base_filter`: ``none``, ``implicit`` (the 10 ms law's) or
    ``both``.

    Returns ``{"cells": [{problem, oscillation, config, explicit: row, implicit: row, rmse_ratio,
    chatter_ratio}], "max_rmse_ratio", "max_chatter_ratio", ...}``; ``rmse_ratio`` is the implicit law's
    ensemble median over the explicit law's, ``chatter_ratio`` the larger over the joints of the medians of
    ``tau_hf_rms`` (implicit / explicit)."""
    if base_filter not in BASE_FILTER_CHOICES:
        raise ValueError(f"base_filter {base_filter!r}: allowed: {', '.join(BASE_FILTER_CHOICES)}")
    jobs = [job(p, o, law, Ts, res, tls, config=label,
                base_resolution_deg=None if base_ratio is None else base_ratio * res,
                base_filter=base_filter == "both" or (base_filter == "implicit" and law == implicit))
            for p in PROBLEMS for o in OSCILLATIONS for label, res, tls in IMPLICIT_CONFIGS
            for law, Ts in ((explicit, SMC_TS), (implicit, IMPLICIT_TS))]
    rows = _ensemble_rows(jobs, processes, ensemble)
    cells = []
    for ex, im in zip(rows[0::2], rows[1::2]):
        ce, ci = _chatter(ex), _chatter(im)
        cells.append({"problem": ex["problem"], "oscillation": ex["oscillation"], "config": ex["config"],
                      "explicit": ex, "implicit": im, "rmse_ratio": _rmse(im) / _rmse(ex),
                      "chatter_ratio": max(a / b for a, b in zip(ci, ce)) if ce and ci else None})
    return {"cells": cells, "ensemble_n": ensemble, "explicit": explicit, "implicit": implicit,
            "base_encoder_ratio": base_ratio, "base_filter": base_filter,
            "explicit_Ts": SMC_TS, "implicit_Ts": IMPLICIT_TS,
            "hf_cutoff_hz": HF_CUTOFF_HZ,
            "max_rmse_ratio": max(c["rmse_ratio"] for c in cells),
            "max_chatter_ratio": max(c["chatter_ratio"] for c in cells if c["chatter_ratio"] is not None)}


def implicit_sweep(processes: int | None = None, ensemble: int = 16, problem: str = "attitude_global",
                   oscillation: str = "double", periods=SWEEP_TS, configs=IMPLICIT_CONFIGS) -> dict:
    """Error and chatter against Ts for both laws (explicit beyond its admissible period run anyway, flagged)
    on one cell and :data:`IMPLICIT_CONFIGS`; ``slopes``: the least-squares slope of log RMSE (ensemble
    median) against log Ts per law and config over the periods where the law tracks (RMSE < 5 unit)."""
    limit = sampling_period_limit(load_parameter_set("nominal"))
    jobs = [job(problem, oscillation, law, Ts, res, tls, check_Ts=False, config=label)
            for label, res, tls in configs for law in ("SMC-RSSI", IMPLICIT) for Ts in periods]
    rows = _ensemble_rows(jobs, processes, ensemble)
    for r in rows:
        r["admissible"] = r["controller"] == IMPLICIT or r["Ts"] < limit
    slopes = {}
    for label, _, _ in configs:
        for law in ("SMC-RSSI", IMPLICIT):
            pts = [(r["Ts"], _rmse(r)) for r in rows if r["config"] == label and r["controller"] == law
                   and _rmse(r) == _rmse(r) and _rmse(r) < 5.0]
            if len(pts) >= 2:
                x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
                slopes[f"{law}_{label}"] = float(np.polyfit(x, y, 1)[0])
    return {"problem": problem, "oscillation": oscillation, "rows": rows, "slopes": slopes, "ensemble_n": ensemble,
            "sampling_period_limit": limit, "hf_cutoff_hz": HF_CUTOFF_HZ, "configs": [c[0] for c in configs]}


def format_implicit_table(result: dict) -> str:
    def iv(r):
        if r.get("rmse_median") is None:
            return f"{r['rmse']:.4f}"
        return f"{r['rmse_median']:.4f} [{r['rmse_p05']:.4f}-{r['rmse_p95']:.4f}]"
    lines = [f"{'problem':16s} {'oscillation':14s} {'config':17s} {'explicit 1 ms RMSE':>27s} {'chatter':>17s} "
             f"{'implicit 10 ms RMSE':>27s} {'chatter':>17s} {'ratio':>5s} {'chat.':>5s}"]
    for c in result["cells"]:
        ex, im = c["explicit"], c["implicit"]
        ce, ci = _chatter(ex) or [np.nan] * 2, _chatter(im) or [np.nan] * 2
        lines.append(f"{c['problem']:16s} {c['oscillation']:14s} {c['config']:17s} {iv(ex):>27s} "
                     f"{ce[0]:8.2e},{ce[1]:8.2e} {iv(im):>27s} {ci[0]:8.2e},{ci[1]:8.2e} {c['rmse_ratio']:5.2f} "
                     f"{c['chatter_ratio']:5.2f}")
    lines.append(f"max RMSE ratio {result['max_rmse_ratio']:.3f}, max chatter ratio {result['max_chatter_ratio']:.3f} "
                 f"(ensemble medians of {result['ensemble_n']}; RMSE deg / mm for position; chatter N m above "
                 f"{result['hf_cutoff_hz']:g} Hz, joints 1, 2)")
    if result.get("base_encoder_ratio") is not None:
        lines.append(f"base encoder quantum {result['base_encoder_ratio']:g} x the joint encoders' in every cell")
    return "\n".join(lines)


def format_implicit_sweep(result: dict) -> str:
    lines = [f"{'law':18s} {'config':17s} {'Ts ms':>6s} {'RMSE median [p05-p95]':>30s} {'chatter 1':>9s} "
             f"{'chatter 2':>9s} admissible"]
    for r in result["rows"]:
        ch = _chatter(r) or [np.nan] * 2
        iv = (f"{r['rmse_median']:.4f} [{r['rmse_p05']:.4f}-{r['rmse_p95']:.4f}]" if r.get("rmse_median") is not None
              else f"{r['rmse']:.4g}")
        lines.append(f"{r['controller']:18s} {r['config']:17s} {1e3 * r['Ts']:6.1f} {iv:>30s} {ch[0]:9.2e} "
                     f"{ch[1]:9.2e} {r['admissible']}")
    lines.append("log-log slopes of RMSE against Ts: " + ", ".join(f"{k} {v:.2f}" for k, v in result["slopes"].items()))
    return "\n".join(lines)


def plot_implicit_sweep(result: dict, directory) -> list[str]:
    from pathlib import Path

    import matplotlib.pyplot as plt
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
    for label in result.get("configs", [c[0] for c in IMPLICIT_CONFIGS]):
        for law, mk in (("SMC-RSSI", "o--"), (IMPLICIT, "s-")):
            rows = [r for r in result["rows"] if r["config"] == label and r["controller"] == law]
            ts = np.array([1e3 * r["Ts"] for r in rows])
            y = np.array([_rmse(r) for r in rows], dtype=float)
            ok = np.isfinite(y) & (y < 5.0)
            lo = np.array([r.get("rmse_p05") or np.nan for r in rows], dtype=float)
            hi = np.array([r.get("rmse_p95") or np.nan for r in rows], dtype=float)
            h = ax[0].errorbar(ts[ok], y[ok], yerr=[np.nan_to_num(y - lo)[ok], np.nan_to_num(hi - y)[ok]], fmt=mk,
                               capsize=3, label=f"{law} {label}")
            ch = np.array([max(_chatter(r)) if _chatter(r) else np.nan for r in rows])
            ax[1].plot(ts[ok], ch[ok], mk, color=h[0].get_color(), label=f"{law} {label}")
    for a in ax:
        a.set_xscale("log")
        a.set_yscale("log")
        a.axvline(1e3 * result["sampling_period_limit"], color="r", lw=0.8, ls=":", label="explicit Ts limit")
        a.set_xlabel("Ts [ms]")
    ax[0].set_ylabel(f"RMSE [{result['rows'][0]['rmse_unit']}] (median, p05-p95)")
    ax[1].set_ylabel(f"torque rms above {result['hf_cutoff_hz']:g} Hz [N m] (max joint)")
    ax[0].legend(fontsize=6)
    fig.suptitle(f"SMC-RSSI explicit vs implicit against Ts, {result['problem']} {result['oscillation']}")
    fig.tight_layout()
    path = out / "smc_implicit_sampling.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [str(path)]


# ---------------------------------------------------------------- tables and plots
def format_table_6_3(result: dict) -> str:
    cols = list(TABLE_COLUMNS)
    lines = [f"{'problem':16s} {'oscillation':14s} " + " ".join(f"{c:>26s}" for c in cols)]
    cells = {(c["problem"], c["oscillation"], c["column"]): c for c in result["cells"]}
    for p in PROBLEMS:
        for o in OSCILLATIONS:
            unit = cells[(p, o, cols[0])]["rmse_unit"] or cells[(p, o, cols[-1])]["rmse_unit"]
            lines.append(f"{p:16s} {o:14s} " + " ".join(f"{cells[(p, o, c)]['rmse']:26.4f}" for c in cols)
                         + f"  {unit}")
    lines.append("RMSE over 16-20 s (attitude: deg, both links; position: mm). SMC at Ts = 1 ms, K2j at 10 ms; "
                 "the SMC 0.18 deg column runs with 5x the motor torque limits (study setting).")
    return "\n".join(lines)


def format_rows(rows, extra=()) -> str:
    head = f"{'problem':16s} {'controller':16s} {'Ts ms':>6s} {'enc deg':>8s} {'tau x':>5s} {'RMSE':>9s} {'unit':4s} " \
           f"{'peak tau1':>9s} {'peak tau2':>9s} {'hf rms 1':>9s} {'hf rms 2':>9s}" + "".join(f" {e:>10s}" for e in extra)
    lines = [head]
    for r in rows:
        pk, hf = r.get("peak_torque") or [np.nan] * 2, r.get("tau_hf_rms") or [np.nan] * 2
        lines.append(f"{r.get('problem', ''):16s} {r['controller']:16s} {1e3 * r['Ts']:6.1f} {r['resolution_deg']:8.4f} "
                     f"{r['torque_limit_scale']:5.1f} {r['rmse']:9.4f} {r['rmse_unit']:4s} {pk[0]:9.4f} {pk[1]:9.4f} "
                     f"{hf[0]:9.2e} {hf[1]:9.2e}" + "".join(f" {_fmt(r.get(e, '')):>10s}" for e in extra))
    return "\n".join(lines)


def _fmt(v) -> str:
    return f"{v:.4f}" if isinstance(v, float) else str(v)


def plot_table_6_3(result: dict, directory) -> list[str]:
    from pathlib import Path

    import matplotlib.pyplot as plt
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    cells = {(c["problem"], c["oscillation"], c["column"]): c for c in result["cells"]}
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    cols = list(TABLE_COLUMNS)
    x = np.arange(len(OSCILLATIONS))
    for ax, p in zip(axes, PROBLEMS):
        for i, c in enumerate(cols):
            ax.bar(x + (i - 1.5) * 0.2, [cells[(p, o, c)]["rmse"] for o in OSCILLATIONS], 0.2, label=c)
        ax.set_xticks(x, OSCILLATIONS)
        ax.set_yscale("log")
        ax.set_title(p)
        ax.set_ylabel("RMSE [" + cells[(p, OSCILLATIONS[0], cols[-1])]["rmse_unit"] + "]")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    path = out / "smc_table_6_3.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [str(path)]


def plot_compare(result: dict, directory) -> list[str]:
    from pathlib import Path

    import matplotlib.pyplot as plt
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for res in (FINE, COARSE):
        logs = [lg for lg in result["logs"] if lg["resolution_deg"] == res and lg.get("t")]
        fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
        for lg in logs:
            t, e, tau = np.array(lg["t"]), np.array(lg["e"]), np.array(lg["tau"])
            ax[0].plot(t, np.rad2deg(e[:, 0]) if e.ndim == 2 else 1e3 * e, lw=0.8, label=lg["controller"])
            ax[1].plot(t, tau[:, 0], lw=0.6, label=lg["controller"])
            ax[2].plot(t, tau[:, 1], lw=0.6, label=lg["controller"])
        ax[0].set_ylabel("e1 [deg]")
        ax[0].set_ylim(-2, 2)
        ax[1].set_ylabel("tau1 [N m]")
        ax[2].set_ylabel("tau2 [N m]")
        ax[2].set_xlabel("t [s]")
        ax[0].legend()
        fig.suptitle(f"SMC-I vs SMC-RSSI, {result['problem']} {result['oscillation']}, encoder {res} deg")
        fig.tight_layout()
        paths.append(out / f"smc_compare_smci_{str(res).replace('.', 'p')}deg.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return [str(p) for p in paths]


def plot_resolution(result: dict, directory) -> list[str]:
    from pathlib import Path

    import matplotlib.pyplot as plt
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(1, 2, figsize=(12, 4))
    for res, tls in ((FINE, 1.0), (COARSE, 5.0)):
        rows = [r for r in result["sampling"] if r["resolution_deg"] == res]
        ax[0].semilogy([1e3 * r["Ts"] for r in rows], [r["rmse"] for r in rows], "o-", label=f"{res} deg, {tls:g}x torque")
        ax[1].semilogy([1e3 * r["Ts"] for r in rows], [max(r.get("tau_hf_rms") or [np.nan]) for r in rows], "o-",
                       label=f"{res} deg")
    for a in ax:
        a.axvline(1e3 * result["sampling_period_limit"], color="r", lw=0.8, ls="--", label="admissible Ts limit")
        a.set_xlabel("Ts [ms]")
        a.legend(fontsize=8)
    ax[0].set_ylabel("RMSE [deg] (attitude_global)")
    ax[1].set_ylabel(f"torque rms above {HF_CUTOFF_HZ:g} Hz [N m]")
    fig.suptitle("SMC-RSSI sampling-period sensitivity")
    fig.tight_layout()
    path = out / "smc_sampling.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [str(path)]


def timed(fn, *a, **kw):
    """(result, wall seconds) of a study call."""
    t0 = time.perf_counter()
    res = fn(*a, **kw)
    return res, time.perf_counter() - t0
