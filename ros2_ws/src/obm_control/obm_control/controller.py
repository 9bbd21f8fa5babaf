"""The control step: measurements -> references -> law -> saturated torque.

:class:`ControllerStep` is the one definition of a control sample, used by the headless runner and by
``controller_node``. It holds the backward-difference velocity estimators (§5) and the active law,
and supports a bumpless law switch at a sample boundary.
"""
from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np

from obm_plant.params import RigParams
from obm_plant.sensors import BackwardDifference

from .laws import Observation, make_law
from .references import Reference


@dataclass
class ControlOutput:
    """Result of one control sample."""

    tau: np.ndarray        # saturated torque [N m]
    tau_raw: np.ndarray    # law output before saturation [N m]
    r: np.ndarray          # joint references [rad]
    goal: tuple            # filtered goal in problem coordinates
    obs: Observation


class ControllerStep:
    """Reference generation, velocity differencing, control law and saturation (one sample).

    Parameters
    ----------
    scenario : Scenario
        Problem, sampling period and controller block.
    params : RigParams
        Nominal parameters used by the law (the controller does not know the payload).
    tau_max : array_like
        Torque limits [N m] (motor limits × the scenario's torque_limit_scale).
    law : object, optional
        A law instance; by default ``make_law(scenario.controller['name'], ...)``.
    """

    def __init__(self, scenario, params: RigParams, tau_max, law=None):
        self.scenario = scenario
        self.params = params
        self.Ts = scenario.Ts
        self.problem = scenario.problem
        self.tau_max = np.asarray(tau_max, dtype=float)
        self.reference = Reference(scenario.problem, params)
        self.law = law if law is not None else make_law(scenario.controller["name"], scenario, params)
        self.dq_est = BackwardDifference(2, self.Ts)
        self.dqb_est = BackwardDifference(1, self.Ts)
        self.tau_prev = np.zeros(2)
        self._reset_pending = True
        self._tau0 = None

    def switch(self, law, bumpless: bool = True) -> None:
        """Replace the law; it is reset from the operating point at the next sample."""
        self.law = law
        self._reset_pending = True
        self._tau0 = self.tau_prev.copy() if bumpless else None

    def observe(self, t: float, enc, base=None):
        """(Observation, filtered goal) from encoder readings ``enc`` = [qb, q1, q2] (and optional ``base`` = (qb, q̇b))."""
        q = np.array([enc[1], enc[2]], dtype=float)
        dq = self.dq_est(q)
        dqb_enc = float(self.dqb_est((enc[0],))[0])
        qb, dqb = (float(enc[0]), dqb_enc) if base is None else (float(base[0]), float(base[1]))
        goal = self.reference.goal(t)
        r, dr, ddr = self.reference.joint(t, qb, dqb, q[0], dq[0], goal)
        r = np.array(r)
        obs = Observation(t=t, q=q, dq=dq, qb=qb, dqb=dqb, r=r, dr=np.array(dr), ddr=np.array(ddr),
                          e=r - q, Ts=self.Ts, problem=self.problem)
        return obs, goal[0]

    def __call__(self, t: float, enc, base=None) -> ControlOutput:
        obs, goal = self.observe(t, enc, base)
        if self._reset_pending:
            self.law.reset(obs, self._tau0)
            self._reset_pending, self._tau0 = False, None
        tau_raw = np.asarray(self.law.step(obs), dtype=float)
        if tau_raw.shape != (2,) or not math.isfinite(tau_raw[0] + tau_raw[1]):
            raise FloatingPointError(f"law {self.law.name} returned a non-finite torque {tau_raw} at t = {t:.3f} s")
        tau = np.minimum(np.maximum(tau_raw, -self.tau_max), self.tau_max)
        self.tau_prev = tau
        return ControlOutput(tau=tau, tau_raw=tau_raw, r=obs.r, goal=goal, obs=obs)
