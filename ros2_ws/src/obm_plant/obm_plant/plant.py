"""The emulated rig: state, prescribed base motion, ZOH torque, saturation, encoders and gyro.

``Plant.advance`` is the single plant step used by the headless runner and by ``plant_node``.
"""
from __future__ import annotations

import math

import numpy as np

from .actuators import saturate
from .integrator import base_stages, k_rk4_interval
from .params import RigParams
from .sensors import quantize
from obm_msgs_py.errors import RunFailed


class NonFiniteStateError(RunFailed, RuntimeError):
    """The plant state became NaN/inf (the run is stopped with this message)."""


class Plant:
    """Two-link arm on the prescribed oscillating base (OBM_SPEC §1–§5).

    Parameters
    ----------
    params : RigParams
        True plant parameters (payload included).
    base_motion : object
        Any object with ``profile(t) -> (qb, dqb, ddqb)`` (see :mod:`obm_plant.oscillation`).
    substeps : int
        RK4 steps per control interval (see :mod:`obm_plant.integrator`).
    encoder_res : float, optional
        Encoder resolution [rad]; defaults to ``params.encoder_res``.
    base_encoder_res : float, optional
        The base encoder's resolution [rad] where it differs from the joints' (default ``encoder_res``).
    encoder_offset : tuple of float, optional
        Zero offsets [rad] of the encoders (qb, q1, q2), added to the angle before quantisation: a
        real encoder's zero is known only to within its quantum (ensembles draw it, ``obm_control.ensemble``).
    """

    def __init__(self, params: RigParams, base_motion, *, substeps: int = 2, encoder_res: float | None = None,
                 q0=(0.0, 0.0), dq0=(0.0, 0.0), t0: float = 0.0, encoder_offset=(0.0, 0.0, 0.0),
                 base_encoder_res: float | None = None):
        if substeps < 1:
            raise ValueError(f"integrator substeps = {substeps!r} must be a positive integer")
        self.params = params
        self.p = params.packed()
        self.base_motion = base_motion
        self.nsub = int(substeps)
        self.encoder_res = params.encoder_res if encoder_res is None else float(encoder_res)
        self.base_encoder_res = self.encoder_res if base_encoder_res is None else float(base_encoder_res)
        self.tau_max = np.asarray(params.tau_max, dtype=float)
        self.encoder_offset = tuple(float(o) for o in encoder_offset)
        self.x = np.array([q0[0], q0[1], dq0[0], dq0[1]], dtype=float)
        self.t = float(t0)

    @property
    def q(self) -> np.ndarray:
        return self.x[:2]

    @property
    def dq(self) -> np.ndarray:
        return self.x[2:]

    def base(self, t: float | None = None):
        """(qb, q̇b, q̈b) at time t (default: now)."""
        return self.base_motion.profile(self.t if t is None else t)

    def saturate(self, tau) -> np.ndarray:
        """Clip the torque command to the actuator limits (Table 3.2, :func:`obm_plant.actuators.saturate`)."""
        return np.array(saturate(np.asarray(tau, dtype=float).tolist(), self.tau_max.tolist()))

    def advance(self, tau, dt: float, stages=None, nsub: int | None = None) -> None:
        """Integrate over ``dt`` [s] holding the (already saturated) torque ``tau`` [N m].

        ``stages``: optional precomputed :func:`~obm_plant.integrator.base_stages` (t, dt, nsub);
        ``nsub``: RK4 steps for this interval (default: the plant's ``substeps``).
        """
        nsub = self.nsub if nsub is None else nsub
        qb, dqb, ddqb = base_stages(self.base_motion, self.t, dt, nsub) if stages is None else stages
        x = k_rk4_interval(self.p, self.x, float(tau[0]), float(tau[1]), qb, dqb, ddqb, dt / nsub, nsub)
        x1, x2, x3, x4 = x.tolist()
        if not math.isfinite(x1 + x2 + x3 + x4):            # NaN/inf anywhere makes the sum non-finite
            raise NonFiniteStateError(f"plant state became non-finite at t = {self.t + dt:.4f} s: {x}")
        self.x = x
        self.t += dt

    def measure(self, qb: float | None = None) -> np.ndarray:
        """Encoder readings [qb, q1, q2] [rad] at the current time (§5)."""
        if qb is None:
            qb = self.base()[0]
        q1, q2, _, _ = self.x.tolist()
        res = self.encoder_res
        if self.encoder_offset != (0.0, 0.0, 0.0):     # (skipped when zero: -0.0 + 0.0 would change a sign)
            ob, o1, o2 = self.encoder_offset
            qb, q1, q2 = float(qb) + ob, q1 + o1, q2 + o2
        return np.array((quantize(float(qb), self.base_encoder_res), quantize(q1, res), quantize(q2, res)))

    def warmup(self) -> None:
        """Load the compiled kernels (first call) without changing the state."""
        z = np.zeros(2 * self.nsub + 1)
        k_rk4_interval(self.p, self.x, 0.0, 0.0, z, z, z, 1e-3, self.nsub)
