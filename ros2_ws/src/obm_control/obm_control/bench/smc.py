"""Benchmark of the sliding-mode laws (merged into ``obm bench``, section 'smc').

    obm bench smc [--json] [--no-ros] [--quick]

``bench(ros=True, quick=False) -> dict``. Keys (headless: process CPU time where it says so, since the
machine is shared; quick: 2000 steps, 2 repeats, 2 s runs, the 4 table cells of attitude_local /
single, 1 s graph runs):

* ``smc_law_step_us``: one SMC-RSSI sample [µs], process CPU time, mean of 20000, best of 5;
* ``smc_1khz_real_time_factor``: the 20 s default scenario with SMC-RSSI at Ts = 1 ms headless (the
  default engine), median of 5 after a warm run (the runner's ``real_time_factor``: the sample loop);
* ``smc_1khz_real_time_factor_min``: the smallest of those 5;
* ``smc_1khz_real_time_factor_max``: the largest of those 5;
* ``smc_1khz_cpu_real_time_factor``: the median on process CPU time (simulated s / CPU s);
* ``smc_table_6_3_wall_s``: ``obm smc study --table 6.3``'s study in a fresh process, the study call only [s];
* ``smc_1khz_realtime_factor_compiled``: simulated / wall time of whole ``simulate(engine="compiled")``
  calls of the Table 6.3 cell attitude_global / double, SMC-RSSI at Ts = 1 ms, 0.18° encoders, 5×
  torque limits (20 s), in 3 fresh processes × 5 calls after each one's first (quick: 1 × 2, 2 s runs)
  (dict: min, median, max);
* ``smc_1khz_cpu_realtime_factor_compiled``: the same calls on process CPU time (dict: min, median, max);
* ``smc_1khz_realtime_factor_python``: as ``smc_1khz_realtime_factor_compiled`` with ``engine="python"``
  (dict: min, median, max);
* ``smc_1khz_compiled_first_call_s``: the first call of each of those fresh processes (kernels loaded
  from the Numba cache, then the run) [s] (dict: min, median, max).
* ``smc_implicit_10ms_over_explicit_1ms``: SMC-RSSI-implicit at Ts = 10 ms over SMC-RSSI at 1 ms, RMSE
  ensemble medians (16 members; quick: 2 members, attitude_local / single only), the largest over the
  nine Table 6.3 cells × {0.18° 5× torque, 0.18° 1×, 0.0018°} (``obm smc study --implicit``); the bar is 1.3;
* ``smc_implicit_10ms_over_explicit_1ms_by_config``: the same maximum per encoder / torque setting (dict);
* ``smc_implicit_chatter_ratio``: the largest over the same cells and joints of the torque rms above
  20 Hz (members' median) of the implicit law at 10 ms over the explicit law's at 1 ms; the bar is 0.2;
* ``smc_implicit_study_wall_s``: that study's wall time [s].

From fresh ``obm rig`` processes (SMC-RSSI, Ts = 1 ms, 10 s each; not with ``--no-ros``;
null where rclpy is missing):

* ``smc_1khz_lockstep_real_time_factor``: lockstep graph run;
* ``smc_1khz_realtime_deadline_misses``: realtime run: samples whose command came too late;
* ``smc_1khz_realtime_samples``: samples logged in the realtime run;
* ``smc_1khz_realtime_latency_us``: command latency of the realtime run (dict: p50, p99, max) [µs];
  null when no command answered its own sample (on a loaded machine at 1 kHz every one can be late);
* ``smc_1khz_realtime_tick_lateness_us``: how late the plant's sampling thread woke (dict: p50, p99,
  max) [µs] (the plant's ``tick_lateness_us``; this key was ``smc_1khz_realtime_tick_jitter_us``); null
  when no wake-up was measured;
* ``smc_1khz_realtime_watchdog_trips``: watchdog trips in the realtime run.
"""
from __future__ import annotations

import os
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .common import (all_null, engine_runs, missing_module, quantiles, ros_domain, ros_graph_lock, section_entry,
                     spread)

PROG = "obm bench smc"


def law_step_us(n_steps: int = 20000, repeats: int = 5) -> float:
    from obm_control.laws import Observation
    from obm_control.laws.smc import SmcLaw, load_parameter_set
    from obm_plant.params import load_rig_params
    law = SmcLaw(load_parameter_set("nominal"), load_rig_params(), Ts=0.001)
    obs = Observation(t=0.0, q=np.array([0.1, 0.2]), dq=np.array([0.01, -0.02]), qb=0.05, dqb=0.0,
                      r=np.array([0.11, 0.19]), dr=np.zeros(2), ddr=np.zeros(2), e=np.array([0.01, -0.01]),
                      Ts=0.001, problem="attitude_global")
    law.reset(obs)
    law.step(obs)                                        # JIT cache load
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()          # CPU time: on a shared machine wall time counts the other jobs
        for _ in range(n_steps):
            law.step(obs)
        best = min(best, (time.process_time() - t0) / n_steps * 1e6)
    return best


def headless_rtf(repeats: int = 5, duration: float | None = None) -> tuple[list[float], list[float]]:
    """Wall-clock real-time factors (the runner's) and CPU-time ones (simulated s / process CPU s of the
    whole simulate call: what an unloaded core gives on a shared machine)."""
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    sc = load_scenario(None, controller="SMC-RSSI", Ts=0.001, duration=duration)
    simulate(scenario=sc)
    wall, cpu = [], []
    for _ in range(repeats):
        c0 = time.process_time()
        wall.append(simulate(scenario=sc).metrics["real_time_factor"])
        cpu.append(sc.duration / (time.process_time() - c0))
    return wall, cpu


def table_wall_s(quick: bool = False) -> float:
    cut = ("import obm_control.smc_study as s\ns.PROBLEMS, s.OSCILLATIONS = s.PROBLEMS[:1], s.OSCILLATIONS[:1]\n"
           if quick else "")                          # quick: one problem x one oscillation (4 cells)
    code = (f"import time\n{cut}from obm_control.smc_study import table_6_3\nt0 = time.perf_counter()\n"
            "table_6_3()\nprint(time.perf_counter() - t0)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(p.stdout.strip().splitlines()[-1])


def _rig(tmp: Path, name: str, *args: str) -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=ros_domain())
    with ros_graph_lock():
        p = subprocess.run([sys.executable, "-m", "obm_control.apps.rig", "--bag", str(tmp / f"{name}.mcap"), "--json",
                            "--controller", "SMC-RSSI", "--sampling-period", "0.001", *args],
                           capture_output=True, text=True, env=env)
    if p.returncode != 0:
        raise RuntimeError(f"obm rig {' '.join(args)} failed ({p.returncode}): {p.stderr.strip()[-2000:]}")
    return json.loads(p.stdout)


ROS_KEYS = ("smc_1khz_lockstep_real_time_factor", "smc_1khz_realtime_deadline_misses", "smc_1khz_realtime_samples",
            "smc_1khz_realtime_latency_us", "smc_1khz_realtime_tick_lateness_us", "smc_1khz_realtime_watchdog_trips")


#: the Table 6.3 cell of the engine figures (column SMC-RSSI_0.18deg_5xTorque)
TABLE_CELL = ("attitude_global_double", {"controller": "SMC-RSSI", "Ts": 0.001, "resolution_deg": 0.18,
                                         "torque_limit_scale": 5.0})


def engine_figures(quick: bool = False) -> dict:
    """The ``smc_1khz_*_compiled`` / ``_python`` keys (fresh processes, :func:`.common.engine_runs`)."""
    name, kw = TABLE_CELL
    kw = dict(kw, duration=2.0) if quick else kw
    procs, reps = (1, 2) if quick else (3, 5)
    comp = engine_runs(name, kw, "compiled", procs, reps)
    py = engine_runs(name, kw, "python", procs, reps)
    return {"smc_1khz_realtime_factor_compiled": spread(comp["rtf"]),
            "smc_1khz_cpu_realtime_factor_compiled": spread(comp["cpu_rtf"]),
            "smc_1khz_realtime_factor_python": spread(py["rtf"]),
            "smc_1khz_compiled_first_call_s": spread(comp["first_s"])}


def implicit_figures(quick: bool = False) -> dict:
    """The ``smc_implicit_*`` keys (:func:`obm_control.smc_study.implicit_table`)."""
    import obm_control.smc_study as s
    saved = s.PROBLEMS, s.OSCILLATIONS
    if quick:
        s.PROBLEMS, s.OSCILLATIONS = s.PROBLEMS[:1], s.OSCILLATIONS[:1]
    try:
        t0 = time.perf_counter()
        res = s.implicit_table(ensemble=2 if quick else 16)
        wall = time.perf_counter() - t0
    finally:
        s.PROBLEMS, s.OSCILLATIONS = saved
    by = {}
    for c in res["cells"]:
        by[c["config"]] = max(by.get(c["config"], 0.0), c["rmse_ratio"])
    return {"smc_implicit_10ms_over_explicit_1ms": res["max_rmse_ratio"],
            "smc_implicit_10ms_over_explicit_1ms_by_config": by,
            "smc_implicit_chatter_ratio": res["max_chatter_ratio"], "smc_implicit_study_wall_s": wall}


def bench(ros: bool = True, quick: bool = False) -> dict:
    rtf, cpu = headless_rtf(2 if quick else 5, 2.0 if quick else None)
    out = {"smc_law_step_us": law_step_us(2000, 2) if quick else law_step_us(),
           "smc_1khz_real_time_factor": statistics.median(rtf),
           "smc_1khz_real_time_factor_min": min(rtf), "smc_1khz_real_time_factor_max": max(rtf),
           "smc_1khz_cpu_real_time_factor": statistics.median(cpu),
           "smc_table_6_3_wall_s": table_wall_s(quick), **engine_figures(quick), **implicit_figures(quick)}
    if not ros:
        return out
    reason = missing_module("rclpy")
    if reason:
        out.update(all_null(__doc__, reason, ROS_KEYS))
        return out
    duration = "1" if quick else "10"
    with tempfile.TemporaryDirectory() as d:
        m = _rig(Path(d), "lock", "--duration", duration)
        out["smc_1khz_lockstep_real_time_factor"] = m["real_time_factor"]
        m = _rig(Path(d), "rt", "--mode", "realtime", "--duration", duration)
    reasons = {}
    out.update(smc_1khz_realtime_deadline_misses=m["deadline_misses"], smc_1khz_realtime_samples=m["samples"],
               smc_1khz_realtime_latency_us=quantiles(m["latency_us"], "smc_1khz_realtime_latency_us", reasons,
                                                      "command latency (no command answered its own sample)"),
               smc_1khz_realtime_tick_lateness_us=quantiles(m["tick_lateness_us"], "smc_1khz_realtime_tick_lateness_us",
                                                            reasons, "tick lateness"),
               smc_1khz_realtime_watchdog_trips=m["watchdog_trips"])
    if reasons:
        out["null_reasons"] = reasons
    return out


def _arguments(ap) -> None:
    ap.add_argument("--no-ros", action="store_true", help="headless figures only (no ROS graph runs)")


parser, main = section_entry(PROG, __doc__, bench, _arguments, lambda args: {"ros": not args.no_ros})


if __name__ == "__main__":
    sys.exit(main())
