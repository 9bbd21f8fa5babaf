#!/usr/bin/env python3
"""Benchmarks of the project (each figure measured in this one run).

    scripts/bench.py [--json] [--skip SECTION ...]

Sections: headless (real-time factor of the 20 s default scenario, 100-scenario batch, integrator
error against a 10x finer reference), and, where present, hinf, estimation, ros and smc
(scripts/bench_hinf.py, scripts/bench_estimation.py, scripts/bench_ros.py, scripts/bench_smc.py, each a
``bench() -> dict``).
"""
from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def bench_headless() -> dict:
    from obm_control.batch import run_batch
    from obm_control.convergence import closed_loop_error, step_error
    from obm_control.runner import simulate
    from obm_control.scenario import load_scenario

    sc = load_scenario(None)
    simulate(scenario=sc)                                   # warm (JIT cache, imports)
    rtf = max(simulate(scenario=sc).metrics["real_time_factor"] for _ in range(5))
    scenarios = [load_scenario(f"{p}_{o}", payload_width_mm=w)
                 for p in ("attitude_local", "attitude_global", "position_global")
                 for o in ("single", "double", "bretschneider") for w in range(11)]
    scenarios.append(sc)
    t0 = time.perf_counter()
    run_batch(scenarios)
    batch = time.perf_counter() - t0
    t0 = time.perf_counter()
    run_batch(scenarios[:20], processes=1)
    serial = (time.perf_counter() - t0) * len(scenarios) / 20
    return {
        "headless_real_time_factor": rtf,
        "batch100_wall_s": batch,
        "batch100_serial_estimate_s": serial,
        "integrator_substeps": sc.substeps,
        "integrator_max_error_rad": closed_loop_error(sc, sc.substeps, 10),
        "integrator_step_error_rad": step_error(sc, sc.substeps, 10),
    }


SECTIONS = {"headless": bench_headless}
OPTIONAL = {"hinf": "bench_hinf", "estimation": "bench_estimation", "ros": "bench_ros", "smc": "bench_smc",
            "mu": "bench_mu"}   # mu: one D-K design + 36 muc values (minutes; --skip mu)
OPTIONAL["campaign"] = "bench_campaign"     # scripts/bench_campaign.py: robust campaign, pool vs Dask


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="obm benchmarks")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--skip", nargs="*", default=[], help="sections to skip")
    args = ap.parse_args(argv)
    out = {}
    for name, fn in SECTIONS.items():
        if name not in args.skip:
            out.update(fn())
    for name, module in OPTIONAL.items():
        if name in args.skip:
            continue
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
            continue
        out.update(mod.bench())
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k:40s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
