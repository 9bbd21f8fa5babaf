"""Base-oscillation profiles (OBM_SPEC §4, [2.7]–[2.11]).

Every base motion offers ``profile(t, left=False) -> (qb, dqb, ddqb)`` [rad, rad/s, rad/s²] for
scalar or array scenario time t [s]; ``left=True`` asks for the left limit where the profile jumps
(the velocity jumps at the onset), used for the last RK4 stage of an interval ending there. The base rests until the onset time, after which the profile runs with time
measured from onset. The ship-roll model of chapter 7 lives in :mod:`obm_plant.ship_roll`; a motion by
model name comes from :func:`obm_plant.base_motion.make_base_motion`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Bretschneider construction [2.8]–[2.11]
BRET_W0 = 0.24 * np.pi       # rad/s, modal frequency
BRET_WMIN = 0.2 * np.pi      # rad/s
BRET_WMAX = 0.4 * np.pi      # rad/s
BRET_N = 10
BRET_AS = np.pi              # significant amplitude parameter
BRET_TIME_SCALE = 5.0        # frequencies ×5 for the small-scale rig [2.11]


def bretschneider_components(seed: int, n: int = BRET_N):
    """Amplitudes, unscaled frequencies and phases of the Bretschneider roll [2.8]–[2.10].

    Parameters
    ----------
    seed : int
        Seed of the phase generator (φ_i uniform on [0, 2π), ``numpy.random.default_rng``).
    n : int
        Number of components nω.

    Returns
    -------
    A : ndarray
        Amplitudes [rad]; with the square root of [2.10] (spec §4 Note) 0.75°…1.81°.
    w : ndarray
        Unscaled angular frequencies ω_i [rad/s] (multiply by 5 for the rig, [2.11]).
    phi : ndarray
        Phases [rad].
    """
    i = np.arange(n)
    dw = (BRET_WMAX - BRET_WMIN) / (n - 1)
    w = BRET_WMIN + i * dw                                                              # [2.8]
    S = (1.25 / 4.0) * (BRET_W0**4 / w**5) * BRET_AS**2 * np.exp(-1.25 * (BRET_W0 / w) ** 4)  # [2.9]
    A = (w**2 / 9.8) * np.sqrt(2.0 * S * dw)                                            # [2.10]
    phi = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, n)
    return A, w, phi


@dataclass(frozen=True)
class SinusoidMotion:
    """qb(t) = Σ A_i sin(ω_i (t − t_on) + φ_i) for t ≥ t_on, at rest before [2.7].

    Parameters
    ----------
    A : array_like
        Amplitudes [rad].
    w : array_like
        Angular frequencies [rad/s].
    phi : array_like
        Phases [rad].
    onset : float
        Onset time t_on [s].
    """

    A: np.ndarray
    w: np.ndarray
    phi: np.ndarray
    onset: float = 0.0

    def profile(self, t, left: bool = False):
        """(qb, q̇b, q̈b) at t; ``left=True`` gives the left limit (at rest exactly at the onset)."""
        t = np.asarray(t, dtype=float)
        tau = t - self.onset
        on = tau > 0.0 if left else tau >= 0.0
        arg = np.multiply.outer(np.where(on, tau, 0.0), self.w) + self.phi
        s, c = np.sin(arg), np.cos(arg)
        qb = (s @ self.A) * on
        dqb = (c @ (self.A * self.w)) * on
        ddqb = -(s @ (self.A * self.w**2)) * on
        if qb.ndim == 0:
            return float(qb), float(dqb), float(ddqb)
        return qb, dqb, ddqb
