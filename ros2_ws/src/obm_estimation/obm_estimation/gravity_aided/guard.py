"""The gravity-aided EKF's consistency guard: a windowed test of its normalised innovations.

A filter whose model is right has innovations ν_k with E[ν_kᵀ S_k⁻¹ ν_k] = m (m = 3 measurements;
m / noise_inflation² with the inflated measurement noise of ``GravityAidedConfig``, 0.75 by default).
When the arm is not the arm the model describes (a compliant transmission, an unknown friction
torque, a wrong payload far outside its prior) the innovations are explained by a wrong base angle
and the NIS grows by orders of magnitude (docs/estimation.md, "the consistency guard"). The guard
keeps an exponential mean of each bank member's NIS,

    n̄_{m,k} = n̄_{m,k−1} + a (NIS_{m,k} − n̄_{m,k−1}),   a = min(1, Ts / T_w),   n̄_k = min_m n̄_{m,k},

so it tests the arm's model, not the choice of base model: at the onset of a base motion the band
member is surprised while the white-jerk member explains it, and n̄ stays low. It *holds* (the estimator hands out its gyro-only fallback) from the first sample with n̄_k > N_trip
until n̄ has stayed below N_release for T_r · 2^(n−1) after its n-th trip (a short surprise, such as
the onset of a base motion the band model did not expect, costs T_r; a model that stays wrong is
held ever longer). A non-finite NIS (a skipped sample, a failed member) leaves that member's mean as it is.
The estimator sets both levels as multiples of the consistent mean m / noise_inflation²
(``guard_nis`` and :data:`RELEASE_RATIO`).
"""
from __future__ import annotations

import math

import numpy as np

#: the release level as a multiple of the consistent NIS mean: above the windowed minimum's typical
#: level when the model fits (its median is 0.97-1.09x the consistent mean on the ideal rig's ship
#: cells, docs/estimation.md), so a model that fits again is released
RELEASE_RATIO = 1.5


class ConsistencyGuard:
    """Windowed-NIS test with hysteresis.

    Parameters
    ----------
    trip : float
        N_trip: hold when the NIS mean exceeds it (> 0).
    release : float
        N_release: the mean must stay below it to release (0 < N_release < N_trip).
    window_s : float
        T_w, the time constant of the exponential mean [s].
    recover_s : float
        T_r, how long the mean must stay below N_release before the first release [s]; doubled
        after every further trip.
    dt : float
        Sampling period [s].
    """

    def __init__(self, trip: float, release: float, window_s: float, recover_s: float, dt: float,
                 members: int = 1):
        if not 0.0 < release < trip:
            raise ValueError(f"guard levels need 0 < release < trip (got {release!r}, {trip!r})")
        self.trip, self.release = float(trip), float(release)
        self.a = min(1.0, float(dt) / float(window_s))
        self.n_recover = max(1, int(math.ceil(float(recover_s) / float(dt) - 1e-9)))
        self.max_doublings = 10          # the longest release wait: 2^10 T_r
        self.means = np.zeros(int(members))
        self.reset()

    def reset(self) -> None:
        self.means[:] = 0.0
        self.mean = 0.0
        self.holding = False
        self.calm = 0            # consecutive samples with the mean below the release level
        self.trips = 0

    def step(self, nis) -> bool:
        """Update with one sample's NIS of every member (a sequence); returns whether the guard
        holds after it."""
        m = self.means
        for i, v in enumerate(nis):
            if math.isfinite(v):
                m[i] += self.a * (v - m[i])
        self.mean = float(m.min())
        if not self.holding:
            if self.mean > self.trip:
                self.holding, self.calm = True, 0
                self.trips += 1
        else:
            self.calm = self.calm + 1 if self.mean < self.release else 0
            if self.calm >= self.n_recover << min(self.trips - 1, self.max_doublings):
                self.holding = False
        return self.holding

    def run(self, nis) -> np.ndarray:
        """:meth:`step` over a record, ``nis`` (members, K): the (K,) boolean array of samples on
        which the guard holds."""
        nis = np.asarray(nis, dtype=float)
        return np.fromiter((self.step(nis[:, k].tolist()) for k in range(nis.shape[1])), dtype=bool,
                           count=nis.shape[1])
