"""Benchmark of the headless runner: real-time factor, the 100-scenario batch, the integrator.

    obm bench headless [--json] [--quick]

``bench(quick=False) -> dict`` (section 'headless' of ``obm bench``). Keys:

* ``headless_real_time_factor``: simulated / wall time of the 20 s default scenario (no ROS), best
  of 5 after a warm run (quick: 1);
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

from .common import section_entry

PROG = "obm bench headless"


def bench(quick: bool = False) -> dict:
    from obm_control.batch import run_batch
    from obm_control.convergence import closed_loop_error, step_error
    from obm_control.runner import simulate
    from obm_control.scenario import load_scenario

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
    return {
        "headless_real_time_factor": rtf,
        "batch100_wall_s": batch_s,
        "batch100_serial_estimate_s": serial,
        "integrator_substeps": sc.substeps,
        "integrator_max_error_rad": closed_loop_error(err_sc, sc.substeps, 10),
        "integrator_step_error_rad": step_error(err_sc, sc.substeps, 10),
    }


parser, main = section_entry(PROG, __doc__, bench)


if __name__ == "__main__":
    sys.exit(main())
