"""Timing statistics of the plant node (command latency, tick lateness) in preallocated storage."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

HISTOGRAM_BINS = 50_000     # bins of a running summary: with 1 µs bins, 0 .. 50 ms, the rest in the last bin
BLOCK = 250                 # bins per block of the histogram's block counts (HISTOGRAM_BINS / BLOCK blocks)


@dataclass
class TimingStats:
    """Preallocated samples of a timing quantity [µs] with percentiles (no growing lists).

    ``bin_us`` > 0 also keeps a histogram of ``bin_us``-wide bins (:data:`HISTOGRAM_BINS`), so that a
    running summary (``summary(exact=False)``, the periodic /diagnostics) costs the same at every
    point of a run: a percentile of every value so far costs O(n), ~1 ms at 60,000 values, which at
    1 kHz is a skipped sample every second late in a run (measured). A percentile from the histogram
    is the centre of the bin holding the lower of the two values np.percentile interpolates between
    (``method="lower"``): within ``bin_us`` / 2 of it below the last bin (which reads as its lower edge).
    The histogram also keeps counts per block of :data:`BLOCK` bins, so that the bin holding a rank is
    found by summing 200 block counts and then the 250 bins of one block, not all 50,000 bins: a
    cumulative sum over 50,000 bins (400 kB, twice per summary) cost 30 µs hot and, in a realtime run
    at 1 kHz, most of the plant's 0.7 ms status, one skipped sample a second (measured; docs/rig.md).
    """

    capacity: int
    bin_us: float = 0.0
    values: np.ndarray = field(init=False)
    n: int = 0

    def __post_init__(self):
        self.values = np.zeros(max(1, self.capacity))
        self._hist = np.zeros(HISTOGRAM_BINS, dtype=np.int64) if self.bin_us > 0 else None
        self._blocks = np.zeros(HISTOGRAM_BINS // BLOCK, dtype=np.int64) if self.bin_us > 0 else None
        self._max = -np.inf

    def add(self, v: float) -> None:
        self.values[self.n % len(self.values)] = v
        self.n += 1
        if self._hist is not None:
            i = min(max(int(v / self.bin_us), 0), HISTOGRAM_BINS - 1)
            self._hist[i] += 1
            self._blocks[i // BLOCK] += 1
            if v > self._max:
                self._max = v

    def summary(self, exact: bool = True) -> dict:
        """p50, p99, max and n of every value so far (of the last ``capacity`` if more were added);
        ``exact=False`` with a histogram: from the histogram (constant cost; every value counted)."""
        if not exact and self._hist is not None and self.n:
            cdf_blocks = np.cumsum(self._blocks)
            out = {}
            for name, q in (("p50", 0.5), ("p99", 0.99)):
                rank = int(np.floor(q * (self.n - 1)))        # the lower of np.percentile's two ranks
                j = int(np.searchsorted(cdf_blocks, rank + 1))     # the block holding it, then its bin
                before = int(cdf_blocks[j - 1]) if j else 0
                i = j * BLOCK + int(np.searchsorted(np.cumsum(self._hist[j * BLOCK:(j + 1) * BLOCK]),
                                                    rank + 1 - before))
                out[name] = (i + 0.5) * self.bin_us if i < HISTOGRAM_BINS - 1 else i * self.bin_us
            return {**out, "max": float(self._max), "n": int(self.n)}
        v = self.values[: min(self.n, len(self.values))]
        if v.size == 0:
            return {"p50": None, "p99": None, "max": None, "n": 0}
        p50, p99 = np.percentile(v, (50, 99))          # one partition for both
        return {"p50": float(p50), "p99": float(p99), "max": float(v.max()), "n": int(self.n)}
