"""Sensors of the rig (OBM_SPEC §5): encoders, backward-difference velocity, base rate gyro."""
from __future__ import annotations

import math

import numpy as np


def quantize(q, res: float):
    """Encoder reading res·round(q/res) [rad] (res [rad] > 0; res = 0 means an ideal sensor).

    Rounds half to even (``np.rint``). A finite Python float takes the scalar route: ``round`` rounds the
    same way, and copysign restores the sign rint gives a zero reading, so both routes agree bit for bit.
    """
    if res <= 0.0:
        return q
    if type(q) is float and math.isfinite(q):
        return math.copysign(res * round(q / res), q)
    return res * np.rint(np.asarray(q) / res)


class BackwardDifference:
    """Velocity estimate (y_k − y_{k−1})/Ts of a sampled signal (§5); zero at the first sample.

    Works on Python floats (the signals are a few channels sampled one at a time): ``__call__`` takes
    a sequence of numbers and returns a list.

    Parameters
    ----------
    n : int
        Signal dimension.
    Ts : float
        Sampling period [s].
    """

    def __init__(self, n: int, Ts: float):
        self.Ts = float(Ts)
        self.prev = (0.0,) * n
        self.started = False

    def reset(self, y=None) -> None:
        """Forget history; with ``y`` the next difference is taken against it (bumpless start)."""
        self.started = y is not None
        if y is not None:
            self.prev = tuple(np.asarray(y, dtype=float).tolist())

    def __call__(self, y) -> list:
        y, Ts = tuple(y), self.Ts
        v = [(a - b) / Ts for a, b in zip(y, self.prev)] if self.started else [0.0] * len(y)
        self.prev = y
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

    NOISE_BLOCK = 1024   # standard normals drawn per generator call (the same sequence as one draw at a time)

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self._noise = iter(())
        self.bias = self.bias0

    def _standard_normal(self) -> float:
        """Next draw of the seeded N(0, 1) sequence (taken from the generator in blocks)."""
        w = next(self._noise, None)
        if w is None:
            self._noise = iter(self.rng.standard_normal(self.NOISE_BLOCK).tolist())
            w = next(self._noise)
        return w

    def sample(self, dqb_true: float, dt: float) -> float:
        """One reading of the true rate ``dqb_true`` [rad/s]; ``dt`` [s] since the previous one."""
        if self.drift > 0.0:
            self.bias += self.drift * math.sqrt(dt) * self._standard_normal()
        return float(dqb_true + self.bias + self.sigma * self._standard_normal())
