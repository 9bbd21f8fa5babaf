"""Benchmark of the headless runner: real-time factor, the 100-scenario batch, the integrator.

    obm bench headless [--json] [--quick]

``bench(quick=False) -> dict`` (section 'headless' of ``obm bench``). Keys:

* ``headless_real_time_factor``: the runner's ``real_time_factor`` (simulated / wall time of the
  sample loop) of the 20 s default scenario (no ROS, the default engine), best of 5 after a warm run
  (quick: 1);
* ``headless_default_realtime_factor_compiled``: simulated / wall time of whole ``simulate()`` calls
  (rig, law, base stages, engine, metrics) of the 20 s default scenario with ``engine="compiled"``, in
  3 fresh processes × 5 calls after each process's first (quick: 1 × 2) (dict: min, median, max);
* ``headless_default_cpu_realtime_factor_compiled``: the same calls on process CPU time (simulated s /
  CPU s: what an unloaded core gives on a shared machine) (dict: min, median, max);
* ``headless_default_realtime_factor_python``: as ``headless_default_realtime_factor_compiled`` with
  ``engine="python"`` (the per-sample loop) (dict: min, median, max);
* ``headless_compiled_first_call_s``: the first ``simulate()`` call of each of those fresh processes
  (the compiled kernels loaded from the Numba cache, then the run) [s] (dict: min, median, max);
* ``headless_compiled_compile_s``: the first ``simulate()`` call of a fresh process with an empty
  Numba cache (``NUMBA_CACHE_DIR`` a new directory: every kernel of the run compiled) [s]; null with
  ``--quick`` (compiling every kernel takes ~20 s, the rest of the quick section ~15 s);
* ``lab_headless_rtf``: as ``headless_default_realtime_factor_compiled`` for the default scenario in the
  ``lab`` rig profile (issue 20: 10 sub-steps per sample, all effects of config/rigs/lab.yaml; target
  >= 300) (dict: min, median, max);
* ``lab_headless_rtf_python``: the same with ``engine="python"`` (dict: min, median, max);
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

import sys
import time

from .common import compile_s, engine_runs, section_entry, spread

PROG = "obm bench headless"


def bench(quick: bool = False) -> dict:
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
    procs, reps = (1, 2) if quick else (3, 5)
    comp = engine_runs(None, {}, "compiled", procs, reps)
    py = engine_runs(None, {}, "python", procs, reps)
    lab = engine_runs(None, {"rig_profile": "lab"}, "compiled", procs, reps)
    lab_py = engine_runs(None, {"rig_profile": "lab"}, "python", procs, reps)
    out = {
        "headless_real_time_factor": rtf,
        "headless_default_realtime_factor_compiled": spread(comp["rtf"]),
        "headless_default_cpu_realtime_factor_compiled": spread(comp["cpu_rtf"]),
        "headless_default_realtime_factor_python": spread(py["rtf"]),
        "headless_compiled_first_call_s": spread(comp["first_s"]),
        "lab_headless_rtf": spread(lab["rtf"]),
        "lab_headless_rtf_python": spread(lab_py["rtf"]),
        "headless_compiled_compile_s": None if quick else compile_s(None, {}),
        "batch100_wall_s": batch_s,
        "batch100_serial_estimate_s": serial,
        "integrator_substeps": sc.substeps,
        "integrator_max_error_rad": closed_loop_error(err_sc, sc.substeps, 10),
        "integrator_step_error_rad": step_error(err_sc, sc.substeps, 10),
    }
    if quick:
        out["null_reasons"] = {"headless_compiled_compile_s": "not measured with --quick (every kernel compiled: ~20 s)"}
    return out


parser, main = section_entry(PROG, __doc__, bench)


if __name__ == "__main__":
    sys.exit(main())
