"""FFT-based harmonic model of the gyro signal (OBM_SPEC §10 item 1, [7.1]–[7.6]).

Over a window of the last T_FFT seconds of gyro samples (N_w = round(T_FFT/Δt) samples) the FFT
gives the n dominant modes y(τ) ≈ Σ_i a_i sin(ω_i τ + φ_i) (a_i [rad/s], ω_i [rad/s], φ_i [rad]).
Each mode is a harmonic oscillator with state x_i = [a_i sin(ω_i t + φ_i), ω_i a_i cos(ω_i t + φ_i)]ᵀ,

    ẋ = A x,  A = blockdiag([[0, 1], [−ω_i², 0]]),  y = C x,  C = [1 0 1 0 …]      [7.1]–[7.5]
    Ā = exp(A Δt) = blockdiag([[cos ω_iΔt, sin(ω_iΔt)/ω_i], [−ω_i sin ω_iΔt, cos ω_iΔt]])  [7.6]

(no process noise). Only the 2×2 diagonal blocks of Ā are stored (shape (n, 2, 2)).

Mode picking: the n bins k = 1…⌊(N_w−1)/2⌋ of largest |Y_k| (DC and, for even N_w, the Nyquist
bin are excluded); a_k = 2|Y_k|/N_w, ω_k = 2πk/(N_w Δt), φ_k = arg Y_k + π/2, so the bin-centred
frequencies are exact for signals periodic in the window and within half a bin (π/T_FFT) otherwise.
A window has *no dominant mode* (a base at rest) when its largest bin power does not exceed κ times
the noise floor, estimated as median(|Y_k|²)/ln 2 (the mean of the exponentially distributed bin
power of white noise), or when all bins vanish. κ is set from the probability p_fa that a window of
pure white noise would pass: with K bins, P(max_k |Y_k|² > κ·mean) = 1 − (1 − e^{−κ})^K, so
κ = −ln(1 − (1 − p_fa)^{1/K}) (κ ≈ 7.0 for K = 55, p_fa = 0.05), which keeps the detector's
behaviour independent of the sampling rate.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LN2 = float(np.log(2.0))


@dataclass(frozen=True)
class HarmonicModel:
    """n harmonic modes y(t) = Σ a_i sin(ω_i t + φ_i), t [s] from the model's time origin.

    Attributes
    ----------
    a : ndarray (n,)
        Amplitudes [units of the signal, here rad/s], sorted by decreasing amplitude.
    w : ndarray (n,)
        Angular frequencies ω_i [rad/s] (> 0).
    phi : ndarray (n,)
        Phases φ_i [rad] at t = 0.
    """

    a: np.ndarray
    w: np.ndarray
    phi: np.ndarray

    @property
    def n(self) -> int:
        return int(self.a.shape[0])

    @property
    def omega_max(self) -> float:
        """ω_max: frequency of the largest-amplitude mode [rad/s] (§10 item 1)."""
        return float(self.w[int(np.argmax(self.a))])

    def shifted(self, t0: float) -> "HarmonicModel":
        """Same signal with the time origin moved to t0 [s] ("time index restarts", §10 item 1)."""
        return HarmonicModel(self.a, self.w, np.mod(self.phi + self.w * t0, 2.0 * np.pi))

    def signal(self, t):
        """y(t) = Σ a_i sin(ω_i t + φ_i) = C x(t)."""
        return np.sin(np.multiply.outer(np.asarray(t, float), self.w) + self.phi) @ self.a

    def states(self, t):
        """Model states x(t), shape (..., 2n): [a_i sin(ω_i t + φ_i), ω_i a_i cos(ω_i t + φ_i)] per mode."""
        arg = np.multiply.outer(np.asarray(t, float), self.w) + self.phi
        x = np.empty(arg.shape[:-1] + (2 * self.n,))
        x[..., 0::2] = self.a * np.sin(arg)
        x[..., 1::2] = self.w * self.a * np.cos(arg)
        return x

    def A(self) -> np.ndarray:
        """Continuous-time system matrix A (2n × 2n) [7.3]."""
        A = np.zeros((2 * self.n, 2 * self.n))
        for i, wi in enumerate(self.w):
            A[2 * i, 2 * i + 1] = 1.0
            A[2 * i + 1, 2 * i] = -wi * wi
        return A

    def C(self) -> np.ndarray:
        """Output row C = [1 0 1 0 …] (1 × 2n) [7.4]."""
        C = np.zeros((1, 2 * self.n))
        C[0, 0::2] = 1.0
        return C

    def transition_blocks(self, dt: float) -> np.ndarray:
        """Diagonal 2×2 blocks of Ā = exp(A Δt) [7.6], shape (n, 2, 2); dt [s]."""
        c, s = np.cos(self.w * dt), np.sin(self.w * dt)
        blk = np.empty((self.n, 2, 2))
        blk[:, 0, 0], blk[:, 0, 1] = c, s / self.w
        blk[:, 1, 0], blk[:, 1, 1] = -self.w * s, c
        return blk

    def transition(self, dt: float) -> np.ndarray:
        """Full Ā = exp(A Δt) (2n × 2n) assembled from :meth:`transition_blocks`."""
        blk = self.transition_blocks(dt)
        T = np.zeros((2 * self.n, 2 * self.n))
        for i in range(self.n):
            T[2 * i:2 * i + 2, 2 * i:2 * i + 2] = blk[i]
        return T


def detection_threshold(K: int, p_fa: float) -> float:
    """κ such that the largest of K white-noise bin powers exceeds κ·mean with probability p_fa."""
    if not 0.0 < p_fa < 1.0:
        raise ValueError(f"p_fa must be in (0, 1) (got {p_fa!r})")
    return float(-np.log(-np.expm1(np.log1p(-p_fa) / K)))


def identify_modes(y, dt: float, n: int, p_fa: float = 0.05):
    """Dominant modes of a window of samples by FFT ([7.1]–[7.2]).

    Parameters
    ----------
    y : array_like (N_w,)
        Window of samples, oldest first, sampled every ``dt``; time origin τ = 0 at ``y[0]``.
    dt : float
        Sampling period Δt [s].
    n : int
        Number of modes to keep (≤ ⌊(N_w−1)/2⌋).
    p_fa : float
        False-alarm probability of the dominant-mode detector on pure white noise (see module doc).

    Returns
    -------
    HarmonicModel or None
        The n largest modes, sorted by amplitude, time origin at ``y[0]``; None when the window has
        no dominant mode.
    """
    y = np.asarray(y, dtype=float)
    N = y.shape[0]
    K = (N - 1) // 2
    if n < 1 or n > K:
        raise ValueError(f"n_modes = {n} needs a window of at least {2 * n + 1} samples (got {N})")
    Y = np.fft.rfft(y)[1:K + 1]
    p = Y.real**2 + Y.imag**2
    pmax = float(p.max())
    floor = float(np.median(p)) / LN2
    if not np.isfinite(pmax) or not (pmax > 0.0) or not (pmax > detection_threshold(K, p_fa) * floor):
        return None
    idx = np.argsort(p)[::-1][:n]
    a = 2.0 * np.abs(Y[idx]) / N
    w = 2.0 * np.pi * (idx + 1) / (N * dt)
    phi = np.mod(np.angle(Y[idx]) + 0.5 * np.pi, 2.0 * np.pi)
    return HarmonicModel(a, w, phi)


def initial_conditions(model: HarmonicModel, y, dt: float, r_floor: float = 1e-12):
    """Filter initial values at a model rebuild (§10 item 2).

    The window ``y`` (N_w samples, time origin at ``y[0]``) ends one sample before the first filtered
    sample, whose time becomes the new origin t = 0 (at τ = N_w Δt).

    Parameters
    ----------
    model : HarmonicModel
        Modes identified on ``y`` (origin at ``y[0]``).
    y : array_like (N_w,)
        The window of samples [rad/s].
    dt : float
        Sampling period [s].
    r_floor : float
        Lower bound of R relative to the window's mean square (keeps R > 0 for noise-free data).

    Returns
    -------
    model0 : HarmonicModel
        The model with its time origin moved to the first filtered sample.
    x0 : ndarray (2n,)
        x̂_{0|−1} = x(0) of the model.
    P0 : ndarray (2n, 2n)
        Sample covariance (ddof = 1) of the model states over the window.
    R : float
        Variance of the residual y − Σ a_i sin(ω_i τ + φ_i) over the window [(rad/s)²].
    """
    y = np.asarray(y, dtype=float)
    N = y.shape[0]
    tau = np.arange(N) * dt
    X = model.states(tau)
    P0 = np.cov(X, rowvar=False, ddof=1)
    P0 = 0.5 * (P0 + P0.T)
    R = float(np.var(y - model.signal(tau), ddof=1))
    R = max(R, r_floor * float(np.mean(y * y)), 1e-300)
    model0 = model.shifted(N * dt)
    x0 = model0.states(0.0)
    return model0, x0, P0, R
