"""Selective combination of the filter bank (OBM_SPEC §10 item 4, [7.22]–[7.25]).

For each filter, with a-priori C P_k Cᵀ = s_k and innovation ν_k = y_k − C x̂_{k|k−1}:

    α_k  = s_k / (s_k + R)                                 predicted weight           [7.22]
    ν̄²_k = mean of ν² over the last n_m samples,  n_m = round(2π/(ω_max Δt))          [7.24]
    α̂_k  = (ν̄²_k − R) / ν̄²_k                               innovation-based weight    [7.23]
    selected  ⇔  α_k ≥ α̂_k  ⇔  ν̄²_k ≤ s_k + R                                       [7.25]

(spec Note: the hats were lost in print; this reading selects a filter whose actual innovation
variance does not exceed the one it predicts). The estimate is the mean of the selected filters'
outputs. Fallback (not in the monograph): when no active filter is selected, the active filter with
the smallest α̂_k − α_k = R/(s_k + R) − R/ν̄²_k is used alone.

The mean ν̄² is kept by a ring buffer of capacity ≥ n_m and a running sum, so the cost per sample is
O(number of filters). Statistics restart at every model rebuild (the filters restart too); until n_m
innovations exist the mean is over the ones available.
"""
from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def _select_step(innov, s_prior, rate_post, active, R, ring, sums, state, n_m):
    """Push ν² of this sample, select, combine. state = [head, count] (int64). Returns
    (combined rate, selected bitmask, fallback flag, number active). Missing sample: innov all NaN,
    statistics unchanged."""
    F = innov.shape[0]
    head, count = state[0], state[1]
    have = False
    for f in range(F):
        if active[f] and np.isfinite(innov[f]):
            have = True
            break
    if have:
        for f in range(F):
            v = innov[f] * innov[f] if (active[f] and np.isfinite(innov[f])) else 0.0
            if count >= n_m:
                sums[f] -= ring[head, f]
            ring[head, f] = v
            sums[f] += v
        head += 1
        if head >= n_m:
            head = 0
        if count < n_m:
            count += 1
        state[0], state[1] = head, count
    mask = 0
    acc = 0.0
    nsel = 0
    nact = 0
    best = -1
    best_val = np.inf
    for f in range(F):
        if not active[f]:
            continue
        nact += 1
        nu2 = sums[f] / count if count > 0 else 0.0
        s = s_prior[f]
        if nu2 <= s + R:
            mask |= 1 << f
            acc += rate_post[f]
            nsel += 1
        else:
            val = R / (s + R) - R / nu2
            if val < best_val:
                best_val = val
                best = f
    if nsel > 0:
        return acc / nsel, mask, False, nact
    if best >= 0:
        return rate_post[best], 1 << best, True, nact
    return np.nan, 0, False, nact


class SelectiveCombiner:
    """Innovation statistics and selection for a bank of ``n_filters`` filters.

    Parameters
    ----------
    n_filters : int
        Bank size N + 1.
    capacity : int
        Largest n_m that will be used (the FFT window length N_w suffices since ω_max ≥ 2π/T_FFT).
    """

    def __init__(self, n_filters: int, capacity: int):
        self.capacity = int(capacity)
        self.ring = np.zeros((self.capacity, int(n_filters)))
        self.sums = np.zeros(int(n_filters))
        self.state = np.zeros(2, dtype=np.int64)
        self.n_m = 1

    def reset(self, n_m: int) -> None:
        """Restart the statistics with window n_m samples (1 ≤ n_m ≤ capacity)."""
        if not 1 <= n_m <= self.capacity:
            raise ValueError(f"n_m = {n_m} outside 1…{self.capacity}")
        self.n_m = int(n_m)
        self.sums[:] = 0.0
        self.state[:] = 0

    def mean_sq_innovation(self) -> np.ndarray:
        """ν̄² per filter [(rad/s)²] (over the innovations available, at most n_m)."""
        c = int(self.state[1])
        return self.sums / c if c else np.zeros_like(self.sums)

    def step(self, bank):
        """Update with ``bank``'s latest innovations; returns (rate [rad/s], mask, fallback, n_active)."""
        return _select_step(bank.innov, bank.s_prior, bank.rate_post, bank.active, bank.R,
                            self.ring, self.sums, self.state, self.n_m)
