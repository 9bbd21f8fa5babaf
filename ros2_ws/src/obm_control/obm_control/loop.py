"""The per-sample closed loop both engines share: plant + sensors + (estimator) + ControllerStep.

:func:`run_samples` is the reference implementation of a headless run (:func:`obm_control.runner.simulate`
runs it, or hands samples 1… to the compiled engine, :mod:`obm_control.fast`); the ROS graph in lockstep
reproduces it. Order within sample k (t_k = k·Ts): sensors read the plant (encoders, gyro), the
estimator takes the gyro sample (if ``base_source: estimator``), the controller computes τ_k, the plant
integrates to t_{k+1} holding τ_k. The log has n_steps + 1 samples (t = 0 … duration inclusive).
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
#: ``simulate(engine=...)`` values
ENGINES = ("auto", "compiled", "python")


class SimulationError(UserError, RuntimeError):
    """A run that cannot continue (non-finite state or torque); the message says where."""


class EngineError(ValueError):
    """An unknown engine, or ``engine="compiled"`` for a law the compiled engine does not cover."""


@dataclass
class SimResult:
    """A run: its scenario, log (:data:`LOG_FIELDS`), metrics and the engine that ran it."""

    scenario: object
    log: dict
    metrics: dict
    engine: str = "python"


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


def new_record(n_steps: int) -> np.ndarray:
    """The (n_steps + 1, :data:`LOG_WIDTH`) record of a run: one row per sample, the log fields in
    :data:`LOG_FIELDS` order (:data:`LOG_COLUMNS`)."""
    return np.zeros((n_steps + 1, LOG_WIDTH))


def log_from_record(rec: np.ndarray, fields=None) -> dict:
    """The log (one contiguous array per field; ``fields``: only these) from a run's record."""
    names = LOG_COLUMNS if fields is None else fields
    return {k: np.ascontiguousarray(rec[:, LOG_COLUMNS[k]] if LOG_FIELDS[k] else rec[:, LOG_COLUMNS[k].start])
            for k in names}


def make_base_estimator(scenario, nominal: RigParams | None = None):
    """The base estimator of ``base_source: estimator`` (None for the encoder)."""
    if scenario.base_source != "estimator":
        return None
    from obm_estimation import make_estimator, scenario_rig
    return make_estimator(scenario.estimator, scenario.Ts, rig=scenario_rig(scenario, nominal))


@dataclass
class Run:
    """The objects of one run (:func:`prepare_run`): rig, controller step, estimator, plant side."""

    scenario: object
    true_params: RigParams
    plant: object
    gyro: object
    tau_max: np.ndarray
    ctrl: ControllerStep
    estimator: object
    side: PlantSide


def prepare_run(scenario, nominal: RigParams, law=None, *, stages=None, base_motion=None) -> Run:
    """Build the rig, controller step and estimator of a run (nothing sampled yet).

    ``stages``: the run's base stages (:class:`~obm_plant.plant_side.PlantSide`) and ``base_motion``
    its base motion, when already evaluated (runs with the same oscillation share them).
    """
    true_params, plant, gyro, tau_max = build_rig(scenario, nominal, base_motion=base_motion)
    ctrl = ControllerStep(scenario, nominal, tau_max, law=law)
    side = PlantSide(plant, gyro, scenario.Ts, scenario.n_steps, stages=stages)
    return Run(scenario, true_params, plant, gyro, tau_max, ctrl, make_base_estimator(scenario, nominal), side)


def run_samples(run: Run, rec: np.ndarray, k0: int, k1: int) -> None:
    """Samples k0 … k1 − 1 of a run into rows of ``rec`` (sense, estimate, control, integrate).

    Raises :class:`SimulationError` when the state or the torque becomes non-finite.
    """
    Ts, n = run.scenario.Ts, run.scenario.n_steps
    plant, side, estimator, ctrl = run.plant, run.side, run.estimator, run.ctrl
    sample, advance = side.sample, side.advance
    arm = getattr(estimator, "needs_arm", False)     # gravity_aided: encoders q1, q2 and τ_{k−1} too
    tau_prev = rec[k0 - 1, LOG_COLUMNS["tau"]] if arm and k0 > 0 else None
    try:
        for k in range(k0, k1):
            t = k * Ts
            enc, y = sample(k)               # sense: encoders and gyro at t_k (sets plant.t = t_k)
            if estimator is None:
                est = None
            elif arm:
                est = estimator.push(y, enc[1:3], tau_prev)
            else:
                est = estimator.push(y)
            out = ctrl(t, enc, None if est is None else (est.qb, est.dqb))
            tau_prev = out.tau
            rec[k] = _record_row(t, plant, *side.base, enc, y, out)
            if k < n:
                advance(out.tau, k)          # t_k -> t_{k+1} holding tau_k
    except (NonFiniteStateError, FloatingPointError) as exc:
        raise SimulationError(f"{run.scenario.name}: run stopped: {exc}") from None


def run_result(run: Run, log: dict, wall: float, engine: str) -> SimResult:
    """The :class:`SimResult` of a finished run: metrics (§6) of its log, ``wall`` [s] the loop's time."""
    sc = run.scenario
    metrics = compute_metrics(sc.problem, run.true_params, log, run.tau_max,
                              rmse_window=getattr(sc, "rmse_window", None))
    sim = sc.n_steps * sc.Ts
    metrics.update(sim_time_s=sim, wall_time_s=wall, real_time_factor=sim / wall if wall > 0 else float("inf"),
                   controller=run.ctrl.law.name, scenario=sc.name)
    return SimResult(scenario=sc, log=log, metrics=metrics, engine=engine)


def _record_row(t, plant, qb, dqb, ddqb, enc, y, out) -> tuple:
    """One log row of sample k, the fields in LOG_FIELDS order (t, q, dq, qb, …, tau_raw)."""
    obs = out.obs
    return (t, *plant.x.tolist(), qb, dqb, ddqb, *enc.tolist(), y, obs.qb, obs.dqb, *out.r.tolist(), *out.goal,
            *out.tau.tolist(), *out.tau_raw.tolist())
