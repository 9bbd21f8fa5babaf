"""Kalman and H∞ filter bank on the FFT harmonic model (OBM_SPEC §10 items 2–3, [7.7]–[7.21]).

All filters share the model x_{k+1} = Ā x_k, y_k = C x_k + v_k (no process noise; C = [1 0 1 0 …])
and differ only in β_m = (m/N)², m = 0…N, with (R⁻¹ − γ⁻²) = β/R:

    innovation  ν_k = y_k − C x̂_{k|k−1}
    gain        H_k = P_k Cᵀ (C P_k Cᵀ + R)⁻¹                                    [7.9], [7.19]
    update      x̂_{k|k} = x̂_{k|k−1} + H_k ν_k,   x̂_{k+1|k} = Ā x̂_{k|k}        [7.7]–[7.8]
    Riccati     P_{k+1} = Ā P_k Ψ_k⁻¹ Āᵀ,  Ψ_k = I + (β/R) Cᵀ C P_k               [7.20]–[7.21]

β = 1 (m = N, γ = ∞) is the Kalman filter [7.7]–[7.17], P_{k+1} = Ā (P_k − K_k C P_k) Āᵀ. Because
CᵀC P_k has rank one, the Sherman–Morrison identity gives the exact closed form used by the bank,

    P_k Ψ_k⁻¹ = P_k − β (P_k Cᵀ)(C P_k) / (R + β C P_k Cᵀ),

which for β = 1 is P_k − K_k C P_k term by term. Existence [7.21]: P_k ≻ 0 and
Ψ_k P_k⁻¹ = P_k⁻¹ + (β/R) CᵀC ≻ 0; the second holds whenever the first does (β ≥ 0, R > 0), so the
bank checks P_{k+1} ≻ 0 by a Cholesky factorisation at every step (and finiteness of x, P). A filter
failing the check is dropped (``active`` cleared) until the next model rebuild.

:class:`FilterBank` runs all N + 1 filters in one compiled (numba) kernel on stacked arrays and uses
the block-diagonal structure of Ā (:func:`blockdiag_matvec`, :func:`blockdiag_congruence`, shared with
the resonant method's Kalman filter). :func:`hinf_reference` and :func:`kalman_reference` are plain
transcriptions of the printed recursions (explicit Ψ_k and its inverse; textbook Kalman form) used as
independent checks in the tests.
"""
from __future__ import annotations

import numba as nb
import numpy as np


def betas(N: int) -> np.ndarray:
    """β_m = (m/N)², m = 0…N [-] (§10 item 3); index N is the Kalman filter."""
    if N < 1:
        raise ValueError("N (number of H-infinity filters) must be >= 1")
    return (np.arange(N + 1) / N) ** 2


@nb.njit(cache=True, fastmath=False)
def blockdiag_matvec(blk, u, out):
    """out[:2K] = B u[:2K], B = blockdiag(blk[0], …, blk[K−1]) (blk (K, 2, 2)); out may be u, entries
    from 2K on are left as they are (an identity tail)."""
    for m in range(blk.shape[0]):
        i0 = 2 * m
        u0, u1 = u[i0], u[i0 + 1]
        out[i0] = blk[m, 0, 0] * u0 + blk[m, 0, 1] * u1
        out[i0 + 1] = blk[m, 1, 0] * u0 + blk[m, 1, 1] * u1


@nb.njit(cache=True, fastmath=False)
def blockdiag_congruence(blk, T):
    """T ← B T Bᵀ in place, B = blockdiag(blk[0], …, blk[K−1], I) (blk (K, 2, 2), T (n, n), n ≥ 2K):
    the rows of T times B first, then the columns, O(K n) instead of the dense O(n³)."""
    n = T.shape[0]
    for m in range(blk.shape[0]):
        i0 = 2 * m
        a00, a01, a10, a11 = blk[m, 0, 0], blk[m, 0, 1], blk[m, 1, 0], blk[m, 1, 1]
        for j in range(n):                                   # rows: B T
            t0, t1 = T[i0, j], T[i0 + 1, j]
            T[i0, j] = a00 * t0 + a01 * t1
            T[i0 + 1, j] = a10 * t0 + a11 * t1
    for m in range(blk.shape[0]):
        j0 = 2 * m
        a00, a01, a10, a11 = blk[m, 0, 0], blk[m, 0, 1], blk[m, 1, 0], blk[m, 1, 1]
        for i in range(n):                                   # columns: (B T) Bᵀ
            t0, t1 = T[i, j0], T[i, j0 + 1]
            T[i, j0] = a00 * t0 + a01 * t1
            T[i, j0 + 1] = a10 * t0 + a11 * t1


@nb.njit(cache=True, fastmath=False)
def _bank_step(y, xs, Ps, blk, beta, R, active, innov, s_prior, rate_post, work):
    """One sample for every active filter; returns a bitmask of filters dropped at this step.

    y may be NaN (missing sample): time update only. Fills innov (NaN when missing), s_prior = C P_k Cᵀ
    and rate_post = C x̂_{k|k} for each filter; advances xs, Ps in place to k+1|k.
    """
    F, d = xs.shape
    have_y = np.isfinite(y)
    dropped = 0
    pc = work[0]
    T = work[1:1 + d]            # (d, d) scratch rows
    L = work[1 + d:1 + 2 * d]    # (d, d) Cholesky scratch
    xp = np.empty(d)
    for f in range(F):
        if not active[f]:
            innov[f] = np.nan
            s_prior[f] = np.nan
            rate_post[f] = np.nan
            continue
        x = xs[f]
        P = Ps[f]
        # P C^T, C P C^T, C x
        s = 0.0
        cx = 0.0
        for i in range(d):
            acc = 0.0
            for j in range(0, d, 2):
                acc += P[i, j]
            pc[i] = acc
        for i in range(0, d, 2):
            s += pc[i]
            cx += x[i]
        s_prior[f] = s
        b = beta[f]
        if have_y:
            nu = y - cx
            innov[f] = nu
            g = nu / (s + R)
            for i in range(d):
                xp[i] = x[i] + pc[i] * g                   # x̂_{k|k} = x̂_{k|k-1} + H ν
            rate_post[f] = cx + s * g
            q = b / (R + b * s)
            # T = P - β pc pcᵀ /(R + β s)   (= P Ψ⁻¹, Sherman–Morrison)
            for i in range(d):
                for j in range(d):
                    T[i, j] = P[i, j] - q * pc[i] * pc[j]
        else:
            innov[f] = np.nan
            rate_post[f] = cx
            for i in range(d):
                xp[i] = x[i]
                for j in range(d):
                    T[i, j] = P[i, j]
        # x̂_{k+1|k} = Ā x̂_{k|k};  P_{k+1} = Ā T Āᵀ  (block diagonal Ā)
        ok = True
        blockdiag_matvec(blk, xp, x)
        blockdiag_congruence(blk, T)
        for i in range(d):
            if not np.isfinite(x[i]):
                ok = False
            for j in range(i, d):
                v = 0.5 * (T[i, j] + T[j, i])
                if not np.isfinite(v):
                    ok = False
                P[i, j] = v
                P[j, i] = v
        # existence: P_{k+1} ≻ 0 (Cholesky)
        if ok:
            for j in range(d):
                acc = P[j, j]
                for k in range(j):
                    acc -= L[j, k] * L[j, k]
                if not (acc > 0.0):
                    ok = False
                    break
                ljj = np.sqrt(acc)
                L[j, j] = ljj
                for i in range(j + 1, d):
                    acc2 = P[i, j]
                    for k in range(j):
                        acc2 -= L[i, k] * L[j, k]
                    L[i, j] = acc2 / ljj
        if not ok:
            active[f] = False
            dropped |= 1 << f
            innov[f] = np.nan
            s_prior[f] = np.nan
            rate_post[f] = np.nan
    return dropped


class FilterBank:
    """N + 1 filters (β_m = (m/N)², m = 0…N) on a common harmonic model, stacked arrays.

    Parameters
    ----------
    n_modes : int
        Number of harmonic modes n (state dimension 2n).
    N : int
        Number of H∞ filters; filter index N is the Kalman filter (β = 1).

    Attributes
    ----------
    beta : ndarray (N+1,)
        β_m.
    x : ndarray (N+1, 2n)
        Predicted states x̂_{k|k−1} [rad/s, rad/s²].
    P : ndarray (N+1, 2n, 2n)
        P_k of each filter.
    active : ndarray of bool (N+1,)
        Filters still in the bank for the current model period.
    innov, s_prior, rate_post : ndarray (N+1,)
        After :meth:`step`: ν_k [rad/s], C P_k Cᵀ [(rad/s)²], C x̂_{k|k} [rad/s] (NaN if inactive).
    """

    def __init__(self, n_modes: int, N: int):
        self.n, self.N = int(n_modes), int(N)
        d, F = 2 * self.n, self.N + 1
        self.beta = betas(self.N)
        self.x = np.zeros((F, d))
        self.P = np.zeros((F, d, d))
        self.blk = np.zeros((self.n, 2, 2))
        self.R = 1.0
        self.active = np.zeros(F, dtype=np.bool_)
        self.innov = np.full(F, np.nan)
        self.s_prior = np.full(F, np.nan)
        self.rate_post = np.full(F, np.nan)
        self._work = np.zeros((1 + 2 * d, d))

    @property
    def n_filters(self) -> int:
        return self.N + 1

    def reset(self, blk, x0, P0, R: float) -> None:
        """Start a model period: every filter from x̂_{0|−1} = x0, P_0 = P0, noise variance R [(rad/s)²]."""
        self.blk[...] = blk
        self.x[...] = x0
        self.P[...] = P0
        self.R = float(R)
        self.active[...] = True

    def step(self, y: float) -> int:
        """Process one sample y [rad/s] (NaN = missing: time update only); returns the dropped bitmask."""
        return _bank_step(float(y), self.x, self.P, self.blk, self.beta, self.R, self.active,
                          self.innov, self.s_prior, self.rate_post, self._work)


# --------------------------------------------------------------------------------------------
# Reference transcriptions (tests; not used on the streaming path)
# --------------------------------------------------------------------------------------------
def hinf_reference(Abar, C, x0, P0, R: float, beta: float, ys):
    """[7.18]–[7.21] as printed: Ψ_k = I + (β/R) CᵀC P_k, P_{k+1} = Ā P_k Ψ_k⁻¹ Āᵀ (explicit inverse).

    Returns (rate_post (K,), innov (K,), P_list (K+1, d, d), psi_pinv_min_eig (K,)) where the last is
    the smallest eigenvalue of the symmetric part of Ψ_k P_k⁻¹ (existence condition [7.21]).
    """
    Abar, C = np.asarray(Abar, float), np.asarray(C, float).reshape(1, -1)
    d = Abar.shape[0]
    x, P = np.array(x0, float).reshape(d, 1), np.array(P0, float)
    K_ = len(ys)
    rate, innov, Ps, emin = np.empty(K_), np.empty(K_), np.empty((K_ + 1, d, d)), np.empty(K_)
    Ps[0] = P
    I = np.eye(d)
    for k, y in enumerate(ys):
        H = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
        nu = y - (C @ x).item()
        x = x + H * nu
        rate[k], innov[k] = (C @ x).item(), nu
        Psi = I + (beta / R) * (C.T @ C @ P)
        M = Psi @ np.linalg.inv(P)
        emin[k] = np.linalg.eigvalsh(0.5 * (M + M.T)).min()
        P = Abar @ P @ np.linalg.inv(Psi) @ Abar.T
        x = Abar @ x
        Ps[k + 1] = P
    return rate, innov, Ps, emin


def kalman_reference(Abar, C, x0, P0, R: float, ys):
    """[7.7]–[7.17] textbook form: K = P Cᵀ(C P Cᵀ + R)⁻¹, P ← Ā (P − K C P) Āᵀ. Returns (rate_post, P_list)."""
    Abar, C = np.asarray(Abar, float), np.asarray(C, float).reshape(1, -1)
    d = Abar.shape[0]
    x, P = np.array(x0, float).reshape(d, 1), np.array(P0, float)
    rate, Ps = np.empty(len(ys)), np.empty((len(ys) + 1, d, d))
    Ps[0] = P
    for k, y in enumerate(ys):
        K = P @ C.T / ((C @ P @ C.T).item() + R)
        x = x + K * (y - (C @ x).item())
        rate[k] = (C @ x).item()
        P = Abar @ (P - K @ C @ P) @ Abar.T
        x = Abar @ x
        Ps[k + 1] = P
    return rate, Ps


def kalman_update(x, P, C, y: float, R: float):
    """Kalman measurement update [7.9]–[7.10] for one scalar measurement y = C x + v, E[v²] = R:
    K = P Cᵀ / (C P Cᵀ + R), x + K (y − C x), P − K (C P). ``x`` (d,), ``P`` (d, d), ``C`` (d,)."""
    S = C @ P @ C + R
    K = P @ C / S
    return x + K * (y - C @ x), P - np.outer(K, C @ P)
