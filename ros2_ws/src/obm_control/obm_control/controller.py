"""The control step: measurements -> references -> law -> saturated torque.

:class:`ControllerStep` is the one definition of a control sample, used by the headless runner and by
``controller_node``. It holds the backward-difference velocity estimators (§5) and the active law,
and supports a bumpless law switch at a sample boundary.

**Bumpless switch.** The new law is reset from the operating point with the torque τ0 applied last
(``law.reset(obs, τ0)``: PID and H∞ reproduce τ0 through their states; a sliding-mode law cannot, its
state only places the surface). Whatever the law's first torque τ_new,0, the step then adds the
offset δ_n = λⁿ (τ0 − τ_new,0), λ = exp(−Ts / TRANSFER_S), to its n-th output after the switch, so
the first torque is τ0 and the difference glides out with time constant TRANSFER_S (an initial-value
offset that decays, the classical bumpless transfer for a law whose state cannot absorb it). For PID
and H∞ δ is at rounding level.
"""
from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np

from obm_plant.actuators import saturate
from obm_plant.params import RigParams
from obm_plant.sensors import BackwardDifference

from .base_filter import BaseFilter
from .laws import Observation, make_law
from .references import Reference

#: time constant of a switch's decaying torque offset [s] (module docstring); 5 samples at 100 Hz,
#: 50 at 1 kHz
TRANSFER_S = 0.05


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
        self._limits = tuple(self.tau_max.tolist())
        self.reference = Reference(scenario.problem, params, getattr(scenario, "reference", None) or None)
        self.law = law if law is not None else make_law(scenario.controller["name"], scenario, params)
        self.enc_diff = BackwardDifference(3, self.Ts)      # velocities [q̇b, q̇1, q̇2] of the encoder readings
        bf = getattr(scenario, "base_filter", None) or {}
        #: the base encoder reading's filter (scenario ``base_filter``; None: the reading as it is)
        self.base_filter = BaseFilter(self.Ts, scenario.base_encoder_res) if bf.get("model") == "resonator" else None
        self.tau_prev = np.zeros(2)
        self._reset_pending = True
        self._tau0 = None
        self._offset = None                     # a switch's decaying torque offset δ_n (or None)
        self._decay = math.exp(-self.Ts / TRANSFER_S)

    def switch(self, law, bumpless: bool = True) -> None:
        """Replace the law; it is reset from the operating point at the next sample (``bumpless``: from
        the torque applied last, bridged by the decaying offset; else fresh, and an offset still
        gliding out from an earlier switch is dropped)."""
        self.law = law
        self._reset_pending = True
        self._tau0 = self.tau_prev.copy() if bumpless else None
        if not bumpless:
            self._offset = None

    def observe(self, t: float, enc, base=None):
        """(Observation, filtered goal) from encoder readings ``enc`` = [qb, q1, q2] (and optional ``base`` = (qb, q̇b)).

        The arithmetic runs on Python floats; the Observation's vectors are slices of one fresh array.
        """
        enc = np.asarray(enc, dtype=float).tolist()
        if self.base_filter is not None:         # every sample, whichever source is used (a switch finds it warm)
            enc[0] = self.base_filter(enc[0])
        dqb_enc, dq1, dq2 = self.enc_diff(enc)
        qb_enc, q1, q2 = enc
        qb, dqb = (qb_enc, dqb_enc) if base is None else (float(base[0]), float(base[1]))
        goal = self.reference.goal(t)
        (r1, r2), dr, ddr = self.reference.joint(t, qb, dqb, q1, dq1, goal)
        v = np.array((q1, q2, dq1, dq2, r1, r2, *dr, *ddr, r1 - q1, r2 - q2))
        q, dq, r, dr, ddr, e = v[0:2], v[2:4], v[4:6], v[6:8], v[8:10], v[10:12]
        obs = Observation(t, q, dq, qb, dqb, r, dr, ddr, e, self.Ts, self.problem)   # (fields in order)
        return obs, goal[0]

    def __call__(self, t: float, enc, base=None) -> ControlOutput:
        obs, goal = self.observe(t, enc, base)
        entry = None
        if self._reset_pending:
            self.law.reset(obs, self._tau0)
            entry, self._reset_pending, self._tau0 = self._tau0, False, None
        tau_raw = np.asarray(self.law.step(obs), dtype=float)
        if entry is not None:                    # δ_0 = τ0 − τ_new,0: the first torque is τ0 itself
            self._offset, tau_raw = entry - tau_raw, np.array(entry, dtype=float)
        elif self._offset is not None:
            tau_raw = tau_raw + self._offset
        if self._offset is not None:
            self._offset = self._offset * self._decay
            if not np.any(np.abs(self._offset) > 1e-12 * self.tau_max):    # glided out
                self._offset = None
        u = tau_raw.tolist()
        if tau_raw.shape != (2,) or not math.isfinite(u[0] + u[1]):
            raise FloatingPointError(f"law {self.law.name} returned a non-finite torque {tau_raw} at t = {t:.3f} s")
        tau = np.array(saturate(u, self._limits))
        self.tau_prev = tau
        return ControlOutput(tau, tau_raw, obs.r, goal, obs)

    def fill_gap(self, t0: float, enc0, t1: float, enc1, missing: int, base0=None, base1=None) -> None:
        """Run the law through ``missing`` sample instants that were never taken (realtime overruns).

        A discrete law written for a fixed Ts would otherwise see ``missing + 1`` periods of change in
        one period: the backward-difference velocities and a PID derivative jump by that factor (a
        kick) and the integrals lose the gap. The skipped samples are reconstructed by linear
        interpolation between the samples on either side (at ``t0`` and ``t1``) and stepped in order;
        their outputs are discarded, the next call answers the sample at ``t1``.
        """
        enc0, enc1 = np.asarray(enc0, dtype=float), np.asarray(enc1, dtype=float)
        b0 = None if base0 is None or base1 is None else np.asarray(base0, dtype=float)
        b1 = None if b0 is None else np.asarray(base1, dtype=float)
        for j in range(1, missing + 1):
            w = j / (missing + 1)
            self(t0 + w * (t1 - t0), (1.0 - w) * enc0 + w * enc1,
                 None if b0 is None else (1.0 - w) * b0 + w * b1)
