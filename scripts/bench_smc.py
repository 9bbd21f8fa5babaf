#!/usr/bin/env python3
"""Benchmark of the sliding-mode issue (merged into scripts/bench.py, section 'smc').

    scripts/bench_smc.py [--json] [--no-ros]

Keys: ``smc_law_step_us`` (one SMC-RSSI sample, process CPU time, mean of 20000, best of 5), ``smc_1khz_real_time_factor``
(the 20 s default scenario with SMC-RSSI at Ts = 1 ms headless, median of 5 after a warm run; with
``_min``/``_max``; ``smc_1khz_cpu_real_time_factor`` the same on process CPU time), ``smc_table_6_3_wall_s`` (scripts/smc_study.py --table 6.3 in a fresh process, the
study call only), and from fresh ``scripts/run_rig.py`` processes the 1 kHz graph figures
``smc_1khz_lockstep_real_time_factor`` (10 s) and the 1 kHz realtime run's deadline misses and latency
(``smc_1khz_realtime_*``, 10 s).
"""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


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


def headless_rtf(repeats: int = 5) -> tuple[list[float], list[float]]:
    """Wall-clock real-time factors (the runner's) and CPU-time ones (simulated s / process CPU s of the
    whole simulate call: what an unloaded core gives on a shared machine)."""
    from obm_control.runner import simulate
    from obm_control.scenario import load_scenario
    sc = load_scenario(None, controller="SMC-RSSI", Ts=0.001)
    simulate(scenario=sc)
    wall, cpu = [], []
    for _ in range(repeats):
        c0 = time.process_time()
        wall.append(simulate(scenario=sc).metrics["real_time_factor"])
        cpu.append(sc.duration / (time.process_time() - c0))
    return wall, cpu


def table_wall_s() -> float:
    code = ("import time\nfrom obm_control.smc_study import table_6_3\nt0 = time.perf_counter()\ntable_6_3()\n"
            "print(time.perf_counter() - t0)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(p.stdout.strip().splitlines()[-1])


def _rig(tmp: Path, name: str, *args: str) -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", str(90 + os.getpid() % 10))
    p = subprocess.run([sys.executable, str(HERE / "run_rig.py"), "--bag", str(tmp / f"{name}.mcap"), "--json",
                        "--controller", "SMC-RSSI", "--sampling-period", "0.001", *args],
                       capture_output=True, text=True, env=env, check=True)
    return json.loads(p.stdout)


def bench(ros: bool = True) -> dict:
    rtf, cpu = headless_rtf()
    out = {"smc_law_step_us": law_step_us(),
           "smc_1khz_real_time_factor": statistics.median(rtf),
           "smc_1khz_real_time_factor_min": min(rtf), "smc_1khz_real_time_factor_max": max(rtf),
           "smc_1khz_cpu_real_time_factor": statistics.median(cpu),
           "smc_table_6_3_wall_s": table_wall_s()}
    if ros:
        with tempfile.TemporaryDirectory() as d:
            m = _rig(Path(d), "lock", "--duration", "10")
            out["smc_1khz_lockstep_real_time_factor"] = m["real_time_factor"]
            m = _rig(Path(d), "rt", "--mode", "realtime", "--duration", "10")
            out.update(smc_1khz_realtime_deadline_misses=m["deadline_misses"],
                       smc_1khz_realtime_samples=m["samples"], smc_1khz_realtime_latency_us=m["latency_us"],
                       smc_1khz_realtime_tick_jitter_us=m["tick_jitter_us"],
                       smc_1khz_realtime_watchdog_trips=m["watchdog_trips"])
    return out


if __name__ == "__main__":
    res = bench(ros="--no-ros" not in sys.argv[1:])
    if "--json" in sys.argv[1:]:
        print(json.dumps(res, indent=1))
    else:
        for k, v in res.items():
            print(f"{k:40s} {v}")
