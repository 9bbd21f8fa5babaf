"""PID baseline on the joint tracking error (OBM_SPEC §8, [5.1]–[5.2]).

    τ_i = FP_i e_i + FD_i ė_i + FI_i ∫ e_i dt,   e = r − q

with ė the backward difference of e and ∫e the rectangular sum, both from encoder samples.
Default gains (optimised by the monograph on attitude-global, double frequency):
FP = (2.3, 0.32), FD = (0.05, 0.01), FI = (2.9, 0.19).
"""
from __future__ import annotations

import numpy as np

from .base import LawError, Observation

DEFAULT_GAINS = {"FP": (2.3, 0.32), "FD": (0.05, 0.01), "FI": (2.9, 0.19)}


class PID:
    name = "PID"

    def __init__(self, FP=DEFAULT_GAINS["FP"], FD=DEFAULT_GAINS["FD"], FI=DEFAULT_GAINS["FI"]):
        self.FP, self.FD, self.FI = (np.asarray(g, dtype=float) for g in (FP, FD, FI))
        for key, g in (("FP", self.FP), ("FD", self.FD), ("FI", self.FI)):
            if g.shape != (2,) or not np.all(np.isfinite(g)):
                raise LawError(f"PID gain {key} must be two finite numbers, got {g.tolist()}")
        self.integral = np.zeros(2)
        self.e_prev = None

    def reset(self, obs: Observation, tau0=None) -> None:
        """Zero state, or (with ``tau0``) the integral that makes the first output equal ``tau0``."""
        self.e_prev = obs.e.copy()
        self.integral = np.zeros(2)
        if tau0 is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                I = (np.asarray(tau0, float) - self.FP * obs.e) / self.FI - obs.e * obs.Ts
            self.integral = np.where(self.FI != 0.0, I, 0.0)

    def step(self, obs: Observation) -> np.ndarray:
        e = obs.e
        de = np.zeros(2) if self.e_prev is None else (e - self.e_prev) / obs.Ts
        self.e_prev = e
        self.integral = self.integral + e * obs.Ts
        return self.FP * e + self.FD * de + self.FI * self.integral


def pid_factory(name, scenario, params):
    gains = dict(scenario.controller.get("gains") or {}) if scenario is not None else {}
    unknown = set(gains) - set(DEFAULT_GAINS)
    if unknown:
        raise LawError(f"controller.gains key {sorted(unknown)[0]!r} is unknown; allowed: FP, FD, FI")
    return PID(**{k: gains.get(k, v) for k, v in DEFAULT_GAINS.items()})
