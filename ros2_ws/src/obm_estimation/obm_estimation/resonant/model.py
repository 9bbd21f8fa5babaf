"""The resonator model of ``method: resonant`` and its exact discretisation (Van Loan).

The roll is a sum of K damped oscillators on a fixed frequency grid, each driven by white noise of
its own intensity, plus a random-walk gyro bias:

    ä_i + 2 ζ ω_i ȧ_i + ω_i² a_i = w_i,   E[w_i w_i] = s_i δ(t)        (i = 1…K)
    ḃ = w_b,                              E[w_b w_b] = s_b δ(t)
    q_b = Σ a_i,   y_k = Σ ȧ_i(t_k) + b(t_k) + v_k,   E[v_k²] = R

discretised exactly: Φ_i = exp(A_i Δt), Q_i = s_i ∫₀^Δt e^{A_i τ} B Bᵀ e^{A_i τ}ᵀ dτ by Van Loan's
method (:func:`resonator_blocks`). The rate ȧ_i of a damped oscillator has zero DC gain, so the angle
a_i is observable from the rate and the bias b is separable from the roll: the model's mean reversion
takes the place of the drift compensation of a pure integral ([7.26]–[7.27]).
:func:`rate_psd_basis` gives each resonator's rate spectrum per unit intensity (the columns of the
spectrum fit, :mod:`.spectrum`), :func:`stationary_cov` the blocks' stationary covariances.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm


def resonator_blocks(omega, zeta: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of ä + 2ζωȧ + ω²a = w (unit intensity) for each ω (Van Loan).

    Returns
    -------
    Phi : ndarray (K, 2, 2)
        exp(A_i Δt), A_i = [[0, 1], [−ω_i², −2ζω_i]], state [a, ȧ].
    Q1 : ndarray (K, 2, 2)
        ∫₀^Δt e^{A_i τ} B Bᵀ e^{A_i τ}ᵀ dτ with B = [0, 1]ᵀ (process-noise covariance per unit s_i).
    """
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    K = omega.size
    Phi, Q1 = np.empty((K, 2, 2)), np.empty((K, 2, 2))
    BBt = np.array([[0.0, 0.0], [0.0, 1.0]])
    for i, w in enumerate(omega):
        A = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
        M = np.zeros((4, 4))
        M[:2, :2], M[:2, 2:], M[2:, 2:] = -A, BBt, A.T
        E = expm(M * dt)
        Phi[i] = E[2:, 2:].T
        Q = Phi[i] @ E[:2, 2:]
        Q1[i] = 0.5 * (Q + Q.T)
    return Phi, Q1


def rate_psd_basis(Phi, Q1, dt: float, omega) -> np.ndarray:
    """Discrete-time PSD of each resonator's rate ȧ_i per unit s_i at frequencies ω [rad/s].

    S(ω) = Δt · c H Q1 Hᴴ cᵀ, H = (e^{jωΔt} I − Φ)⁻¹, c = [0, 1] (white noise of variance R has
    S = R Δt in this normalisation, the variance is (1/2π)∫ S dω over |ω| < π/Δt). Shape (len(ω), K).
    """
    z = np.exp(1j * np.asarray(omega, dtype=float) * dt)
    K = Phi.shape[0]
    out = np.empty((z.size, K))
    for i in range(K):
        a, b, c, d = Phi[i, 0, 0], Phi[i, 0, 1], Phi[i, 1, 0], Phi[i, 1, 1]
        det = (z - a) * (z - d) - b * c
        # row 1 of adj(zI − Φ) / det:  [c, z − a] / det  (c = Φ21)
        h0, h1 = c / det, (z - a) / det
        q = Q1[i]
        out[:, i] = dt * np.real(h0 * np.conj(h0) * q[0, 0] + 2.0 * np.real(h0 * np.conj(h1)) * q[0, 1]
                                 + h1 * np.conj(h1) * q[1, 1])
    return out


def stationary_cov(Phi, Q) -> np.ndarray:
    """Stationary covariance of each block: X = Φ X Φᵀ + Q (closed-form 2×2 solve), shape (K, 2, 2)."""
    K = Phi.shape[0]
    X = np.empty((K, 2, 2))
    for i in range(K):
        F = Phi[i]
        A = np.eye(4) - np.kron(F, F)
        X[i] = np.linalg.solve(A, Q[i].reshape(4)).reshape(2, 2)
        X[i] = 0.5 * (X[i] + X[i].T)
    return X
