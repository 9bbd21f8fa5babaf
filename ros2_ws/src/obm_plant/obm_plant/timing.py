"""Timing statistics of the plant node (command latency, tick lateness) in preallocated storage."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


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
        p50, p99 = np.percentile(v, (50, 99))          # one partition for both
        return {"p50": float(p50), "p99": float(p99), "max": float(v.max()), "n": int(self.n)}
