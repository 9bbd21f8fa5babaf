"""Drift-compensated trapezoidal integration (OBM_SPEC §10 item 5, [7.26]–[7.27]).

    I_j = I_{j−1} + (Δt/2)(r_j + r_{j−1}),  I_0 = 0                                    [7.26]
    q̂_j = I_j − (1/n_m) Σ_{l=j−n_m+1}^{j} I_l          once compensation is active       [7.27]

r is a rate [rad/s], I and q̂ angles [rad]. The moving mean is taken over the *uncompensated*
integral (reading documented in docs/estimation.md): it is exactly zero for a sinusoid whose period
is n_m Δt, removes any constant offset (the unknown initial angle) completely, and turns the ramp of
a constant rate bias b into the bounded constant b (n_m − 1) Δt / 2 (the causal mean's lag).

Several channels are integrated in lock step (the estimator integrates the combination, every single
filter and the raw gyro); the history is a ring buffer of ``capacity`` ≥ n_m samples with running
sums, recomputed exactly whenever n_m changes, so the cost per sample is O(channels).
"""
from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def _integ_step(r, dt, I, r_prev, ring, sums, state, n_m, weight, out):
    """state = [head, count, started] (int64). Writes I − weight·mean into out (weight ∈ [0, 1])."""
    C = I.shape[0]
    cap = ring.shape[0]
    head, count = state[0], state[1]
    if state[2] == 0:
        for c in range(C):
            I[c] = 0.0
        state[2] = 1
    else:
        for c in range(C):
            I[c] += 0.5 * dt * (r[c] + r_prev[c])
    for c in range(C):
        r_prev[c] = r[c]
    # moving sum over the last n_m values of I (ring holds the last cap values)
    old = head - n_m
    if old < 0:
        old += cap
    for c in range(C):
        if count >= n_m:
            sums[c] -= ring[old, c]
        ring[head, c] = I[c]
        sums[c] += I[c]
    head += 1
    if head >= cap:
        head = 0
    if count < cap:
        count += 1
    state[0], state[1] = head, count
    use = weight > 0.0 and count >= n_m
    for c in range(C):
        out[c] = I[c] - weight * sums[c] / n_m if use else I[c]
    return use


class DriftCompensatedIntegrator:
    """Trapezoidal integral of ``n_channels`` rates with moving-mean drift compensation.

    Parameters
    ----------
    n_channels : int
        Number of rates integrated together.
    capacity : int
        Largest n_m that will be used (ring-buffer length).
    dt : float
        Sampling period Δt [s].
    """

    def __init__(self, n_channels: int, capacity: int, dt: float):
        self.dt = float(dt)
        self.capacity = int(capacity)
        C = int(n_channels)
        self.I = np.zeros(C)
        self.r_prev = np.zeros(C)
        self.ring = np.zeros((self.capacity, C))
        self.sums = np.zeros(C)
        self.state = np.zeros(3, dtype=np.int64)
        self.out = np.zeros(C)
        self.n_m = 1

    def reset(self) -> None:
        """Forget everything (next sample starts the integral at 0)."""
        self.I[:] = 0.0
        self.r_prev[:] = 0.0
        self.sums[:] = 0.0
        self.state[:] = 0
        self.out[:] = 0.0

    def set_window(self, n_m: int) -> None:
        """Use a moving mean over n_m samples (1 ≤ n_m ≤ capacity); running sums recomputed exactly."""
        if not 1 <= n_m <= self.capacity:
            raise ValueError(f"n_m = {n_m} outside 1…{self.capacity}")
        self.n_m = int(n_m)
        head, count = int(self.state[0]), int(self.state[1])
        k = min(self.n_m, count)
        idx = (head - 1 - np.arange(k)) % self.capacity
        self.sums[:] = self.ring[idx].sum(axis=0)   # all values if fewer than n_m exist

    def step(self, r, compensate: float = 1.0) -> np.ndarray:
        """Integrate rates r (n_channels,) [rad/s]; returns the angles (n_channels,) [rad] (a view,
        overwritten at the next call).

        ``compensate`` ∈ [0, 1] weights the subtracted moving mean (True/1 = [7.27], False/0 = plain
        integral; intermediate values fade the compensation in). It applies once n_m values exist."""
        _integ_step(np.asarray(r, dtype=float), self.dt, self.I, self.r_prev, self.ring, self.sums,
                    self.state, self.n_m, float(compensate), self.out)
        return self.out
