"""Structured singular value μ: upper bound by D-scalings, lower bound by power iteration (spec §7.4–§7.5).

Convention: z = M w, w = Δ z, M ∈ C^{p×m}, Δ ∈ C^{m×p}; μ(M) = 1 / min{σ̄(Δ) : det(I − M Δ) = 0}.
A structure is a list of blocks, in order along z (rows of M) and w (columns of M):

* ``("s", n)``  repeated scalar δ I_n (n rows, n columns), scaled by a full Hermitian D_i ≻ 0 (n×n);
* ``("f", m_j, p_j)``  full complex block Δ_j ∈ C^{m_j×p_j} (p_j rows of M, m_j columns), scaled
  by a scalar d_j > 0 (the last full block is normalised to d = 1).

For the μ-synthesis structure of [4.81]–[4.83], Δ = blockdiag(δ1 I2, δ2 I2, Δ_P):
``structure_1b() = [("s", 2), ("s", 2), ("f", 2, 4)]`` (Paug1b, Δ_P 2×4) and
``structure_2b() = [("s", 2), ("s", 2), ("f", 4, 4)]`` (Paug2b).  The scalars are treated as
complex in both bounds (the D-scaling bound holds for real δ too; it is what D–K iteration uses).

Upper bound [4.86]–[4.87]:  μ(M) ≤ inf_T σ̄(T_l M T_r⁻¹), T_l = blockdiag(T_1, …, d_j I_{p_j}),
T_r = blockdiag(T_1, …, d_j I_{m_j}), T_i upper triangular with positive diagonal (D_i = T_i* T_i).
Fast method: BFGS on the smooth surrogate F_p = (1/2p) log Σ σ_k^{2p} (p = 8, 64, 256), one
independent BFGS per frequency, vectorised over the stack (analytic gradient via eigh of AᴴA).
Every reported value is σ̄ at the scalings found, hence a valid bound.  ``lmi_upper`` solves the
same problem as the LMI  M* X_l M ≼ β² X_r  (cvxpy + Clarabel, bisection on β) to certify it.

Lower bound: μ(M) ≥ ρ(M Δ) for any Δ in the unit ball of the structure; Δ is built from the
principal singular vectors of the scaled matrix and improved by the power iteration of
Packard–Doyle (eigenvector alignment); the returned value is ρ(M Δ) of the Δ found.
"""
from __future__ import annotations

import numpy as np

#: frequency grid of [4.88]: 100 log-spaced points, 0.1–1000 rad/s
GRID = (0.1, 1000.0, 100)


def structure_1b():
    """Δ = blockdiag(δ1 I2, δ2 I2, Δ_P), Δ_P ∈ C^{2×4} (Paug1b, [4.81]–[4.83])."""
    return [("s", 2), ("s", 2), ("f", 2, 4)]


def structure_2b():
    """Δ = blockdiag(δ1 I2, δ2 I2, Δ_P), Δ_P ∈ C^{4×4} (Paug2b, [4.81]–[4.83])."""
    return [("s", 2), ("s", 2), ("f", 4, 4)]


def default_grid(extra=()) -> np.ndarray:
    """[4.88] grid plus ``extra`` frequencies (sorted, unique)."""
    w = np.logspace(np.log10(GRID[0]), np.log10(GRID[1]), GRID[2])
    return np.unique(np.concatenate([w, np.asarray(extra, float)]))


def resonance_points(poles, span: float = 4.0, n: int = 9) -> np.ndarray:
    """Frequencies around every lightly damped pole (ζ < 0.2): ω_n (1 + k ζ), |k| ≤ span.

    The 100-point grid of [4.88] steps over the ζ = 0.01 resonances of ws (spec §7.5 note).
    """
    out = []
    for p in np.asarray(poles, complex):
        wn = abs(p)
        if wn == 0 or p.imag <= 0:
            continue
        z = -p.real / wn
        if z < 0.2:
            out.append(wn * (1.0 + np.linspace(-span, span, n) * max(z, 1e-4)))
    return np.concatenate(out) if out else np.array([])


def _sizes(structure):
    """Row (z) and column (w) sizes of each block."""
    rows, cols = [], []
    for b in structure:
        if b[0] == "s":
            rows.append(b[1])
            cols.append(b[1])
        elif b[0] == "f":
            cols.append(b[1])
            rows.append(b[2])
        else:
            raise ValueError(f"block kind {b[0]!r}: allowed 's' (repeated scalar), 'f' (full)")
    return rows, cols


def _nparams(structure):
    n = 0
    last_full = max((i for i, b in enumerate(structure) if b[0] == "f"), default=None)
    for i, b in enumerate(structure):
        if b[0] == "s":
            n += b[1] ** 2
        elif i != last_full:
            n += 1
    return n


class _Scaling:
    """Parametrisation θ ↦ (T_l, T_r) and the gradient of F(A) through θ (batched)."""

    def __init__(self, structure):
        self.structure = structure
        self.rows, self.cols = _sizes(structure)
        self.p, self.m = sum(self.rows), sum(self.cols)
        self.ro = np.concatenate([[0], np.cumsum(self.rows)])
        self.co = np.concatenate([[0], np.cumsum(self.cols)])
        self.last_full = max((i for i, b in enumerate(structure) if b[0] == "f"), default=None)
        self.npar = _nparams(structure)
        # with no full block the overall scale is free: fix the first diagonal entry
        self.fix_first = self.last_full is None

    def blocks(self, theta):
        """Per-block scaling: ('s', T (nw,n,n)) or ('f', d (nw,))."""
        nw = theta.shape[0]
        out, k = [], 0
        for i, b in enumerate(self.structure):
            if b[0] == "s":
                n = b[1]
                T = np.zeros((nw, n, n), complex)
                for r in range(n):
                    a = theta[:, k] if not (self.fix_first and i == 0 and r == 0) else 0.0 * theta[:, k]
                    T[:, r, r] = np.exp(np.clip(a, -30.0, 30.0))
                    k += 1
                for r in range(n):
                    for c in range(r + 1, n):
                        T[:, r, c] = theta[:, k] + 1j * theta[:, k + 1]
                        k += 2
                out.append(("s", T))
            elif i == self.last_full:
                out.append(("f", np.ones(nw)))
            else:
                out.append(("f", np.exp(np.clip(theta[:, k], -30.0, 30.0))))
                k += 1
        return out

    def scaled(self, M, theta):
        """A = T_l M T_r⁻¹ (nw, p, m) and the block list."""
        bl = self.blocks(theta)
        A = M.copy()
        for (kind, T), r0, r1, c0, c1 in zip(bl, self.ro[:-1], self.ro[1:], self.co[:-1], self.co[1:]):
            if kind == "s":
                A[:, r0:r1, :] = T @ A[:, r0:r1, :]
                # right multiply columns by T⁻¹:  A[:, :, c] ← A[:, :, c] T⁻¹
                A[:, :, c0:c1] = np.linalg.solve(np.swapaxes(T, 1, 2), np.swapaxes(A[:, :, c0:c1], 1, 2)
                                                 ).swapaxes(1, 2)
            else:
                A[:, r0:r1, :] *= T[:, None, None]
                A[:, :, c0:c1] /= T[:, None, None]
        return A, bl

    def grad(self, A, H, bl):
        """∂/∂θ of Re tr(dA H) with dA = E_l A − A E_r, E = dT T⁻¹ (per block)."""
        nw = A.shape[0]
        AH, HA = A @ H, H @ A
        g = np.zeros((nw, self.npar))
        k = 0
        for i, ((kind, T), r0, r1, c0, c1) in enumerate(zip(bl, self.ro[:-1], self.ro[1:],
                                                             self.co[:-1], self.co[1:])):
            G = AH[:, r0:r1, r0:r1] if kind == "f" else None
            if kind == "s":
                n = T.shape[1]
                N = np.linalg.solve(T, AH[:, r0:r1, r0:r1] - HA[:, c0:c1, c0:c1])
                for r in range(n):
                    if not (self.fix_first and i == 0 and r == 0):
                        g[:, k] = np.real(T[:, r, r] * N[:, r, r])
                    k += 1
                for r in range(n):
                    for c in range(r + 1, n):
                        g[:, k] = np.real(N[:, c, r])
                        g[:, k + 1] = -np.imag(N[:, c, r])
                        k += 2
            elif i != self.last_full:
                g[:, k] = np.real(np.trace(G, axis1=1, axis2=2)) - np.real(
                    np.trace(HA[:, c0:c1, c0:c1], axis1=1, axis2=2))
                k += 1
        return g


def _as_stack(M):
    M = np.asarray(M, complex)
    return (M[None] if M.ndim == 2 else M), M.ndim == 2


def mu_upper(M, structure, theta0=None, p_schedule=(8, 64, 256), maxiter: int = 60):
    """Upper bound of μ(M) per matrix of a stack (fast D-scaling method, see module docstring).

    Parameters
    ----------
    M : (p, m) or (nw, p, m) complex array
    structure : list of blocks
    theta0 : (nw, npar) array, optional
        Initial scaling parameters (warm start, e.g. the previous D–K iteration).

    Returns
    -------
    ub : (nw,) array (or float for a single matrix)
        σ̄(T_l M T_r⁻¹) at the scalings found.
    theta : (nw, npar) array
        The scaling parameters (use :func:`scaling_matrices` to get D_i = T_i* T_i).
    """
    Ms, single = _as_stack(M)
    sc = _Scaling(structure)
    nw = Ms.shape[0]
    if Ms.shape[1:] != (sc.p, sc.m):
        raise ValueError(f"M is {Ms.shape[1:]}, structure needs {(sc.p, sc.m)}")
    theta = np.zeros((nw, sc.npar)) if theta0 is None else np.array(theta0, float).reshape(nw, sc.npar)
    if sc.npar:
        for p in p_schedule:
            theta = _bfgs_batched(lambda th, p=p: _surrogate(sc, Ms, th, p), theta, maxiter)
    A, _ = sc.scaled(Ms, theta)
    ub = np.linalg.svd(A, compute_uv=False)[:, 0]
    return (float(ub[0]) if single else ub), theta


def _surrogate(sc, Ms, th, p):
    """F_p = (1/2p) log Σ σ_k^{2p} of T_l M T_r⁻¹ per matrix, and its gradient in θ."""
    A, bl = sc.scaled(Ms, th)
    lam, V = np.linalg.eigh(np.conj(np.swapaxes(A, 1, 2)) @ A)      # σ_k² and right vectors
    ls = 0.5 * np.log(np.maximum(lam, 1e-300))
    lse = np.logaddexp.reduce(2 * p * ls, axis=1)
    wgt = np.exp((2 * p - 2) * ls - lse[:, None])            # (∂F/∂σ_k) / σ_k
    # H = Σ w_k v_k u_kᴴ with u_k = A v_k / σ_k  →  V diag(w/σ) Vᴴ Aᴴ
    H = (V * wgt[:, None, :]) @ np.conj(np.swapaxes(V, 1, 2)) @ np.conj(np.swapaxes(A, 1, 2))
    return lse / (2 * p), sc.grad(A, H, bl)


def _bfgs_batched(fg, x, maxiter: int, gtol: float = 1e-10):
    """Independent BFGS minimisations, one per row of x, vectorised (Armijo backtracking)."""
    nw, n = x.shape
    f, g = fg(x)
    Hi = np.broadcast_to(np.eye(n), (nw, n, n)).copy()
    active = np.ones(nw, bool)
    for _ in range(maxiter):
        d = -np.einsum("kij,kj->ki", Hi, g)
        slope = np.einsum("ki,ki->k", g, d)
        bad = slope >= 0                                   # not a descent direction: reset
        if bad.any():
            Hi[bad] = np.eye(n)
            d[bad] = -g[bad]
            slope[bad] = -np.einsum("ki,ki->k", g[bad], g[bad])
        t = np.where(active, np.minimum(1.0, 2.0 / np.maximum(np.max(np.abs(d), axis=1), 1e-300)), 0.0)
        xn, fn, gn = x, f, g
        for _ls in range(30):
            xt = x + t[:, None] * d
            ft, gt = fg(xt)
            ok = (ft <= f + 1e-4 * t * slope) | ~active
            if ok.all():
                break
            t = np.where(ok, t, 0.5 * t)
        ok = ok & active & (t > 0)
        xn = np.where(ok[:, None], xt, x)
        fn = np.where(ok, ft, f)
        gn = np.where(ok[:, None], gt, g)
        s_, y_ = xn - x, gn - g
        sy = np.einsum("ki,ki->k", s_, y_)
        upd = ok & (sy > 1e-16)
        if upd.any():
            r = 1.0 / sy[upd]
            I = np.eye(n)[None]
            V = I - r[:, None, None] * np.einsum("ki,kj->kij", s_[upd], y_[upd])
            Hi[upd] = V @ Hi[upd] @ np.swapaxes(V, 1, 2) + r[:, None, None] * np.einsum(
                "ki,kj->kij", s_[upd], s_[upd])
        conv = (np.max(np.abs(gn), axis=1) < gtol) | (ok & (f - fn < 1e-14 * np.maximum(1.0, np.abs(f))))
        active &= ~conv
        active &= ~(~ok & (t <= 0.5 ** 29))
        x, f, g = xn, fn, gn
        if not active.any():
            break
    return x


def scaling_matrices(theta, structure):
    """Left/right scalings (T_l, T_r) of one parameter vector, μ ≤ σ̄(T_l M T_r⁻¹)."""
    sc = _Scaling(structure)
    bl = sc.blocks(np.atleast_2d(theta))
    Tl = np.zeros((sc.p, sc.p), complex)
    Tr = np.zeros((sc.m, sc.m), complex)
    for (kind, T), r0, r1, c0, c1 in zip(bl, sc.ro[:-1], sc.ro[1:], sc.co[:-1], sc.co[1:]):
        if kind == "s":
            Tl[r0:r1, r0:r1] = T[0]
            Tr[c0:c1, c0:c1] = T[0]
        else:
            Tl[r0:r1, r0:r1] = T[0] * np.eye(r1 - r0)
            Tr[c0:c1, c0:c1] = T[0] * np.eye(c1 - c0)
    return Tl, Tr


def _delta_from(structure, zin, bout, gain):
    """Δ in the unit ball aligned with input-side z (length m) and output-side b (length p)."""
    rows, cols = _sizes(structure)
    ro = np.concatenate([[0], np.cumsum(rows)])
    co = np.concatenate([[0], np.cumsum(cols)])
    m, p = co[-1], ro[-1]
    D = np.zeros((m, p), complex)
    for b, r0, r1, c0, c1 in zip(structure, ro[:-1], ro[1:], co[:-1], co[1:]):
        zb, bb = zin[c0:c1], bout[r0:r1]
        if b[0] == "s":
            ip = np.vdot(zb, bb)                    # z* b
            ph = gain / ip if abs(ip) > 1e-300 else gain
            D[c0:c1, r0:r1] = ph / abs(ph) * np.eye(r1 - r0) if abs(ph) > 0 else np.eye(r1 - r0)
        else:
            nz, nb = np.linalg.norm(zb), np.linalg.norm(bb)
            if nz < 1e-300 or nb < 1e-300:
                continue
            ph = gain / abs(gain) if abs(gain) > 0 else 1.0
            D[c0:c1, r0:r1] = ph * np.outer(zb / nz, np.conj(bb) / nb)
    return D


def mu_lower_one(M, structure, n_iter: int = 30, starts=None, seed: int = 0, n_random: int = 1) -> tuple[float, np.ndarray]:
    """Lower bound ρ(M Δ) for one matrix; Δ (returned) is in the unit ball of the structure.

    Power iteration (Packard–Doyle): with the dominant eigenpair of M Δ (right b, left w,
    eigenvalue λ), z = M* w, c = w* b, each block is re-aligned so that its first-order
    contribution z_i* Δ_i b_i / c to λ has the phase of λ; the best ρ seen is kept.
    ``starts``: list of (z, b) initial vectors (input side, output side).
    """
    M = np.asarray(M, complex)
    p, m = M.shape
    rng = np.random.default_rng(seed)
    if starts is None:
        starts = []
    U, s, Vh = np.linalg.svd(M)
    starts = list(starts) + [(Vh[0].conj(), U[:, 0])] + [
        (rng.standard_normal(m) + 1j * rng.standard_normal(m), rng.standard_normal(p) + 1j * rng.standard_normal(p))
        for _ in range(n_random)]
    best, bestD = 0.0, np.zeros((m, p), complex)
    for z0, b0 in starts:
        D = _delta_from(structure, z0, b0, 1.0)
        stall = 0
        for _ in range(n_iter):
            X = M @ D
            lam, Vr = np.linalg.eig(X)
            k = int(np.argmax(np.abs(lam)))
            r = abs(lam[k])
            if r > best * (1 + 1e-9):
                best, bestD, stall = r, D, 0
            else:
                stall += 1
                if stall >= 4:
                    break
            lamL, Vl = np.linalg.eig(X.conj().T)
            kl = int(np.argmin(np.abs(lamL - np.conj(lam[k]))))
            b, w = Vr[:, k], Vl[:, kl]
            c = np.vdot(w, b)
            z = M.conj().T @ w
            Dn = _delta_from(structure, z, b, lam[k] * c if abs(c) > 1e-300 else lam[k])
            if np.allclose(Dn, D, atol=1e-12):
                break
            D = Dn
    return best, bestD


def mu_lower(M, structure, starts=None, **kw):
    """Lower bounds for a stack (or a single matrix); see :func:`mu_lower_one`."""
    Ms, single = _as_stack(M)
    lb = np.array([mu_lower_one(Mk, structure, starts=None if starts is None else starts[k], **kw)[0]
                   for k, Mk in enumerate(Ms)])
    return float(lb[0]) if single else lb


def scaled_starts(M, theta, structure):
    """Initial vectors for the lower bound from the scaled principal singular vectors."""
    Ms, _ = _as_stack(M)
    out = []
    for Mk, th in zip(Ms, np.atleast_2d(theta)):
        Tl, Tr = scaling_matrices(th, structure)
        U, s, Vh = np.linalg.svd(Tl @ Mk @ np.linalg.inv(Tr))
        v = np.linalg.solve(Tr, Vh[0].conj())       # unscaled input direction
        u = np.linalg.solve(Tl, U[:, 0])
        out.append([(v, u)])
    return out


def mu_bounds(M, structure, theta0=None):
    """(lower, upper, theta) for a stack of matrices."""
    ub, theta = mu_upper(M, structure, theta0)
    lb = mu_lower(M, structure, starts=scaled_starts(M, theta, structure))
    return lb, ub, theta


def lmi_upper(M, structure, lo: float | None = None, hi: float | None = None, rtol: float = 1e-4,
              solver: str = "CLARABEL") -> dict:
    """The D-scaling upper bound as an LMI (certificate for :func:`mu_upper`), one matrix.

    min β  s.t.  M* X_l M ≼ β² X_r,  X = blockdiag(X_i ≻ 0 Hermitian, x_j I),  X_r ≽ I,
    by bisection on β in [lo, hi] (default [0, σ̄(M)]).  Returns β, the scaling X_i, x_j, and
    ``sigma_check`` = σ̄(X_l^{1/2} M X_r^{-1/2}) recomputed from the solver's X.
    """
    import cvxpy as cp
    M = np.asarray(M, complex)
    rows, cols = _sizes(structure)
    p, m = sum(rows), sum(cols)
    hi = float(np.linalg.norm(M, 2)) * (1 + 1e-9) if hi is None else float(hi)
    lo = 0.0 if lo is None else float(lo)
    Xs = [cp.Variable((b[1], b[1]), hermitian=True) if b[0] == "s" else cp.Variable(nonneg=True)
          for b in structure]

    def big(side):
        parts = []
        for b, X, r, c in zip(structure, Xs, rows, cols):
            n = r if side == "l" else c
            parts.append(X if b[0] == "s" else X * np.eye(n))
        return cp.bmat([[parts[i] if i == j else np.zeros(((rows if side == 'l' else cols)[i],
                                                           (rows if side == 'l' else cols)[j]))
                         for j in range(len(parts))] for i in range(len(parts))])

    Xl, Xr = big("l"), big("r")
    b2 = cp.Parameter(nonneg=True)
    lhs = M.conj().T @ Xl @ M - b2 * Xr
    cons = [0.5 * (lhs + lhs.H) << 0, Xr >> np.eye(m)]
    prob = cp.Problem(cp.Minimize(0), cons)
    best = None

    def feasible(beta):
        b2.value = beta ** 2
        try:
            prob.solve(solver=solver)
        except cp.error.SolverError:
            return False
        return prob.status in ("optimal", "optimal_inaccurate") and prob.status == "optimal"

    if feasible(hi):
        best = [np.array(X.value) if np.ndim(X.value) else float(X.value) for X in Xs]
    else:
        return {"beta": float("nan"), "feasible_at_hi": False}
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if feasible(mid):
            hi = mid
            best = [np.array(X.value) if np.ndim(X.value) else float(X.value) for X in Xs]
        else:
            lo = mid
    # recompute σ̄ with the solver's scaling (exact bound for that X)
    Xl_v = np.zeros((p, p), complex)
    Xr_v = np.zeros((m, m), complex)
    ro, co = np.concatenate([[0], np.cumsum(rows)]), np.concatenate([[0], np.cumsum(cols)])
    for b, X, r0, r1, c0, c1 in zip(structure, best, ro[:-1], ro[1:], co[:-1], co[1:]):
        Xl_v[r0:r1, r0:r1] = X if b[0] == "s" else X * np.eye(r1 - r0)
        Xr_v[c0:c1, c0:c1] = X if b[0] == "s" else X * np.eye(c1 - c0)
    Lh = _sqrtm_h(Xl_v)
    Rh = _sqrtm_h(Xr_v)
    sig = float(np.linalg.norm(Lh @ M @ np.linalg.inv(Rh), 2))
    return {"beta": hi, "beta_lo": lo, "X": best, "sigma_check": sig, "feasible_at_hi": True}


def _sqrtm_h(X):
    X = 0.5 * (X + X.conj().T)
    w, V = np.linalg.eigh(X)
    return (V * np.sqrt(np.maximum(w, 1e-300))) @ V.conj().T


def freqresp(sys, w) -> np.ndarray:
    """Frequency response stack (nw, p, m) of a continuous state-space system at s = jω."""
    A, B, C, D = (np.asarray(X, float) for X in (sys.A, sys.B, sys.C, sys.D))
    w = np.asarray(w, float)
    n = A.shape[0]
    if n == 0:
        return np.broadcast_to(D.astype(complex), (w.size,) + D.shape).copy()
    # Hessenberg-free batched solve: (jωI − A)⁻¹ B
    S = 1j * w[:, None, None] * np.eye(n)[None] - A[None]
    X = np.linalg.solve(S, np.broadcast_to(B.astype(complex), (w.size,) + B.shape))
    return C[None] @ X + D[None]


def mu_curve(sys, structure, w=None, theta0=None, lower: bool = True, refine: int = 2,
             p_schedule=(8, 64, 256)) -> dict:
    """μ bracket of a stable closed loop ``sys`` (z, w channels in structure order) on a grid.

    The grid is [4.88] plus the given points; the peak of the upper bound is refined locally
    (``refine`` rounds of 15 points between the neighbours of the current peak).
    Returns w, upper, lower (or None), theta and the peak (value, frequency, lower bound there).
    """
    w = default_grid() if w is None else np.asarray(w, float)
    Mw = freqresp(sys, w)
    ub, theta = mu_upper(Mw, structure, theta0, p_schedule)
    for _ in range(refine):
        k = int(np.argmax(ub))
        lo_w, hi_w = w[max(k - 1, 0)], w[min(k + 1, w.size - 1)]
        wl = np.geomspace(lo_w, hi_w, 17)[1:-1]
        ubl, thl = mu_upper(freqresp(sys, wl), structure, np.repeat(theta[k:k + 1], wl.size, 0), p_schedule)
        w = np.concatenate([w, wl])
        ub = np.concatenate([ub, ubl])
        theta = np.concatenate([theta, thl])
        o = np.argsort(w)
        w, ub, theta = w[o], ub[o], theta[o]
    Mw = freqresp(sys, w)
    lb = mu_lower(Mw, structure, starts=scaled_starts(Mw, theta, structure)) if lower else None
    k = int(np.argmax(ub))
    return {"w": w, "upper": ub, "lower": lb, "theta": theta, "peak_upper": float(ub[k]),
            "w_peak": float(w[k]), "peak_lower": float(np.max(lb)) if lower else None}
