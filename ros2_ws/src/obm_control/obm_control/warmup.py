"""Loading the compiled kernels (Numba JIT cache) before a run starts: the one place that says
what a run needs warm.

* the plant's RK4 interval: :meth:`obm_plant.plant.Plant.warmup`;
* a control law's step: :func:`warm_up_law` (a throwaway copy, so the law in use keeps its state);
* the base estimator: :func:`obm_estimation.warm_up_estimator` (start-up, a model build, filtering);
* the compiled engine's kernel (headless runs): :func:`obm_control.runner.warm_up_compiled`.

:func:`warm_up` does all a scenario needs (batch runs call it before forking their workers; the
nodes call the part they run).
"""
from __future__ import annotations

from obm_plant.actuators import torque_limits
from obm_plant.params import load_rig_params
from obm_plant.build import build_rig

from .controller import ControllerStep


def warm_up_law(law, scenario, nominal) -> None:
    """One control sample through ``law`` (pass a throwaway instance: its state changes)."""
    step = ControllerStep(scenario, nominal, torque_limits(nominal, scenario.torque_limit_scale), law=law)
    step(0.0, (0.0, 0.0, 0.0), None)


def warm_up(scenario, nominal=None) -> None:
    """Every kernel a headless run of ``scenario`` uses: plant, its control law, the compiled engine,
    and the estimator when the base angle comes from it."""
    from .runner import warm_up_compiled
    nominal = nominal or load_rig_params()
    _, plant, _, _ = build_rig(scenario, nominal)
    plant.warmup()
    warm_up_law(None, scenario, nominal)
    warm_up_compiled(scenario, nominal)
    if scenario.base_source == "estimator":
        from obm_estimation import warm_up_estimator
        warm_up_estimator(scenario.estimator, scenario.Ts)
