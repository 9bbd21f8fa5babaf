"""Headless closed-loop runner: plant + sensors + (estimator) + ControllerStep, sample by sample.

``simulate`` is the reference implementation of a run; the ROS graph in lockstep reproduces it.
Order within sample k (t_k = k·Ts): sensors read the plant (encoders, gyro), the estimator takes the
gyro sample (if ``base_source: estimator``), the controller computes τ_k, the plant integrates to
t_{k+1} holding τ_k. The log has n_steps + 1 samples (t = 0 … duration inclusive).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from obm_plant.params import RigParams, load_rig_params
from obm_plant.plant import NonFiniteStateError
from obm_plant.plant_side import PlantSide
from obm_plant.build import build_rig

from .controller import ControllerStep
from .metrics import compute_metrics
from obm_msgs_py.errors import UserError

LOG_FIELDS = {  # name: columns
    "t": 0, "q": 2, "dq": 2, "qb": 0, "dqb": 0, "ddqb": 0, "enc": 3, "gyro": 0,
    "qb_ctrl": 0, "dqb_ctrl": 0, "r": 2, "goal": 2, "tau": 2, "tau_raw": 2,
}


class SimulationError(UserError, RuntimeError):
    """A run that cannot continue (non-finite state or torque); the message says where."""


@dataclass
class SimResult:
    scenario: object
    log: dict
    metrics: dict


def new_log(n: int) -> dict:
    return {k: np.zeros((n, c)) if c else np.zeros(n) for k, c in LOG_FIELDS.items()}


def _log_columns() -> dict:
    """Column slice of every log field in a row of the run's (n, 22) record (fields in LOG_FIELDS order)."""
    cols, j = {}, 0
    for k, c in LOG_FIELDS.items():
        cols[k] = slice(j, j + max(c, 1))
        j += max(c, 1)
    return cols


LOG_COLUMNS = _log_columns()
LOG_WIDTH = sum(max(c, 1) for c in LOG_FIELDS.values())


def _log_from_record(rec: np.ndarray) -> dict:
    """The log (one contiguous array per field) from the per-sample rows of :func:`_record_row`."""
    return {k: np.ascontiguousarray(rec[:, sl] if LOG_FIELDS[k] else rec[:, sl.start]) for k, sl in LOG_COLUMNS.items()}


def make_base_estimator(scenario):
    """The base estimator of ``base_source: estimator`` (None for the encoder)."""
    if scenario.base_source != "estimator":
        return None
    from obm_estimation import make_estimator
    return make_estimator(scenario.estimator, scenario.Ts)


def simulate(*, scenario, nominal: RigParams | None = None, law=None) -> SimResult:
    """Run a scenario headless.

    Parameters
    ----------
    scenario : Scenario
        Validated scenario (``obm_plant.scenario.load_scenario``).
    nominal : RigParams, optional
        Nominal parameters (default ``config/rig.yaml``); the plant gets the scenario's payload.
    law : object, optional
        Control-law instance overriding ``scenario.controller``.
    """
    nominal = nominal or load_rig_params()
    true_params, plant, gyro, tau_max = build_rig(scenario, nominal)
    ctrl = ControllerStep(scenario, nominal, tau_max, law=law)
    estimator = make_base_estimator(scenario)
    Ts, n = scenario.Ts, scenario.n_steps
    rec = np.zeros((n + 1, LOG_WIDTH))
    side = PlantSide(plant, gyro, Ts, n)     # the base is prescribed: evaluated once, every stage time
    plant.warmup()
    sample, advance = side.sample, side.advance
    wall0 = time.perf_counter()
    try:
        for k in range(n + 1):
            t = k * Ts
            enc, y = sample(k)               # sense: encoders and gyro at t_k (sets plant.t = t_k)
            est = estimator.push(y) if estimator is not None else None
            out = ctrl(t, enc, None if est is None else (est.qb, est.dqb))
            rec[k] = _record_row(t, plant, *side.base, enc, y, out)
            if k < n:
                advance(out.tau, k)          # t_k -> t_{k+1} holding tau_k
    except (NonFiniteStateError, FloatingPointError) as exc:
        raise SimulationError(f"{scenario.name}: run stopped: {exc}") from None
    log = _log_from_record(rec)
    wall = time.perf_counter() - wall0
    metrics = compute_metrics(scenario.problem, true_params, log, tau_max,
                              rmse_window=getattr(scenario, "rmse_window", None))
    metrics.update(sim_time_s=n * Ts, wall_time_s=wall, real_time_factor=n * Ts / wall if wall > 0 else float("inf"),
                   controller=ctrl.law.name, scenario=scenario.name)
    return SimResult(scenario=scenario, log=log, metrics=metrics)


def _record_row(t, plant, qb, dqb, ddqb, enc, y, out) -> tuple:
    """One log row of sample k, the fields in LOG_FIELDS order (t, q, dq, qb, …, tau_raw)."""
    obs = out.obs
    return (t, *plant.x.tolist(), qb, dqb, ddqb, *enc.tolist(), y, obs.qb, obs.dqb, *out.r.tolist(), *out.goal,
            *out.tau.tolist(), *out.tau_raw.tolist())
