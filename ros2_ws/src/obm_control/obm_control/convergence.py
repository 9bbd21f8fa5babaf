"""Integrator convergence study (documented in ``docs/integrator.md``).

Two measures, both against a reference ``ref_factor``× finer:

* ``step``: the one-interval error. From every state of a closed-loop run, one control period is
  integrated with ``nsub`` RK4 steps and with ``ref_factor·nsub`` steps under the same ZOH torque;
  the maximum difference over the run is the local error the integrator adds each period.
* ``closed_loop``: the whole closed-loop run with ideal encoders (resolution 0, so the trajectory
  depends continuously on the integrator; with 0.18° quanta any change flips encoder levels and the
  runs differ at the quantum level whatever the integrator).
"""
from __future__ import annotations

import numpy as np

from obm_plant.build import build_rig
from obm_plant.integrator import base_stages, k_rk4_interval

from .runner import simulate


def step_error(scenario, nsub: int, ref_factor: int = 10) -> float:
    """Max over a closed-loop run of the one-period angle error [rad] of nsub RK4 steps."""
    log = simulate(scenario=scenario).log
    _, plant, _, _ = build_rig(scenario)
    Ts, p = scenario.Ts, plant.p
    worst = 0.0
    for k in range(len(log["t"]) - 1):
        x = np.concatenate([log["q"][k], log["dq"][k]])
        tau = log["tau"][k]
        outs = []
        for ns in (nsub, nsub * ref_factor):
            qb, dqb, ddqb = base_stages(plant.base_motion, k * Ts, Ts, ns)
            outs.append(k_rk4_interval(p, x, tau[0], tau[1], qb, dqb, ddqb, Ts / ns, ns))
        worst = max(worst, float(np.abs(outs[0][:2] - outs[1][:2]).max()))
    return worst


def closed_loop_error(scenario, nsub: int, ref_factor: int = 10) -> float:
    """Max |q − q_ref| [rad] over a closed-loop run with ideal encoders."""
    ideal = scenario.replace(encoder_resolution_deg=0.0)
    q = simulate(scenario=ideal.replace(substeps=nsub)).log["q"]
    q_ref = simulate(scenario=ideal.replace(substeps=nsub * ref_factor)).log["q"]
    return float(np.abs(q - q_ref).max())
