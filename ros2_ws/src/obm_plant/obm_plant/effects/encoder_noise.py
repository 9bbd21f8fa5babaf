"""Encoder edge noise: a count that flickers at a boundary.

A quadrature encoder's edges jitter (disc eccentricity, vibration, comparator noise), so an angle
near a count boundary reads one count or the next from sample to sample. Modelled as a small
Gaussian jitter of the angle *before* quantisation (§5):

    y = res · round((q + σ_e res w) / res),   w ~ N(0, 1) white, σ_e [quanta]

With σ_e ≪ 1 the reading is the ideal one except within a few σ_e·res of a boundary, where it
flickers by ±1 count; the backward-difference velocity (§5) turns each flicker into a ±res/Ts
spike, which a controller's derivative gain turns into torque.
"""
from __future__ import annotations

import numpy as np


class EdgeNoise:
    """Seeded jitter draws for the encoders (qb, q1, q2).

    Parameters
    ----------
    sigma_quanta : float
        σ_e, the jitter's standard deviation in encoder quanta.
    seed : int
        Seed of ``numpy.random.default_rng``.
    """

    BLOCK = 1024

    def __init__(self, sigma_quanta: float, seed: int):
        self.sigma = float(sigma_quanta)
        self.rng = np.random.default_rng(int(seed))
        self._buf = np.zeros((0, 3))
        self._i = 0

    def draws(self, n: int) -> np.ndarray:
        """The next n jitter triples w (qb, q1, q2), N(0, 1) (blocks of the same sequence)."""
        return self.rng.standard_normal((n, 3))

    def take(self, n: int) -> np.ndarray:
        """The next n triples (n, 3), the same values n calls of :meth:`next` would give."""
        rows = [self._buf[self._i:]]
        have = len(rows[0])
        while have < n:
            self._buf, self._i = self.draws(self.BLOCK), 0
            rows.append(self._buf)
            have += self.BLOCK
        out = np.concatenate(rows)[:n]
        self._i = len(self._buf) - (have - n)
        return out

    def next(self) -> tuple:
        if self._i >= len(self._buf):
            self._buf, self._i = self.draws(self.BLOCK), 0
        w = self._buf[self._i]
        self._i += 1
        return float(w[0]), float(w[1]), float(w[2])
