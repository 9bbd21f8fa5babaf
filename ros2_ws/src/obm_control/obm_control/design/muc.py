"""Constant-scaling μ for time-varying uncertainty, μc [4.90]–[4.94] (spec §7.6).

    μc(G) = inf_{L ∈ D_ad} ‖L_l G L_r⁻¹‖∞,   L = blockdiag(L_1, L_2, d I)  (constant, real, nonsingular)

with L_i ∈ R^{2×2} commuting with δ_i I2 (any nonsingular 2×2) and d > 0 for a full performance
block.  ‖L_l G L_r⁻¹‖∞ < γ  ⟺  ∃ P ≻ 0, X = LᵀL (blockdiag(X_1, X_2, x I), X_i ≻ 0 symmetric):

    [[Aᵀ P + P A + Cᵀ X_l C,  P B + Cᵀ X_l D],
     [Bᵀ P + Dᵀ X_l C,        Dᵀ X_l D − γ² X_r]] ≼ 0          (scaled bounded-real lemma)

(normalised by X_r ≽ I).  γ is found by bisection on this LMI (cvxpy + Clarabel); the scaling of
the last feasible LMI is then applied, and the H∞ norm of the scaled system is computed exactly
(slycot ab13dd): that value is a rigorous bound for the scaling found, and is reported next to γ.
μc < 1 in analysis (a) proves robust stability against Δ_I(t) = blockdiag(δ1(t) I2, δ2 I2) with
any time-varying |δ_i(t)| ≤ 1 (small-gain theorem with constant scalings).

Analyses: (a) ``robust_stability`` G = F_l(P′, K) (Δ_I only); (b) ``rp_no_wn`` G = F_l(Paug1b, K);
(c) ``rp_wn`` G = F_l(Paug2b, K); K is the 2×2 error-feedback controller (diag(K, K) for SISO).
"""
from __future__ import annotations

import control
import numpy as np
from scipy.linalg import matrix_balance

from . import plants
from .lft import lft_lower_ss
from .synthesis import hinf_norm

ANALYSES = ("robust_stability", "rp_no_wn", "rp_wn")


def loop_for(analysis: str, K2: control.StateSpace, dI1, dI2, model: str, F=plants.F_DEFAULT):
    """(closed loop G, structure) of one analysis for the 2×2 error-feedback controller K2 (ū = K2 e)."""
    Kh = -K2                                             # measurement y = q − r, e = −y
    if analysis == "robust_stability":
        G = lft_lower_ss(plants.uncertain_plant(dI1, dI2, F), Kh, 2, 2)
        return G, [("s", 2), ("s", 2)]
    if analysis == "rp_no_wn":
        return lft_lower_ss(plants.paug1b(model, dI1, dI2, F), Kh, 2, 2), [("s", 2), ("s", 2), ("f", 2, 4)]
    if analysis == "rp_wn":
        return lft_lower_ss(plants.paug2b(model, dI1, dI2, F), Kh, 2, 2), [("s", 2), ("s", 2), ("f", 4, 4)]
    raise ValueError(f"analysis {analysis!r}: allowed {', '.join(ANALYSES)}")


def _sizes(structure):
    rows = [b[1] if b[0] == "s" else b[2] for b in structure]
    cols = [b[1] for b in structure]
    return rows, cols


def _blockdiag(parts, sizes):
    import cvxpy as cp
    k = len(parts)
    return cp.bmat([[parts[i] if i == j else np.zeros((sizes[i], sizes[j])) for j in range(k)] for i in range(k)])


def constant_scaling(G, structure, w=None, p_schedule=(8, 64), rounds: int = 2):
    """Fast estimate: constant real T (upper triangular per δ-block, d per full block) minimising
    the p-norm of σ_k(T G(jω) T⁻¹) over the grid and k (L-BFGS); the grid gets the exact peak
    frequency of the scaled system after each round.  Returns (T_l, T_r, ‖T_l G T_r⁻¹‖∞)."""
    from scipy.optimize import minimize
    from . import mu as MU
    from .dk import analysis_grid
    sc = MU._Scaling(structure)
    real = np.ones(sc.npar, bool)                     # mask out the imaginary off-diagonal parameters
    k = 0
    for i, b in enumerate(structure):
        if b[0] == "s":
            k += b[1]
            for r in range(b[1]):
                for c in range(r + 1, b[1]):
                    real[k + 1] = False
                    k += 2
        elif i != sc.last_full:
            k += 1
    w = analysis_grid(G) if w is None else np.asarray(w, float)
    # two starts: D = I and the real part of the frequency-wise optimal scaling at the μ peak
    ub, th_w = MU.mu_upper(MU.freqresp(G, w), structure, p_schedule=(8, 64))
    starts = [np.zeros(sc.npar), np.where(real, th_w[int(np.argmax(ub))], 0.0)]
    best = None
    for theta in starts:
        res = _constant_scaling_from(G, structure, sc, real, w.copy(), theta, p_schedule, rounds)
        if best is None or res[2] < best[2]:
            best = res
    return best


def _constant_scaling_from(G, structure, sc, real, w, theta, p_schedule, rounds):
    from scipy.optimize import minimize
    from . import mu as MU
    for _ in range(rounds):
        Mw = MU.freqresp(G, w)
        for p in p_schedule:
            def fun(x, p=p):
                th = np.broadcast_to(np.where(real, x, 0.0), (w.size, sc.npar))
                A, bl = sc.scaled(Mw, th)
                lam, V = np.linalg.eigh(np.conj(np.swapaxes(A, 1, 2)) @ A)
                ls = 0.5 * np.log(np.maximum(lam, 1e-300))
                lse = np.logaddexp.reduce((2 * p * ls).ravel())
                wgt = np.exp((2 * p - 2) * ls - lse)
                H = (V * wgt[:, None, :]) @ np.conj(np.swapaxes(V, 1, 2)) @ np.conj(np.swapaxes(A, 1, 2))
                g = sc.grad(A, H, bl).sum(0)
                return lse / (2 * p), np.where(real, g, 0.0)
            theta = minimize(fun, theta, jac=True, method="L-BFGS-B", options={"maxiter": 100}).x
        Tl, Tr = (np.real(X) for X in MU.scaling_matrices(np.where(real, theta, 0.0), structure))
        Gs = control.ss(G.A, G.B @ np.linalg.inv(Tr), Tl @ G.C, Tl @ G.D @ np.linalg.inv(Tr))
        g, wpk = hinf_norm(Gs)
        if not np.isfinite(wpk) or np.min(np.abs(w - wpk)) < 1e-9 * max(wpk, 1.0):
            break
        w = np.sort(np.append(w, wpk))
    return Tl, Tr, float(g)


def muc(G, structure, rtol: float = 2e-3, solver: str = "CLARABEL", bracket: float = 0.95) -> dict:
    """μc of a stable closed loop: fast constant scaling, then the scaled bounded-real-lemma LMI.

    The LMI is solved for the prescaled loop G0 = T_l G T_r⁻¹ (T from :func:`constant_scaling`,
    which keeps the LMI well conditioned) by bisection on γ in [bracket·γ0, 1.02·γ0] (extended downwards
    while feasible); the total scaling is X^{1/2} T.  Returns ``{"muc": γ (LMI),
    "muc_hinf_check": ‖L G L⁻¹‖∞ (ab13dd, with the LMI's scaling), "muc_fast": γ0,
    "unscaled_hinf": ‖G‖∞, "scaling_left": L_l, "bisection_steps": k, "lmi_feasible": bool}``.
    """
    if G.nstates and np.max(np.linalg.eigvals(G.A).real) >= 0:
        return {"muc": float("inf"), "muc_hinf_check": float("inf"), "unscaled_hinf": float("inf"),
                "scaling_left": None, "bisection_steps": 0, "stable": False}
    Tl, Tr, g0 = constant_scaling(G, structure)
    Tri = np.linalg.inv(Tr)
    G0 = control.ss(G.A, G.B @ Tri, Tl @ G.C, Tl @ G.D @ Tri)
    for slack in (1.02, 1.1):                      # strict LMI: start a little above the fast value
        res = _muc_lmi(G0, structure, hi=g0 * slack, lo=bracket * g0, rtol=rtol, solver=solver)
        if res["X"] is not None:
            break
    if res["X"] is None:
        L = Tl
        check = g0
    else:
        Ll, Lr = _sqrt_blocks(structure, res["X"])
        G1 = control.ss(G0.A, G0.B @ np.linalg.inv(Lr), Ll @ G0.C, Ll @ G0.D @ np.linalg.inv(Lr))
        check = hinf_norm(G1)[0]
        L = Ll @ Tl
    return {"muc": res["gamma"] if res["X"] is not None else g0, "muc_hinf_check": float(check),
            "muc_fast": g0, "unscaled_hinf": float(hinf_norm(G)[0]), "scaling_left": L.tolist(),
            "bisection_steps": res["steps"], "lmi_feasible": res["X"] is not None, "stable": True}


def _sqrt_blocks(structure, Xs):
    rows, cols = _sizes(structure)
    from scipy.linalg import block_diag
    Ll, Lr = [], []
    for b, X, r, c in zip(structure, Xs, rows, cols):
        if b[0] == "s":
            w, V = np.linalg.eigh(0.5 * (X + X.T))
            S = (V * np.sqrt(np.maximum(w, 1e-300))) @ V.T
            Ll.append(S)
            Lr.append(S)
        else:
            Ll.append(np.sqrt(X) * np.eye(r))
            Lr.append(np.sqrt(X) * np.eye(c))
    return block_diag(*Ll), block_diag(*Lr)


def _muc_lmi(G, structure, hi: float, lo: float, rtol: float, solver: str) -> dict:
    """Bisection of the scaled bounded-real-lemma LMI on [lo, hi]; X of the last feasible γ."""
    import cvxpy as cp
    A, B, C, D = (np.asarray(X, float) for X in (G.A, G.B, G.C, G.D))
    if A.shape[0]:
        A, (s, _perm) = matrix_balance(A, permute=False, separate=True)   # A ← T⁻¹ A T, T = diag(s)
        B, C = B / s[:, None], C * s[None, :]
    n = A.shape[0]
    rows, cols = _sizes(structure)
    Xs = [cp.Variable((2, 2), symmetric=True) if b[0] == "s" else cp.Variable(nonneg=True) for b in structure]
    Xl = _blockdiag([X if b[0] == "s" else X * np.eye(r) for b, X, r in zip(structure, Xs, rows)], rows)
    Xr = _blockdiag([X if b[0] == "s" else X * np.eye(c) for b, X, c in zip(structure, Xs, cols)], cols)
    Pv = cp.Variable((n, n), symmetric=True)
    g2 = cp.Parameter(nonneg=True)
    M11 = A.T @ Pv + Pv @ A + C.T @ Xl @ C
    M12 = Pv @ B + C.T @ Xl @ D
    M22 = D.T @ Xl @ D - g2 * Xr
    LMI = cp.bmat([[M11, M12], [M12.T, M22]])
    cons = [0.5 * (LMI + LMI.T) << 0, Pv >> 0, Xr >> np.eye(sum(cols))]
    prob = cp.Problem(cp.Minimize(0), cons)

    def feasible(gam):
        g2.value = gam ** 2
        try:
            prob.solve(solver=solver)
        except cp.error.SolverError:
            return None
        if prob.status != "optimal":
            return None
        return [np.array(X.value, float) if X.ndim else float(X.value) for X in Xs]

    best = feasible(hi)
    steps = 1
    if best is None:
        return {"gamma": hi, "X": None, "steps": steps}
    while True:                                       # extend the bracket down while feasible
        r = feasible(lo)
        steps += 1
        if r is None:
            break
        hi, best, lo = lo, r, lo * 0.8
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        r = feasible(mid)
        steps += 1
        if r is None:
            lo = mid
        else:
            hi, best = mid, r
    return {"gamma": float(hi), "X": best, "steps": steps}


def muc_all(controllers: dict, dI1, dI2, analyses=ANALYSES, F=plants.F_DEFAULT, rtol: float = 2e-3) -> dict:
    """{analysis: {name: result}} for ``controllers`` = {name: (K2 (2×2 continuous), model)}."""
    out = {a: {} for a in analyses}
    for name, (K2, model) in controllers.items():
        for a in analyses:
            G, st = loop_for(a, K2, dI1, dI2, model, F)
            out[a][name] = muc(G, st, rtol=rtol)
    return out


def as_mimo(design) -> control.StateSpace:
    """2×2 continuous controller of a loaded design (diag(K, K) for a per-joint SISO design)."""
    K = control.ss(design.Ac, design.Bc, design.Cc, design.Dc)
    return K if design.mimo else control.append(K, K)
