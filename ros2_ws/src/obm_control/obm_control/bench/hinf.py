"""Benchmark of the H∞ designs: six γ-iteration designs, the H∞ law step, the default scenario with K22.

    obm bench hinf [--json] [--quick]

``bench(quick=False) -> dict`` is merged into ``obm bench`` (section 'hinf'). Keys:

* ``hinf_designs_wall_s``: wall time of the six γ-iteration designs K11…K23 after a warm-up design [s]
  (quick: K11 and K21);
* ``hinf_gamma``: achieved γ per design (dict: name → γ);
* ``hinf_order``: controller order per design (dict: name → order);
* ``hinf_law_step_us``: one K22 law step, mean of 20000 (quick: 2000) [µs];
* ``hinf_default_K22_real_time_factor``: the 20 s default scenario with K22, headless, best of 3 after a
  warm run (quick: 1);
* ``pid_default_real_time_factor``: the same with PID.
"""
from __future__ import annotations

import sys
import time

import numpy as np

from .common import section_entry

PROG = "obm bench hinf"


def bench(n_steps: int = 20000, quick: bool = False) -> dict:
    from obm_control.design.synthesis import CONTROLLER_NAMES, design_siso
    from obm_control.laws import Observation
    from obm_control.laws.hinf import HinfLaw, design_path
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    from obm_plant.params import load_rig_params

    names = ("K11", "K21") if quick else CONTROLLER_NAMES
    n_steps = min(n_steps, 2000) if quick else n_steps
    repeats = 1 if quick else 3
    design_siso("K11")                                   # warm imports / slycot
    t0 = time.perf_counter()
    designs = {n: design_siso(n) for n in names}
    wall = time.perf_counter() - t0

    params = load_rig_params()
    law = HinfLaw(design_path("K22"), params)
    obs = Observation(t=0.0, q=np.array([0.1, 0.2]), dq=np.array([0.01, -0.02]), qb=0.05, dqb=0.0,
                      r=np.array([0.11, 0.19]), dr=np.zeros(2), ddr=np.zeros(2), e=np.array([0.01, -0.01]),
                      Ts=0.01, problem="attitude_global")
    law.reset(obs)
    law.step(obs)                                        # JIT warm-up
    t0 = time.perf_counter()
    for _ in range(n_steps):
        law.step(obs)
    step_us = (time.perf_counter() - t0) / n_steps * 1e6

    sc = load_scenario(None, controller="K22")
    simulate(scenario=sc)                                # warm
    rtf = max(simulate(scenario=sc).metrics["real_time_factor"] for _ in range(repeats))
    pid = load_scenario(None, controller="PID")
    rtf_pid = max(simulate(scenario=pid).metrics["real_time_factor"] for _ in range(repeats))
    return {
        "hinf_designs_wall_s": wall,
        "hinf_gamma": {n: d.gamma for n, d in designs.items()},
        "hinf_order": {n: d.order for n, d in designs.items()},
        "hinf_law_step_us": step_us,
        "hinf_default_K22_real_time_factor": rtf,
        "pid_default_real_time_factor": rtf_pid,
    }


parser, main = section_entry(PROG, __doc__, bench)


if __name__ == "__main__":
    sys.exit(main())
