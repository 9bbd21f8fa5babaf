#!/usr/bin/env python3
"""Whose overruns? A realtime rig run beside the host probe, each overrun matched to a host stall.

    scripts/rt_attribution.py [--runs N] [--duration S] [--probe-priority P] [--json] [-- run_rig args]

Each run is a fresh ``run_rig.py --mode realtime`` process (default scenario, recording) with the
plant's per-wake-up trace (``lateness_trace``), and beside it ``host_jitter.py`` (a bare
absolute-deadline loop, SCHED_FIFO ``--probe-priority`` where allowed). A rig overrun (a wake-up a
period or more late) whose late interval overlaps a probe wake-up at least ``HOST_STALL`` late is
the host's: the bare loop, with no work and top priority, was stalled at the same moment, so no
code in the rig could have taken that sample. The rest are the rig's own. Prints one line (or JSON
object) per run and the min / median / max over the runs.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
HOST_STALL = 5e-3        # a probe wake-up this late marks a host stall [s]


def attribute(trace: np.ndarray, probe_late: list, Ts: float) -> dict:
    """Split the overruns of a plant trace (rows: wake time [s], lateness [us]) into host and rig.

    Returns the overrun count (sample instants skipped), those overlapping a host stall and the rest.
    """
    stalls = [(t - x * 1e-6, t) for t, x in probe_late if x * 1e-6 >= HOST_STALL]
    total = host = 0
    for t, late_us in trace:
        skipped = int(np.floor(late_us * 1e-6 / Ts + 1e-9))
        if skipped <= 0:
            continue
        total += skipped
        a, b = t - late_us * 1e-6, t
        if any(a < s1 and s0 < b for s0, s1 in stalls):
            host += skipped
    return {"overruns_in_trace": total, "overruns_host": host, "overruns_rig": total - host}


def one_run(i: int, duration: float, probe_priority: int, rig_args: list, tmp: Path) -> dict:
    params = yaml.safe_load((ROOT / "config/nodes/rig.yaml").read_text())
    trace = tmp / f"trace{i}.npy"
    params.setdefault("plant_node", {}).setdefault("ros__parameters", {})["lateness_trace"] = str(trace)
    pfile = tmp / f"params{i}.yaml"
    pfile.write_text(yaml.safe_dump(params))
    probe_out = tmp / f"probe{i}.json"
    probe = subprocess.Popen([sys.executable, str(ROOT / "scripts/host_jitter.py"), "--duration", str(duration + 12),
                              "--priority", str(probe_priority), "--out", str(probe_out)], stdout=subprocess.DEVNULL)
    try:
        rig = subprocess.run([sys.executable, str(ROOT / "scripts/run_rig.py"), "--mode", "realtime", "--duration",
                              str(duration), "--json", "--bag", str(tmp / f"run{i}.mcap"), "--params", str(pfile),
                              *rig_args], capture_output=True, text=True, check=False)
    finally:
        probe.wait()
    if rig.returncode != 0:
        raise SystemExit(f"run_rig.py failed ({rig.returncode}): {rig.stderr.strip().splitlines()[-1:]}")
    m = json.loads(rig.stdout)
    p = json.loads(probe_out.read_text())
    a = attribute(np.load(trace), p["late"], 0.01)
    comp = m["completeness"]["/obm/ground_truth"]
    (tmp / f"run{i}.mcap").unlink(missing_ok=True)
    return {"overruns": m["overruns"], **a, "samples_recorded": comp["recorded"], "samples_expected": comp["expected"],
            "latency_p99_us": m["latency_us"]["p99"], "tick_lateness_p99_us": m["tick_lateness_us"]["p99"],
            "clock_offset_us": m["clock_offset_us"], "rmse_deg": m["rmse"],
            "probe_stalls": p["stalls"], "probe_max_ms": p["lateness_us"]["max"] / 1e3, "probe_fifo": p["sched_fifo"],
            "metrics": {k: m[k] for k in ("latency_us", "tick_lateness_us", "deadline_misses", "watchdog_trips",
                                          "samples_expected", "completeness")}}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    rig_args = argv[argv.index("--") + 1:] if "--" in argv else []
    argv = argv[: argv.index("--")] if "--" in argv else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--probe-priority", type=int, default=30, help="SCHED_FIFO priority of the probe (0: none)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.runs):
            r = one_run(i, args.duration, args.probe_priority, rig_args, Path(tmp))
            rows.append(r)
            if not args.json:
                print(f"run {i + 1}: overruns {r['overruns']} (host {r['overruns_host']}, rig {r['overruns_rig']}), "
                      f"samples {r['samples_recorded']}/{r['samples_expected']}, latency p99 {r['latency_p99_us']:.0f} us, "
                      f"tick p99 {r['tick_lateness_p99_us']:.0f} us, |sim-wall| {abs(r['clock_offset_us']):.0f} us, "
                      f"rmse {r['rmse_deg']:.4f} deg; probe: {r['probe_stalls']} stalls, max {r['probe_max_ms']:.1f} ms",
                      flush=True)
    keys = ("overruns", "overruns_host", "overruns_rig", "latency_p99_us", "tick_lateness_p99_us", "rmse_deg",
            "probe_stalls")
    summary = {k: [min(r[k] for r in rows), statistics.median(r[k] for r in rows), max(r[k] for r in rows)]
               for k in keys}
    if args.json:
        print(json.dumps({"runs": rows, "min_median_max": summary}))
    else:
        for k, (lo, med, hi) in summary.items():
            print(f"{k:22s} min {lo:.4g}  median {med:.4g}  max {hi:.4g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
