"""Running gyro periodogram, its model fits and the frequency tracker of ``method: resonant``.

Every ``t_update`` seconds the Hann-windowed periodogram of the last ``t_psd`` seconds of gyro
samples is averaged exponentially (time constant ``t_avg``) and the resonator model's rate spectrum
is fitted to each average (:func:`.spectrum.fit_irls`), giving the intensities s_i and the gyro noise
variance R of a bank member.

Frequency tracker: ω̂ = the largest line of an averaged periodogram (log-parabolic interpolation
between bins, :meth:`SpectrumTracker.peak_frequency`); the estimator reports it for the longest
window with the fastest average, which follows ×1 ↔ ×2 changes of the encounter frequency within
about one window t_psd.
"""
from __future__ import annotations

import math

import numpy as np

from .model import rate_psd_basis
from .spectrum import IRLS_PASSES, fit_irls


class SpectrumTracker:
    """Running gyro periodogram (one window length, several averages) and its model fits.

    Parameters
    ----------
    omega : ndarray (K,)
        Resonator frequencies [rad/s].
    Phi, Q1 : ndarray (K, 2, 2)
        Resonator transition and unit process-noise blocks.
    dt : float
        Sampling period [s].
    t_psd : float
        Periodogram window [s].
    t_avgs : sequence of float
        Time constants [s] of the exponential periodogram averages (one fit per average).
    t_update : float
        Update period [s].
    """

    def __init__(self, omega, Phi, Q1, dt: float, t_psd: float, t_avgs, t_update: float):
        self.dt = dt
        self.N = max(16, int(round(t_psd / dt)))
        self.U = max(1, int(round(t_update / dt)))
        self.lam = np.minimum(1.0, t_update / np.asarray(t_avgs, dtype=float))
        self.win = np.hanning(self.N + 2)[1:-1]
        f = 2.0 * np.pi * np.fft.rfftfreq(self.N, dt)
        fmax = min(np.pi / dt, 3.0 * omega[-1])
        self.sel = np.nonzero((f >= 0.5 * omega[0]) & (f <= fmax))[0]
        self.wbins = f[self.sel]
        G = rate_psd_basis(Phi, Q1, dt, self.wbins)
        self.G = np.column_stack((G, np.full(self.sel.size, dt)))   # last column: white noise, S = R Δt
        self.buf = np.zeros(self.N)
        self.irls = IRLS_PASSES
        self.reset()

    def reset(self) -> None:
        self.buf[:] = 0.0
        self.head = 0
        self.count = 0
        self.pbar = None

    def push(self, y: float) -> None:
        self.buf[self.head] = y
        self.head = (self.head + 1) % self.N
        self.count += 1

    def periodogram(self) -> np.ndarray:
        """Hann-windowed periodogram of the last min(count, N) samples at the fit bins (S = R Δt for white noise)."""
        n = min(self.count, self.N)
        yw = np.concatenate((self.buf[self.head:], self.buf[:self.head]))[self.N - n:]
        w = self.win if n == self.N else np.hanning(n + 2)[1:-1]
        yw = yw - yw.mean()
        F = np.fft.rfft(w * yw, self.N)
        return self.dt * np.abs(F[self.sel]) ** 2 / np.sum(w * w)

    def fit_spectrum(self, pb) -> tuple[np.ndarray, float]:
        """Non-negative fit S ≈ Σ s_i G_i + R Δt of a periodogram pb, weights 1/S by IRLS (≈ Whittle)."""
        sol = fit_irls(self.G, pb, self.irls)
        return sol[:-1], float(sol[-1])

    def update(self) -> list[tuple[np.ndarray, float]]:
        """New periodogram into every average; returns the fit (s, R) of each average."""
        p = self.periodogram()
        if self.pbar is None:
            self.pbar = np.tile(p, (self.lam.size, 1))
        else:
            self.pbar += self.lam[:, None] * (p - self.pbar)
        return [self.fit_spectrum(pb) for pb in self.pbar]

    def peak_frequency(self, which: int = 0) -> float:
        """Frequency tracker: the largest line of averaged periodogram ``which`` [rad/s].

        The peak bin of P̄ over the fit band, refined by the parabola through the log powers of it and
        its two neighbours (exact for a Gaussian-shaped peak; a Hann-windowed line is within ~2 % of a
        bin spacing). NaN before the first update.
        """
        if self.pbar is None:
            return math.nan
        p = self.pbar[which]
        k = int(np.argmax(p))
        if 0 < k < p.size - 1 and np.all(p[k - 1:k + 2] > 0.0):
            l0, l1, l2 = np.log(p[k - 1:k + 2])
            den = l0 - 2.0 * l1 + l2
            d = 0.5 * (l0 - l2) / den if den < 0.0 else 0.0
            return float(self.wbins[k] + d * (self.wbins[k + 1] - self.wbins[k]))
        return float(self.wbins[k])
