"""Non-negative fit of the resonator model's rate spectrum to a gyro periodogram (``method: resonant``).

The model's discrete-time rate spectrum

    S_y(ω) = Σ_i s_i G_i(ω) + R Δt,   G_i(ω) = Δt |c (e^{jωΔt} I − Φ_i)⁻¹|²_{Q_i/s_i}

(:func:`~.model.rate_psd_basis`) is linear in the unknowns s_1…s_K and R (the white-noise floor
R Δt is one more column), so it is fitted to a periodogram by non-negative least squares on
relative errors: :func:`fit_irls` reweights :func:`nnls_normal` ``IRLS_PASSES`` times (weights 1/S,
≈ Whittle's likelihood).
"""
from __future__ import annotations

import numba as nb
import numpy as np

IRLS_PASSES = 3      # reweighted NNLS passes per spectrum fit


@nb.njit(cache=True)
def nnls_normal(AtA, Atb, tol=1e-12, maxiter=200):
    """Non-negative least squares min ‖Ax − b‖, x ≥ 0, from the normal equations AᵀA, Aᵀb
    (Lawson–Hanson active set in the form of Bro & de Jong's FNNLS; n ≤ ~30 unknowns).

    Returns x (n,). Checked against ``scipy.optimize.nnls`` in the tests.
    """
    n = Atb.size
    x = np.zeros(n)
    passive = np.zeros(n, dtype=np.bool_)
    w = Atb - AtA @ x
    scale = np.abs(Atb).max() + 1e-300
    it = 0
    while it < maxiter:
        j, wmax = -1, tol * scale
        for i in range(n):
            if not passive[i] and w[i] > wmax:
                j, wmax = i, w[i]
        if j < 0:
            break
        passive[j] = True
        while True:
            it += 1
            idx = np.nonzero(passive)[0]
            z = np.zeros(n)
            sub = np.linalg.solve(AtA[idx][:, idx], Atb[idx])
            z[idx] = sub
            if sub.min() > 0.0 or it >= maxiter:
                break
            alpha = 1.0
            for i in idx:
                if z[i] <= 0.0:
                    a = x[i] / (x[i] - z[i])
                    if a < alpha:
                        alpha = a
            for i in range(n):
                x[i] += alpha * (z[i] - x[i])
                if passive[i] and x[i] <= tol * (np.abs(x).max() + 1e-300):
                    passive[i] = False
                    x[i] = 0.0
        x[:] = z
        w = Atb - AtA @ x
    for i in range(n):
        if x[i] < 0.0:
            x[i] = 0.0
    return x


@nb.njit(cache=True)
def fit_irls(G, pb, iters):
    """min Σ_j w_j² (pb_j − (G x)_j)², x ≥ 0, with w = 1/S: first S = 5-bin moving mean of pb, then
    S = G x of the previous pass (iteratively reweighted; floor 1e-3 mean(pb))."""
    m, n = G.shape
    wgt = np.empty(m)
    for j in range(m):
        a, c = max(0, j - 2), min(m, j + 3)
        wgt[j] = 1.0 / max(pb[a:c].sum() / 5.0, 1e-300)
    floor = 1e-3 * pb.mean()
    x = np.zeros(n)
    for _ in range(iters):
        Gw = G * wgt.reshape(m, 1)
        AtA = Gw.T @ Gw
        Atb = Gw.T @ (pb * wgt)
        x = nnls_normal(AtA, Atb)
        v = G @ x
        for j in range(m):
            wgt[j] = 1.0 / max(v[j], floor)
    return x
