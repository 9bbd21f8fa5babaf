"""ROS graph benchmarks (merged into scripts/bench.py): lockstep real-time factors per executor and
layout, and a 60 s real-time run (overruns, split into the host's and the rig's by the bare-loop
probe of scripts/rt_attribution.py, command latency, tick lateness, samples, RMSE over lockstep).

Each figure comes from a fresh ``scripts/run_rig.py --json`` process, as a user runs it (inside one
long-lived benchmark process earlier runs' threads and DDS participants slow later ones down).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

RUN_RIG = Path(__file__).resolve().parent / "run_rig.py"


def _run(tmp: Path, name: str, *args: str) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(90 + os.getpid() % 10), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    p = subprocess.run([sys.executable, str(RUN_RIG), "--bag", str(tmp / f"{name}.mcap"), "--json", *args],
                       capture_output=True, text=True, env=env, check=True)
    return json.loads(p.stdout)


def bench(realtime_s: float = 60.0) -> dict:
    out = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for ex, extra in (("events", ()), ("single", ()), ("multi", ("--duration", "2"))):   # multi: ~100x slower
            m = _run(tmp, f"lock-{ex}", "--executor", ex, *extra)
            out[f"ros_lockstep_single_process_{ex}_rtf"] = m["real_time_factor"]
        out["ros_lockstep_single_process_rtf"] = out["ros_lockstep_single_process_events_rtf"]
        m = _run(tmp, "lock-mp", "--layout", "multi-process")
        out["ros_lockstep_multi_process_rtf"] = m["real_time_factor"]
        out.update(realtime(tmp, realtime_s))
        # the configuration that holds the clock on a loaded machine (docs/rig.md): one process per
        # node, SCHED_FIFO (silently the default policy where CAP_SYS_NICE is missing)
        fifo = realtime(tmp, realtime_s, 20.0, "--layout", "multi-process", "--realtime-priority", "10",
                        tag="rt-fifo-mp")
        out.update({k.replace("ros_realtime_", "ros_realtime_fifo_mp_"): v for k, v in fifo.items()})
    return out


def realtime(tmp: Path, duration: float = 60.0, rmse_duration: float = 20.0, *extra: str, tag: str = "rt") -> dict:
    """Issue 11's realtime figures: a recorded ``duration`` run (overruns, latency, tick lateness,
    samples expected/recorded, final |sim - wall|) and a ``rmse_duration`` realtime run's RMSE over
    the lockstep run's (PID, default scenario). ``extra``: run_rig.py options (e.g. --layout)."""
    from rt_attribution import one_run          # beside the host probe: whose overruns they are
    env_domain = ["--domain-id", str(90 + os.getpid() % 10)]
    a = one_run(0, duration, 30, [*env_domain, *extra], tmp)
    m = a["metrics"]
    rt20 = _run(tmp, f"{tag}-rmse", "--mode", "realtime", "--duration", str(rmse_duration), *extra)
    lock20 = _run(tmp, f"{tag}-lock-rmse", "--duration", str(rmse_duration))
    return dict(ros_realtime_duration_s=duration, ros_realtime_overruns=a["overruns"],
                ros_realtime_overruns_host=a["overruns_host"], ros_realtime_overruns_rig=a["overruns_rig"],
                ros_realtime_host_probe_stalls=a["probe_stalls"],
                ros_realtime_deadline_misses=m["deadline_misses"], ros_realtime_latency_us=m["latency_us"],
                ros_realtime_tick_lateness_us=m["tick_lateness_us"],
                ros_realtime_samples_expected=m["samples_expected"],
                ros_realtime_samples_recorded=m["completeness"]["/obm/joint_states"]["recorded"],
                ros_realtime_clock_offset_us=a["clock_offset_us"], ros_realtime_watchdog_trips=m["watchdog_trips"],
                ros_realtime_rmse=rt20["rmse"],
                ros_realtime_rmse_over_lockstep=rt20["rmse"] / lock20["rmse"] if lock20["rmse"] > 0 else None)


if __name__ == "__main__":
    print(json.dumps(bench(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0)))
