"""The bank of ``method: resonant``: every member's Kalman step and their likelihood-weighted combination.

The members (:class:`~.kalman.ResonantKF` on one :class:`~.kalman.FilterStack`) differ only in how
fast their spectrum estimate forgets (``t_psd`` × ``t_avg``). The output is the mean of the members'
estimates weighted by exp(L_m − max L), L_m the running log predictive likelihood
Σ −½(ν²/S + ln S) with forgetting factor ``a_lik`` (a causal multiple-model combination: the member
whose innovations fit best dominates).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .kalman import kf_step


@nb.njit(cache=True)
def bank_step(y, have_y, X, P, Phi, Qb, qbias, R, L, a_lik, w, out):
    """One sample for every bank member (:func:`.kalman.kf_step`) and their likelihood-weighted combination.

    X (M, n), P (M, n, n), Qb (M, K, 2, 2), qbias (M,), R (M,) per member; L (M,) running log
    likelihoods (updated: L ← (1 − a) L − ½(ν²/S + ln S)), w (M,) receives the weights. ``out`` (8,)
    receives q̂b, q̂̇b, predicted measurement, b̂, σ²(q̂b), weighted ν²/S, and per member failure bits
    (out[6], as a float bitmask), out[7] the index of the largest weight. A member whose innovation
    variance or state is not finite is flagged and left for the caller to restart.
    """
    M = X.shape[0]
    K = Phi.shape[0]
    fail = 0
    nis = np.empty(M)
    qa = np.empty(M)
    qd = np.empty(M)
    yp = np.empty(M)
    for m in range(M):
        nu, S, ypm, a, d = kf_step(y, X[m], P[m], Phi, Qb[m], qbias[m], R[m], have_y)
        yp[m] = ypm
        if have_y:
            if S > 0.0 and np.isfinite(S) and np.isfinite(a) and np.isfinite(d):
                nis[m] = nu * nu / S
                L[m] = (1.0 - a_lik) * L[m] - 0.5 * (nis[m] + np.log(S))
            else:
                fail |= 1 << m
                nis[m] = 0.0
                a, d = 0.0, 0.0
        else:
            nis[m] = np.nan
            L[m] = (1.0 - a_lik) * L[m]
        qa[m], qd[m] = a, d
    lmax = L[0]
    for m in range(1, M):
        if L[m] > lmax:
            lmax = L[m]
    tot = 0.0
    for m in range(M):
        w[m] = np.exp(L[m] - lmax)
        tot += w[m]
    best = 0
    for m in range(M):
        w[m] /= tot
        if w[m] > w[best]:
            best = m
    q = dq = ypc = b = var = ni = rr = 0.0
    n = 2 * K + 1
    for m in range(M):
        rr += w[m] * R[m]
        q += w[m] * qa[m]
        dq += w[m] * qd[m]
        ypc += w[m] * yp[m]
        b += w[m] * X[m, n - 1]
        ni += w[m] * nis[m]
        v = 0.0
        for i in range(K):
            for j in range(K):
                v += P[m, 2 * i, 2 * j]
        var += w[m] * v
    out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7], out[8] = q, dq, ypc, b, var, ni, fail, best, rr
