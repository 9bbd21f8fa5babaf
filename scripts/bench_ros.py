"""ROS graph benchmarks (merged into scripts/bench.py): lockstep real-time factors per executor and
layout, and a 60 s real-time run (deadline misses, command latency, tick jitter)."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path


def _run(tmp: Path, name: str, **kw) -> dict:
    from obm_control.graph import run_graph
    return run_graph(bag=str(tmp / f"{name}.mcap"), domain_id=90 + os.getpid() % 10, **kw)


def bench(realtime_s: float = 60.0) -> dict:
    out = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for ex, duration in (("events", None), ("single", None), ("multi", 2.0)):   # multi is ~100x slower
            m = _run(tmp, f"lock-{ex}", executor=ex, duration=duration)
            out[f"ros_lockstep_single_process_{ex}_rtf"] = m["real_time_factor"]
        out["ros_lockstep_single_process_rtf"] = out["ros_lockstep_single_process_events_rtf"]
        m = _run(tmp, "lock-mp", layout="multi-process")
        out["ros_lockstep_multi_process_rtf"] = m["real_time_factor"]
        m = _run(tmp, "rt", mode="realtime", duration=realtime_s)
        out.update(ros_realtime_duration_s=realtime_s, ros_realtime_deadline_misses=m["deadline_misses"],
                   ros_realtime_latency_us=m["latency_us"], ros_realtime_tick_jitter_us=m["tick_jitter_us"],
                   ros_realtime_watchdog_trips=m["watchdog_trips"], ros_realtime_rmse=m["rmse"])
    return out


if __name__ == "__main__":
    import json
    import sys
    print(json.dumps(bench(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0)))
