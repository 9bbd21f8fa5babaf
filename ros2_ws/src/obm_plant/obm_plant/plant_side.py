"""The plant side of one sample, shared by the headless runner and the plant node's lockstep path.

Order within sample k (t_k = k·Ts): :meth:`PlantSide.sample` reads the sensors (encoders at the
prescribed base angle, gyro at the prescribed base rate); the estimator and the controller
(``obm_control.controller.ControllerStep``) then compute τ_k; :meth:`PlantSide.advance` integrates
the plant from t_k to t_{k+1} holding τ_k (zero-order hold, RK4 with the precomputed base stages).
"""
from __future__ import annotations

import numpy as np

from .integrator import base_stages


class PlantSide:
    """Sensors and integration of a plant over samples k = 0 … n.

    Parameters
    ----------
    plant : Plant
        The rig plant (``obm_plant.build.build_rig``); its base motion is prescribed.
    gyro : Gyro
        The base-rate gyro.
    Ts : float
        Sampling period [s].
    n : int
        Number of periods; samples 0 … n.
    stages : tuple of ndarray, optional
        The base stages below when already evaluated (runs with the same base motion share them).

    Attributes
    ----------
    stages : tuple of ndarray
        (q_b, q̇_b, q̈_b) at every sample and RK4 stage time, shape (n + 1, …), evaluated once.
    base_now : list of tuple
        (q_b, q̇_b, q̈_b) at t_k, as Python floats.
    base : tuple
        (q_b, q̇_b, q̈_b) of the last sample read.
    """

    def __init__(self, plant, gyro, Ts: float, n: int, stages=None) -> None:
        self.plant, self.gyro, self.Ts, self.n = plant, gyro, Ts, n
        self.stages = base_stages(plant.base_motion, np.arange(n + 1) * Ts, Ts, plant.nsub) if stages is None \
            else stages
        QB, DQB, DDQB = self.stages
        self._base0 = (float(QB[0, 0]), float(DQB[0, 0]), float(DDQB[0, 0]))
        self._base_now = None
        self.base = self._base0

    @property
    def base_now(self) -> list:
        """(q_b, q̇_b, q̈_b) at every t_k as Python floats (listed at the first sample after t_0)."""
        if self._base_now is None:
            QB, DQB, DDQB = self.stages
            self._base_now = list(zip(QB[:, 0].tolist(), DQB[:, 0].tolist(), DDQB[:, 0].tolist()))
        return self._base_now

    def sample(self, k: int):
        """Sensors at t_k: (encoder angles [rad] (q1, q2, q_b), gyro reading [rad/s])."""
        self.plant.t = k * self.Ts           # exact sample times (no accumulated rounding)
        self.base = qb, dqb, _ = self.base_now[k] if k else self._base0
        return self.plant.measure(qb), self.gyro.sample(dqb, self.Ts)

    def advance(self, tau, k: int) -> None:
        """Integrate from t_k to t_{k+1} holding ``tau`` (raises ``NonFiniteStateError``)."""
        st = self.stages
        self.plant.advance(tau, self.Ts, (st[0][k], st[1][k], st[2][k]))
        self.plant.t = (k + 1) * self.Ts
