"""Sensors of the rig (OBM_SPEC §5): encoders, backward-difference velocity, base rate gyro."""
from __future__ import annotations

import numpy as np


def quantize(q, res: float):
    """Encoder reading res·round(q/res) [rad] (res [rad] > 0; res = 0 means an ideal sensor)."""
    if res <= 0.0:
        return q
    return res * np.round(np.asarray(q) / res)


class BackwardDifference:
    """Velocity estimate (y_k − y_{k−1})/Ts of a sampled signal (§5); zero at the first sample.

    Parameters
    ----------
    n : int
        Signal dimension.
    Ts : float
        Sampling period [s].
    """

    def __init__(self, n: int, Ts: float):
        self.Ts = float(Ts)
        self.prev = np.zeros(n)
        self.started = False

    def reset(self, y=None) -> None:
        """Forget history; with ``y`` the next difference is taken against it (bumpless start)."""
        self.started = y is not None
        if y is not None:
            self.prev = np.array(y, dtype=float)

    def __call__(self, y) -> np.ndarray:
        y = np.asarray(y, dtype=float)
        v = (y - self.prev) / self.Ts if self.started else np.zeros_like(y)
        self.prev = y.copy()
        self.started = True
        return v


class RateGyro:
    """Rate gyro on the base: y = q̇b + b + w, w ~ N(0, σ²) white, b = bias + random walk (§5).

    Parameters
    ----------
    sigma : float
        White-noise standard deviation [rad/s] (8°/s in chapter 7).
    seed : int
        Seed of the noise generator (``numpy.random.default_rng``).
    bias : float
        Constant bias [rad/s] (default 0; not in the monograph).
    drift : float
        Random-walk intensity of the bias [rad/s/√s] (default 0; not in the monograph).
    """

    def __init__(self, sigma: float, seed: int = 0, bias: float = 0.0, drift: float = 0.0):
        self.sigma, self.bias0, self.drift, self.seed = float(sigma), float(bias), float(drift), int(seed)
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.bias = self.bias0

    def sample(self, dqb_true: float, dt: float) -> float:
        """One reading of the true rate ``dqb_true`` [rad/s]; ``dt`` [s] since the previous one."""
        if self.drift > 0.0:
            self.bias += self.drift * np.sqrt(dt) * self.rng.standard_normal()
        return float(dqb_true + self.bias + self.sigma * self.rng.standard_normal())
