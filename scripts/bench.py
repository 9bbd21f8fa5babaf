#!/usr/bin/env python3
"""Benchmarks of the project (each figure measured in this one run).

    scripts/bench.py [--json] [--quick] [--skip SECTION ...] [--jobs N]

Sections, each run in a fresh process of its own: headless (below), hinf, estimation, ros, smc, mu,
campaign (scripts/bench_hinf.py, bench_estimation.py, bench_ros.py, bench_smc.py, bench_mu.py,
bench_campaign.py, each a ``bench(quick=False) -> dict`` whose docstring lists its keys). ``mu`` takes
minutes (``--skip mu``). ``--json`` prints one JSON object.

``--quick``: the same keys from tiny sizes (short runs, one or two repeats, small batches and
campaigns, one D–K iteration), for tests/test_bench.py; the figures only show that each benchmark
runs, they are not comparable with a full run's. Quick sections run two at a time (``--jobs``,
default 2 with ``--quick``, else 1). Every ROS graph of the benchmarks runs on one domain
(``ROS_DOMAIN_ID`` from the environment, else 90 + pid % 10) with LOCALHOST discovery, one graph at a
time (a lock file per domain, also across bench.py runs on this machine).

A figure that cannot be measured is null, with its reason under ``null_reasons`` (JSON; printed
beside it otherwise): a section that cannot run here (a module it needs, e.g. rclpy or dask, is
missing) gives null for each of its keys, reason ``cannot run here: module 'X' is missing``; the
keys that can be null otherwise say so below. A section that fails is reported (``bench_errors``),
the others still run, and the exit status is 1. Besides the figures: ``bench_quick`` (bool) and
``bench_section_wall_s`` (wall time per section, including its process start-up).

Keys of the headless section:

* ``headless_real_time_factor``: the runner's ``real_time_factor`` (simulated / wall time of the
  sample loop) of the 20 s default scenario (no ROS, the default engine), best of 5 after a warm run
  (quick: 1);
* ``headless_default_realtime_factor_compiled``: simulated / wall time of whole ``simulate()`` calls
  (rig, law, base stages, engine, metrics) of the 20 s default scenario with ``engine="compiled"``, in
  3 fresh processes × 5 calls after each process's first (quick: 2 × 2) (dict: min, median, max);
* ``headless_default_cpu_realtime_factor_compiled``: the same calls on process CPU time (simulated s /
  CPU s: what an unloaded core gives on a shared machine) (dict: min, median, max);
* ``headless_default_realtime_factor_python``: as ``headless_default_realtime_factor_compiled`` with
  ``engine="python"`` (the per-sample loop) (dict: min, median, max);
* ``headless_compiled_first_call_s``: the first ``simulate()`` call of each of those fresh processes
  (the compiled kernels loaded from the Numba cache, then the run) [s] (dict: min, median, max);
* ``headless_compiled_compile_s``: the first ``simulate()`` call of a fresh process with an empty
  Numba cache (``NUMBA_CACHE_DIR`` a new directory: every kernel of the run compiled) [s];
* ``batch100_wall_s``: wall time of a 100-scenario batch (obm_control.batch, 3 problems × 3
  oscillations × 11 payload widths + the default) on the process pool [s] (quick: 6 of them, scaled
  to 100);
* ``batch100_serial_estimate_s``: the same batch in one process, from 20 of them scaled (quick: 2);
* ``integrator_substeps``: RK4 substeps per sample of the default scenario;
* ``integrator_max_error_rad``: max closed-loop |q − q_ref| against a 10× finer integration [rad]
  (ideal encoders; quick: a 5 s run);
* ``integrator_step_error_rad``: max one-period angle error against the 10× finer step [rad]
  (quick: a 5 s run).
"""
from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

#: section -> module (None: this file); the order of the output
SECTIONS = {"headless": None, "hinf": "bench_hinf", "estimation": "bench_estimation", "ros": "bench_ros",
            "smc": "bench_smc", "mu": "bench_mu", "campaign": "bench_campaign"}
QUICK_ORDER = ("ros", "smc", "campaign", "mu", "hinf", "estimation", "headless")   # the ROS graphs first

_KEY_LINE = re.compile(r"^\* ``([A-Za-z][A-Za-z0-9_]*)``", re.M)


def promised_keys(doc: str) -> list[str]:
    """The keys a benchmark's docstring promises: its bullet lines ``* ``key``: ...``."""
    return _KEY_LINE.findall(doc or "")


def missing_module(*names: str) -> str | None:
    """``cannot run here: ...`` if one of the modules ``names`` cannot be imported, else None."""
    for name in names:
        try:
            found = importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            return f"cannot run here: module {name!r} is missing"
    return None


def all_null(doc: str, reason: str, keys=None) -> dict:
    """Every key of ``doc`` (or ``keys``) null, with ``reason`` (a section that cannot run here)."""
    keys = promised_keys(doc) if keys is None else list(keys)
    print(f"note: {reason}; {len(keys)} figures are null", file=sys.stderr)
    return {**{k: None for k in keys}, "null_reasons": {k: reason for k in keys}}


def quantiles(summary: dict, key: str, reasons: dict, what: str) -> dict | None:
    """{p50, p99, max} of a plant timing summary (run_rig.py's ``latency_us``, ``tick_lateness_us``), or
    None with ``reasons[key]`` when the run measured none (e.g. every command came after its sample)."""
    q = {k: summary.get(k) for k in ("p50", "p99", "max")}
    if any(v is None for v in q.values()):
        reasons[key] = f"no {what} was measured in the run"
        return None
    return q


def ros_domain() -> str:
    """The ROS domain of the benchmark's graphs: the environment's, else 90 + pid % 10."""
    return os.environ.get("ROS_DOMAIN_ID") or str(90 + os.getpid() % 10)


@contextlib.contextmanager
def ros_graph_lock():
    """Held while one of the benchmark's ROS graphs runs: two graphs on one domain would hear each
    other (sections running side by side, or two bench runs on this machine)."""
    import fcntl
    with open(Path(tempfile.gettempdir()) / f"obm-bench-ros-domain-{ros_domain()}.lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


_ENGINE_RUNS = r"""
import json, sys, time
from obm_control.fast import clear_base_cache
from obm_control.runner import simulate
from obm_control.scenario import load_scenario
a = json.loads(sys.argv[1])
sc = load_scenario(a["scenario"], **a["overrides"])
t0 = time.perf_counter()
simulate(scenario=sc, engine=a["engine"])
first, wall, cpu = time.perf_counter() - t0, [], []
for _ in range(a["repeats"]):
    clear_base_cache()                         # each call evaluates its base motion, as a single run does
    c0, t0 = time.process_time(), time.perf_counter()
    res = simulate(scenario=sc, engine=a["engine"])
    wall.append(time.perf_counter() - t0)
    cpu.append(time.process_time() - c0)
    assert res.engine == a["engine"], res.engine
print(json.dumps({"first_s": first, "wall_s": wall, "cpu_s": cpu, "sim_s": sc.n_steps * sc.Ts}))
"""


def spread(values) -> dict:
    """{min, median, max} of a list of numbers."""
    import statistics
    return {"min": min(values), "median": statistics.median(values), "max": max(values)}


def engine_runs(scenario, overrides: dict, engine: str, processes: int, repeats: int,
                cache_dir: str | None = None) -> dict:
    """Whole ``simulate(engine=...)`` calls in ``processes`` fresh processes, ``repeats`` each after its
    first: {"first_s": [...], "rtf": [...] (simulated / wall s), "cpu_rtf": [...] (simulated / CPU s)}.
    ``cache_dir``: the processes' ``NUMBA_CACHE_DIR`` (a new directory: everything compiles)."""
    env = dict(os.environ, **({"NUMBA_CACHE_DIR": cache_dir} if cache_dir else {}))
    arg = json.dumps({"scenario": scenario, "overrides": overrides, "engine": engine, "repeats": repeats})
    out = {"first_s": [], "rtf": [], "cpu_rtf": []}
    for _ in range(processes):
        p = subprocess.run([sys.executable, "-c", _ENGINE_RUNS, arg], capture_output=True, text=True, env=env)
        if p.returncode != 0:
            raise RuntimeError(f"simulate(engine={engine!r}) in a fresh process failed: {p.stderr.strip()[-2000:]}")
        r = json.loads(p.stdout.strip().splitlines()[-1])
        out["first_s"].append(r["first_s"])
        out["rtf"] += [r["sim_s"] / w for w in r["wall_s"]]
        out["cpu_rtf"] += [r["sim_s"] / c for c in r["cpu_s"]]
    return out


def compile_s(scenario, overrides: dict) -> float:
    """The first compiled ``simulate()`` call of a fresh process with an empty Numba cache [s]."""
    with tempfile.TemporaryDirectory() as d:
        return engine_runs(scenario, overrides, "compiled", 1, 0, cache_dir=d)["first_s"][0]


def bench_headless(quick: bool = False) -> dict:
    from obm_control.batch import run_batch
    from obm_control.convergence import closed_loop_error, step_error
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario

    sc = load_scenario(None)
    simulate(scenario=sc)                                   # warm (JIT cache, imports)
    rtf = max(simulate(scenario=sc).metrics["real_time_factor"] for _ in range(1 if quick else 5))
    scenarios = [load_scenario(f"{p}_{o}", payload_width_mm=w)
                 for p in ("attitude_local", "attitude_global", "position_global")
                 for o in ("single", "double", "bretschneider") for w in range(11)]
    scenarios.append(sc)
    batch = scenarios[::17] if quick else scenarios          # quick: 6 of the 100
    t0 = time.perf_counter()
    run_batch(batch)
    batch_s = (time.perf_counter() - t0) * len(scenarios) / len(batch)
    n_serial = 2 if quick else 20
    t0 = time.perf_counter()
    run_batch(scenarios[:n_serial], processes=1)
    serial = (time.perf_counter() - t0) * len(scenarios) / n_serial
    err_sc = load_scenario(None, duration=5.0) if quick else sc     # the arm moves from about 4 s on
    procs, reps = (2, 2) if quick else (3, 5)
    comp = engine_runs(None, {}, "compiled", procs, reps)
    py = engine_runs(None, {}, "python", procs, reps)
    return {
        "headless_real_time_factor": rtf,
        "headless_default_realtime_factor_compiled": spread(comp["rtf"]),
        "headless_default_cpu_realtime_factor_compiled": spread(comp["cpu_rtf"]),
        "headless_default_realtime_factor_python": spread(py["rtf"]),
        "headless_compiled_first_call_s": spread(comp["first_s"]),
        "headless_compiled_compile_s": compile_s(None, {}),
        "batch100_wall_s": batch_s,
        "batch100_serial_estimate_s": serial,
        "integrator_substeps": sc.substeps,
        "integrator_max_error_rad": closed_loop_error(err_sc, sc.substeps, 10),
        "integrator_step_error_rad": step_error(err_sc, sc.substeps, 10),
    }


def run_section(name: str, quick: bool) -> dict:
    """One section in this process."""
    if SECTIONS[name] is None:
        return bench_headless(quick=quick)
    return importlib.import_module(SECTIONS[name]).bench(quick=quick)


def _section_process(name: str, quick: bool) -> tuple[dict | None, str | None, float]:
    """(figures, error, wall time) of one section run in a fresh process (stderr passes through)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "section.json"
        cmd = [sys.executable, str(Path(__file__).resolve()), "--section", name, "--section-out", str(out)]
        env = dict(os.environ, ROS_DOMAIN_ID=ros_domain())        # one domain for every section
        try:                                # its prints go to stderr: stdout is the figures' alone
            sink = sys.stderr.fileno()
        except (AttributeError, OSError, ValueError):
            sink = subprocess.DEVNULL
        t0 = time.perf_counter()
        p = subprocess.run(cmd + (["--quick"] if quick else []), stdout=sink, env=env)
        wall = time.perf_counter() - t0
        if p.returncode != 0 or not out.is_file():
            return None, f"section {name!r} failed (exit status {p.returncode}; its traceback is above)", wall
        return json.loads(out.read_text()), None, wall


def run_all(sections: list[str], quick: bool, jobs: int) -> dict:
    results, errors, walls = {}, {}, {}

    def one(name):
        res, err, wall = _section_process(name, quick)
        walls[name] = wall
        if err:
            print(f"note: {err}", file=sys.stderr)
            errors[name] = err
        else:
            results[name] = res

    if jobs <= 1:
        for s in sections:
            one(s)
    else:                                   # ros first: the longest (and mostly waiting for realtime runs)
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            for f in [pool.submit(one, s) for s in sorted(sections, key=QUICK_ORDER.index)]:
                f.result()
    out, reasons = {}, {}
    for s in sections:                      # the output in section order, whatever ran first
        res = dict(results.get(s, {}))
        reasons.update(res.pop("null_reasons", {}) or {})
        out.update(res)
    for k, v in out.items():
        if v is None and k not in reasons:
            reasons[k] = "null without a reason (a defect of the benchmark)"
    out["null_reasons"] = reasons
    out["bench_quick"] = quick
    out["bench_section_wall_s"] = {s: walls[s] for s in sections if s in walls}
    if errors:
        out["bench_errors"] = errors
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="obm benchmarks")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--quick", action="store_true", help="the same keys from tiny sizes (seconds, for the tests)")
    ap.add_argument("--skip", nargs="*", default=[], choices=list(SECTIONS), help="sections to skip")
    ap.add_argument("--jobs", type=int, help="sections at a time (default: 2 with --quick, else 1)")
    ap.add_argument("--section", choices=list(SECTIONS), help=argparse.SUPPRESS)       # internal: one section
    ap.add_argument("--section-out", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.section:
        res = run_section(args.section, args.quick)
        text = json.dumps(res)
        if args.section_out:
            args.section_out.write_text(text)
        else:
            print(text)
        return 0
    sections = [s for s in SECTIONS if s not in args.skip]
    jobs = args.jobs if args.jobs is not None else (2 if args.quick else 1)
    out = run_all(sections, args.quick, jobs)
    if args.json:
        print(json.dumps(out))
    else:
        reasons = out["null_reasons"]
        for k, v in out.items():
            if k == "null_reasons":
                continue
            if v is None:
                print(f"{k:40s} null ({reasons.get(k)})")
            else:
                print(f"{k:40s} {v}")
    return 1 if out.get("bench_errors") else 0


if __name__ == "__main__":
    sys.exit(main())
