"""ROS-free pieces of the plant node: command gate, watchdog, timing statistics, realtime ZOH.

The node (:mod:`obm_plant.plant_node`) only wires these to topics and timers, so each behaviour is
unit-testable without rclpy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .oscillation import make_base_motion
from .params import RigParams, load_rig_params, with_payload
from .plant import Plant
from .sensors import RateGyro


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
        if not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
            self.rejected_nonfinite += 1
            return None
        clipped = np.minimum(np.maximum(tau, -self.tau_max), self.tau_max)
        if not np.array_equal(clipped, tau):
            self.saturated += 1
        self.accepted += 1
        return clipped

    def counters(self) -> dict:
        return {"commands_accepted": self.accepted, "commands_rejected_nonfinite": self.rejected_nonfinite,
                "commands_rejected_length": self.rejected_length, "commands_saturated": self.saturated}


@dataclass
class Watchdog:
    """Counts consecutive control periods without a valid command; after ``limit`` of them the
    torque drops to zero (the motor drivers' safe state) until a valid command arrives again."""

    limit: int = 5
    consecutive: int = 0
    misses: int = 0
    trips: int = 0
    tripped: bool = False

    def command(self) -> None:
        self.consecutive = 0
        self.tripped = False

    def miss(self) -> bool:
        """Register a missed period; True while the watchdog holds zero torque."""
        self.misses += 1
        self.consecutive += 1
        if self.consecutive >= self.limit and not self.tripped:
            self.tripped = True
            self.trips += 1
        return self.tripped


@dataclass
class TimingStats:
    """Preallocated samples of a timing quantity [µs] with percentiles (no growing lists)."""

    capacity: int
    values: np.ndarray = field(init=False)
    n: int = 0

    def __post_init__(self):
        self.values = np.zeros(max(1, self.capacity))

    def add(self, v: float) -> None:
        self.values[self.n % len(self.values)] = v
        self.n += 1

    def summary(self) -> dict:
        v = self.values[: min(self.n, len(self.values))]
        if v.size == 0:
            return {"p50": None, "p99": None, "max": None, "n": 0}
        return {"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99)), "max": float(v.max()),
                "n": int(self.n)}


def advance_segments(plant: Plant, segments, h_max: float) -> None:
    """Integrate the plant over consecutive (duration [s], torque) segments (ZOH from arrival).

    Each segment gets ceil(duration / h_max) RK4 steps, so arbitrary realtime intervals keep the step
    size of the lockstep integrator.
    """
    for dt, tau in segments:
        if dt > 0.0:
            plant.advance(tau, dt, nsub=max(1, int(math.ceil(dt / h_max - 1e-9))))


def build_rig(scenario, nominal: RigParams | None = None):
    """True parameters, plant, gyro and torque limits of a scenario (shared by runner and plant_node).

    Returns ``(true_params, plant, gyro, tau_max)``; the plant carries the scenario's payload, base
    motion, encoder resolution, integrator substeps and torque limits (motor limits × scale).
    """
    nominal = nominal or load_rig_params()
    true_params = with_payload(nominal, scenario.payload_width_mm)
    osc = dict(scenario.oscillation)
    model = osc.pop("model")
    osc.pop("onset", None)
    if model == "ship_roll":      # the ship roll is precomputed over the run (plus a margin for realtime)
        osc.setdefault("duration", max(scenario.duration - scenario.onset, 0.0) + 1.0)
    base = make_base_motion(model, onset=scenario.onset, **osc)
    plant = Plant(true_params, base, substeps=scenario.substeps, encoder_res=scenario.encoder_res)
    g = scenario.gyro
    gyro = RateGyro(scenario.gyro_sigma, seed=int(g.get("seed", 1)), bias=math.radians(g.get("bias_deg_s", 0.0)),
                    drift=math.radians(g.get("drift_deg_s_sqrt_s", 0.0)))
    tau_max = np.asarray(nominal.tau_max) * scenario.torque_limit_scale
    plant.tau_max = tau_max
    return true_params, plant, gyro, tau_max
