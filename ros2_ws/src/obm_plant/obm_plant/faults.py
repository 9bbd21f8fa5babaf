"""Fault injection at the plant's boundary, ROS-free so it is unit-testable.

The plant node applies these to what it receives (commands: dropped, duplicated, delayed, a torque
spike request far beyond the limits) and to what it publishes (gyro dropout or NaN burst, encoder stuck at its
value), each switched on by a ``fault.*`` node parameter and counted, so a run's bag and
diagnostics account for every injected fault. Windows are ``[t_start, t_end)`` in sample time [s];
``t_end <= t_start`` is off. Random faults draw from their own seeded generator.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _in(window, t: float) -> bool:
    return len(window) == 2 and window[1] > window[0] and window[0] <= t < window[1]


@dataclass
class FaultConfig:
    command_drop: float = 0.0            # fraction of received commands discarded
    command_duplicate: float = 0.0       # fraction received twice (the copy is stale)
    command_delay: float = 0.0           # delay [s wall] of a delayed command
    command_delay_fraction: float = 1.0  # fraction of commands delayed when command_delay > 0
    torque_spike: tuple = (0.0, 0.0)     # window: the received torque replaced by spike_torque
    spike_torque: float = 100.0          # N m, far beyond the limits
    gyro_dropout: tuple = (0.0, 0.0)     # window: no gyro message
    gyro_nan: tuple = (0.0, 0.0)         # window: NaN gyro rate
    encoder_stuck: tuple = (0.0, 0.0)    # window: encoders hold their value at the window's start
    seed: int = 0

    @property
    def active(self) -> bool:
        return bool(self.command_drop or self.command_duplicate or self.command_delay
                    or any(w[1] > w[0] for w in (self.torque_spike, self.gyro_dropout, self.gyro_nan,
                                                 self.encoder_stuck)))


@dataclass
class FaultInjector:
    cfg: FaultConfig
    counts: dict = field(default_factory=lambda: dict.fromkeys(
        ("commands_dropped", "commands_duplicated", "commands_delayed", "torque_spikes", "gyro_dropped",
         "gyro_nan", "encoder_stuck_samples"), 0))

    def __post_init__(self):
        self._rng = np.random.default_rng(self.cfg.seed)
        self._held = None

    def command(self) -> str:
        """What happens to a received command: 'drop', 'duplicate', 'delay' or 'deliver'."""
        c = self.cfg
        if c.command_drop and self._rng.random() < c.command_drop:
            self.counts["commands_dropped"] += 1
            return "drop"
        if c.command_duplicate and self._rng.random() < c.command_duplicate:
            self.counts["commands_duplicated"] += 1
            return "duplicate"
        if c.command_delay > 0 and self._rng.random() < c.command_delay_fraction:
            self.counts["commands_delayed"] += 1
            return "delay"
        return "deliver"

    def effort(self, t: float, effort):
        if effort is not None and _in(self.cfg.torque_spike, t):
            self.counts["torque_spikes"] += 1
            return np.full(np.shape(effort), self.cfg.spike_torque)
        return effort

    def gyro(self, t: float, y: float):
        """The gyro reading to publish, NaN, or None (dropped)."""
        if _in(self.cfg.gyro_dropout, t):
            self.counts["gyro_dropped"] += 1
            return None
        if _in(self.cfg.gyro_nan, t):
            self.counts["gyro_nan"] += 1
            return float("nan")
        return y

    def encoder(self, t: float, enc):
        if _in(self.cfg.encoder_stuck, t):
            if self._held is None:
                self._held = np.array(enc, dtype=float)
            self.counts["encoder_stuck_samples"] += 1
            return self._held
        self._held = None
        return enc
