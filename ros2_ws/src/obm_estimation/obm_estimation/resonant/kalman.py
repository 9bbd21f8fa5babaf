"""The multi-resonator Kalman filter of ``method: resonant``: kernel and one filter with its model.

State x = [a_1, ȧ_1, …, a_K, ȧ_K, b] of the resonator model (:mod:`.model`), measurement
y = Σ ȧ_i + b + v. The Riccati recursion is time-varying, so P is the error covariance of the current
model at every sample; a model update (:meth:`ResonantKF.set_model`) keeps x̂ and P, so q̂b has no
steps. The bias intensity follows the rule s_b = R Δt ω_b² (bias tracking bandwidth
ω_b = ``bias_bw_ratio`` · ω_lo, far below the roll band). :func:`kf_step` runs one sample on the
block-diagonal Φ with the block products shared with the proposed method's filter bank
(:func:`obm_estimation.filters.blockdiag_matvec`, :func:`~obm_estimation.filters.blockdiag_congruence`).
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..filters import blockdiag_congruence, blockdiag_matvec
from .model import stationary_cov


@nb.njit(cache=True)
def kf_step(y, x, P, Phi, Qb, qbias, R, have_y):
    """One Kalman step on the block-diagonal model (time update, then measurement update).

    State x = [a_1, ȧ_1, …, a_K, ȧ_K, b]; y = Σ ȧ_i + b + v. x, P hold x̂_{k−1|k−1}, P_{k−1|k−1} on
    entry and x̂_{k|k}, P_{k|k} on return. Returns (innovation, its variance S, predicted measurement Cx̂⁻, Σ â_i, Σ â̇_i);
    with have_y False only the time update is done (innovation NaN).
    """
    K = Phi.shape[0]
    n = 2 * K + 1
    # x ← Φ x, P ← Φ P Φᵀ + Q (Φ block diagonal; the bias is a random walk: identity)
    blockdiag_matvec(Phi, x, x)
    blockdiag_congruence(Phi, P)
    for i in range(K):
        for a in range(2):
            for b in range(2):
                P[2 * i + a, 2 * i + b] += Qb[i, a, b]
    P[n - 1, n - 1] += qbias
    # prediction of the measurement
    yp = x[n - 1]
    for i in range(K):
        yp += x[2 * i + 1]
    if not have_y:
        qa, qd = 0.0, 0.0
        for i in range(K):
            qa += x[2 * i]
            qd += x[2 * i + 1]
        return np.nan, np.nan, yp, qa, qd
    # PCᵀ
    pc = np.empty(n)
    for r in range(n):
        s = P[r, n - 1]
        for i in range(K):
            s += P[r, 2 * i + 1]
        pc[r] = s
    S = pc[n - 1] + R
    for i in range(K):
        S += pc[2 * i + 1]
    nu = y - yp
    if not (S > 0.0) or not np.isfinite(S):
        return nu, S, yp, np.nan, np.nan
    for r in range(n):
        x[r] += pc[r] / S * nu
    for r in range(n):
        g = pc[r] / S
        for c in range(n):
            P[r, c] -= g * pc[c]
    for r in range(n):         # symmetrise
        for c in range(r + 1, n):
            m = 0.5 * (P[r, c] + P[c, r])
            P[r, c] = m
            P[c, r] = m
    qa, qd = 0.0, 0.0
    for i in range(K):
        qa += x[2 * i]
        qd += x[2 * i + 1]
    return nu, S, yp, qa, qd


class FilterStack:
    """Stacked per-member arrays of a bank (contiguous, for :func:`.bank.bank_step`)."""

    def __init__(self, M: int, K: int):
        n = 2 * K + 1
        self.X = np.zeros((M, n))
        self.P = np.zeros((M, n, n))
        self.Qb = np.zeros((M, K, 2, 2))
        self.qbias = np.zeros(M)
        self.R = np.ones(M)


class ResonantKF:
    """One multi-resonator Kalman filter with its current model (s, R) (a bank member).

    Parameters
    ----------
    Phi, Q1 : ndarray (K, 2, 2)
        Resonator blocks (:func:`resonator_blocks`).
    dt : float
        Sampling period [s].
    wb : float
        Bias tracking bandwidth ω_b [rad/s] (bias intensity s_b = R Δt ω_b²).
    stack, m : FilterStack, int, optional
        Member m of a bank's stacked arrays (default: a private stack of one).
    """

    def __init__(self, Phi, Q1, dt: float, wb: float, stack: FilterStack | None = None, m: int = 0):
        self.Phi, self.Q1, self.dt, self.wb = Phi, Q1, dt, wb
        self.K = Phi.shape[0]
        self.n = 2 * self.K + 1
        self.stack = stack if stack is not None else FilterStack(1, self.K)
        self.m = m
        self.x = self.stack.X[m]          # views: the bank kernel updates them in place
        self.P = self.stack.P[m]
        self.Qb = self.stack.Qb[m]
        var1 = stationary_cov(Phi, Q1)[:, 1, 1]
        self.s_prior = (np.deg2rad(10.0) ** 2 / self.K) / var1
        self.reset()

    @property
    def R(self) -> float:
        return float(self.stack.R[self.m])

    @property
    def qbias(self) -> float:
        return float(self.stack.qbias[self.m])

    def reset(self) -> None:
        """x̂ = 0, P = 0 for the roll (base at rest), bias σ = 1 °/s; start-up prior model: flat rate
        spectrum (10 °/s rms shared by the K resonators), R = (1 °/s)², until the first fit."""
        self.x[:] = 0.0
        self.P[:] = 0.0
        self.P[-1, -1] = np.deg2rad(1.0) ** 2
        self.set_model(self.s_prior, np.deg2rad(1.0) ** 2)
        self.n_resets = 0
        self.qb = self.dqb = 0.0
        self.nis = self.S = math.nan

    def set_model(self, s, R) -> None:
        """Process-noise intensities s_i (K,) and gyro noise variance R [(rad/s)²].

        s_i is floored at 1e-9 max(s) + 1e-20: a resonator with s_i = 0 would let its covariance block
        decay geometrically into subnormal numbers (a 10–20× slowdown of the arithmetic); the floor
        is far below any fitted intensity and does not change the estimates measurably.
        """
        s = np.asarray(s, dtype=float)
        self.s = np.maximum(s, 1e-9 * s.max() + 1e-20)
        R = max(float(R), 1e-12)
        self.Qb[:] = self.Q1 * self.s[:, None, None]
        self.stack.R[self.m] = R
        self.stack.qbias[self.m] = R * self.dt * self.wb ** 2 * self.dt     # s_b Δt

    def step(self, y: float, finite: bool = True) -> bool:
        """One sample (y ignored when not finite); False if the filter had to be restarted."""
        nu, S, yp, qa, qd = kf_step(y if finite else 0.0, self.x, self.P, self.Phi, self.Qb, self.qbias,
                                    self.R, finite)
        self.yp, self.S = yp, S
        if not finite:
            self.nis = math.nan
        elif not (S > 0.0 and math.isfinite(S) and math.isfinite(qa) and math.isfinite(qd)):
            self.restart()
            return False
        else:
            self.nis = nu * nu / S
        self.qb, self.dqb = qa, qd
        return True

    def restart(self) -> None:
        """Reset after a numerical failure: x̂ = 0, P = the model's stationary covariance."""
        self.n_resets += 1
        self.x[:] = 0.0
        self.P[:] = 0.0
        X = stationary_cov(self.Phi, self.Qb)
        for i in range(self.K):
            self.P[2 * i:2 * i + 2, 2 * i:2 * i + 2] = X[i]
        self.P[-1, -1] = np.deg2rad(1.0) ** 2
        self.qb = self.dqb = 0.0
        self.nis = math.nan

    def sigma_qb(self) -> float:
        """√(C_a P C_aᵀ), C_a = Σ of the angle states: the filter's own q̂b standard deviation [rad]."""
        return float(math.sqrt(max(self.P[0:-1:2, 0:-1:2].sum(), 0.0)))
