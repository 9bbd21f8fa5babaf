"""PID baseline on the joint tracking error (OBM_SPEC §8, [5.1]–[5.2]).

    τ_i = FP_i e_i + FD_i ė_i + FI_i ∫ e_i dt,   e = r − q

with ė the backward difference of e and ∫e the rectangular sum, both from encoder samples.
Default gains (optimised by the monograph on attitude-global, double frequency):
FP = (2.3, 0.32), FD = (0.05, 0.01), FI = (2.9, 0.19).
"""
from __future__ import annotations

import numpy as np

from .base import CompiledLaw, LawError, Observation, law_options

DEFAULT_GAINS = {"FP": (2.3, 0.32), "FD": (0.05, 0.01), "FI": (2.9, 0.19)}


class PID:
    """PID of [5.1]–[5.2]. The step runs on Python floats per joint (two-element arrays cost more than
    the sums themselves); the gains are read once, at construction."""

    name = "PID"

    def __init__(self, FP=DEFAULT_GAINS["FP"], FD=DEFAULT_GAINS["FD"], FI=DEFAULT_GAINS["FI"]):
        self.FP, self.FD, self.FI = (np.asarray(g, dtype=float) for g in (FP, FD, FI))
        for key, g in (("FP", self.FP), ("FD", self.FD), ("FI", self.FI)):
            if g.shape != (2,) or not np.all(np.isfinite(g)):
                raise LawError(f"PID gain {key} must be two finite numbers, got {g.tolist()}")
        self._gains = tuple(zip(self.FP.tolist(), self.FD.tolist(), self.FI.tolist()))   # per joint (FP, FD, FI)
        self.integral = (0.0, 0.0)
        self.e_prev = None

    def reset(self, obs: Observation, tau0=None) -> None:
        """Zero state, or (with ``tau0``) the integral that makes the first output equal ``tau0``."""
        self.e_prev = tuple(obs.e.tolist())
        self.integral = (0.0, 0.0)
        if tau0 is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                I = (np.asarray(tau0, float) - self.FP * obs.e) / self.FI - obs.e * obs.Ts
            self.integral = tuple(np.where(self.FI != 0.0, I, 0.0).tolist())

    def step(self, obs: Observation) -> np.ndarray:
        (e1, e2), Ts = obs.e.tolist(), obs.Ts
        (P1, D1, I1), (P2, D2, I2) = self._gains
        de1, de2 = (0.0, 0.0) if self.e_prev is None else ((e1 - self.e_prev[0]) / Ts, (e2 - self.e_prev[1]) / Ts)
        self.e_prev = (e1, e2)
        s1, s2 = self.integral
        self.integral = s1, s2 = s1 + e1 * Ts, s2 + e2 * Ts
        return np.array((P1 * e1 + D1 * de1 + I1 * s1, P2 * e2 + D2 * de2 + I2 * s2))

    def compiled_state(self) -> CompiledLaw | None:
        """Gains and a copy of the state for the compiled engine (None for a subclass, whose step may differ)."""
        if type(self) is not PID:
            return None
        started = self.e_prev is not None
        e1, e2 = self.e_prev if started else (0.0, 0.0)
        return CompiledLaw("pid", gains=np.array(self._gains, dtype=float),
                           state=np.array((e1, e2, *self.integral, float(started))))


def pid_factory(name, scenario, params):
    """``factory(name, scenario, params)`` for the law registry: the block's gains, the defaults for the rest."""
    gains = law_options(name, scenario).gains
    given = gains.model_dump(exclude_none=True) if gains is not None else {}
    return PID(**{k: given.get(k, v) for k, v in DEFAULT_GAINS.items()})
