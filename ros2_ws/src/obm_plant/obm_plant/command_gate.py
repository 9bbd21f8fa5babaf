"""Torque-command validation of the plant node (ROS-free, unit-testable without rclpy)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .actuators import saturate


@dataclass
class CommandGate:
    """Validates torque commands: non-finite or wrong-length commands are rejected, out-of-range
    ones saturated; every case is counted. Accepted commands never exceed ``tau_max``."""

    tau_max: np.ndarray
    accepted: int = 0
    rejected_nonfinite: int = 0
    rejected_length: int = 0
    saturated: int = 0

    def check(self, effort) -> np.ndarray | None:
        """The torque to apply [N m], or None for a rejected command."""
        try:
            tau = np.asarray(effort, dtype=float)
        except (TypeError, ValueError):
            self.rejected_length += 1
            return None
        if tau.shape != (2,):
            self.rejected_length += 1
            return None
        u = tau.tolist()                        # Python floats: the checks below cost no array calls
        if not (math.isfinite(u[0]) and math.isfinite(u[1])):
            self.rejected_nonfinite += 1
            return None
        clipped = saturate(u, self.tau_max.tolist())
        if clipped[0] != u[0] or clipped[1] != u[1]:
            self.saturated += 1
        self.accepted += 1
        return np.array(clipped)

    def counters(self) -> dict:
        return {"commands_accepted": self.accepted, "commands_rejected_nonfinite": self.rejected_nonfinite,
                "commands_rejected_length": self.rejected_length, "commands_saturated": self.saturated}
