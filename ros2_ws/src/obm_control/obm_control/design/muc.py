"""Constant-scaling μ for time-varying uncertainty, μc [4.90]–[4.94] (spec §7.6).

    μc(G) = inf_{L ∈ D_ad} ‖L_l G L_r⁻¹‖∞,   L = blockdiag(L_1, L_2, d I)  (constant, real, nonsingular)

with L_i ∈ R^{2×2} commuting with δ_i I2 (any nonsingular 2×2) and d > 0 for a full performance
block.  ‖L_l G L_r⁻¹‖∞ < γ  ⟺  ∃ P ≻ 0, X = LᵀL (blockdiag(X_1, X_2, x I), X_i ≻ 0 symmetric):

    [[Aᵀ P + P A + Cᵀ X_l C,  P B + Cᵀ X_l D],
     [Bᵀ P + Dᵀ X_l C,        Dᵀ X_l D − γ² X_r]] ≼ 0          (scaled bounded-real lemma)

(normalised by X_r ≽ I).  The value is the exact H∞ norm (slycot ab13dd) of the loop scaled by the
best constant scaling found — by a fast BFGS on a p-norm surrogate from two starts, and by the LMI
(cvxpy + Clarabel) — a rigorous upper bound whatever the optimiser did; the LMI is the certificate:
feasible just above the value (an independent upper bound), infeasible 0.5 % below it (no constant
scaling is better: the value is reproducible to 0.5 %).  The LMI is posed on a balanced realisation
with its (nearly) non-minimal states truncated, Glover's bound added (:func:`lmi_realisation`).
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
from .blas import one_thread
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


def _local_peaks(ub, n: int = 3):
    """Indices of the ``n`` highest local maxima of a curve (ends included)."""
    u = np.asarray(ub, float)
    left = np.concatenate([[-np.inf], u[:-1]])
    right = np.concatenate([u[1:], [-np.inf]])
    pk = np.where((u >= left) & (u >= right))[0]
    return pk[np.argsort(u[pk])[::-1][:n]]


def constant_scaling(G, structure, w=None, p_schedule=(8, 64), rounds: int = 2, n_peaks: int = 2,
                     return_starts: bool = False):
    """Constant real T (upper triangular per δ-block, d per full block) minimising the p-norm of
    σ_k(T G(jω) T⁻¹) over the grid and k (L-BFGS); the grid gets the exact peak frequency of the
    scaled system after each round.  Starts: D = I and the real part of the frequency-wise optimal
    scaling at each of the ``n_peaks`` highest local peaks of μ(ω) (multi-start: the p-norm problem
    is not convex in T, and one start moved μc by up to 10 % between runs).  Each start's value is the
    exact norm ‖T_l G T_r⁻¹‖∞ (ab13dd).  Returns (T_l, T_r, that norm) of the best start
    [, the norm per start]."""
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
    # the frequency-wise scaling only seeds a start and picks the optimiser's grid: p = 8 is enough
    ub, th_w = MU.mu_upper(MU.freqresp(G, w), structure, p_schedule=(8,), maxiter=40)
    starts = [np.zeros(sc.npar)] + [np.where(real, th_w[k], 0.0) for k in _local_peaks(ub, n_peaks)]
    best, values = None, []
    for theta in starts:
        res = _constant_scaling_from(G, structure, sc, real, w.copy(), theta, p_schedule, rounds, ub)
        values.append(res[2])
        if best is None or res[2] < best[2]:
            best = res
    return (*best, values) if return_starts else best


def _constant_scaling_from(G, structure, sc, real, w, theta, p_schedule, rounds, mu_w, keep: float = 0.25):
    """One start of :func:`constant_scaling`.  Each round optimises on the frequencies where σ̄ of the
    currently scaled loop is ≥ ``keep``·its grid maximum (elsewhere σ_k^{2p}, p ≥ 8, contributes
    < 1e-9 of the sum) or the frequency-wise μ (``mu_w``, a lower bound of σ̄ for any scaling) is ≥
    ``keep``·its maximum, and the frequencies selected before; then adds the exact peak frequency of the scaled loop (ab13dd) to the grid;
    rounds continue (up to ``rounds`` + 2) until that peak is already on the grid."""
    from scipy.optimize import minimize
    from . import mu as MU
    Mall = MU.freqresp(G, w)
    mu_w = np.asarray(mu_w, float)
    sel = mu_w >= keep * mu_w.max()
    for rnd in range(rounds + 2):
        A0, _ = sc.scaled(Mall, np.broadcast_to(np.where(real, theta, 0.0), (w.size, sc.npar)))
        s0 = np.linalg.norm(A0, 2, axis=(1, 2))
        sel = sel | (s0 >= keep * s0.max())
        Mw = Mall[sel]
        nw = int(sel.sum())
        for p in p_schedule:
            def fun(x, p=p):
                th = np.broadcast_to(np.where(real, x, 0.0), (nw, sc.npar))
                A, bl = sc.scaled(Mw, th)
                lam, V = np.linalg.eigh(np.conj(np.swapaxes(A, 1, 2)) @ A)
                ls = 0.5 * np.log(np.maximum(lam, 1e-300))
                lse = np.logaddexp.reduce((2 * p * ls).ravel())
                wgt = np.exp((2 * p - 2) * ls - lse)
                H = (V * wgt[:, None, :]) @ np.conj(np.swapaxes(V, 1, 2)) @ np.conj(np.swapaxes(A, 1, 2))
                g = sc.grad(A, H, bl).sum(0)
                return lse / (2 * p), np.where(real, g, 0.0)
            theta = minimize(fun, theta, jac=True, method="BFGS", options={"maxiter": 100, "gtol": 1e-9}).x
        Tl, Tr = (np.real(X) for X in MU.scaling_matrices(np.where(real, theta, 0.0), structure))
        Gs = control.ss(G.A, G.B @ np.linalg.inv(Tr), Tl @ G.C, Tl @ G.D @ np.linalg.inv(Tr))
        g, wpk = hinf_norm(Gs)
        if not np.isfinite(wpk) or np.min(np.abs(w - wpk)) < 1e-9 * max(wpk, 1.0):
            break
        if rnd >= rounds - 1 and s0.max() >= g * (1 - 1e-4):
            break                                      # the grid already holds the peak (to 1e-4)
        k = int(np.searchsorted(w, wpk))
        w = np.insert(w, k, wpk)
        Mall = np.insert(Mall, k, MU.freqresp(G, [wpk])[0], axis=0)
        sel = np.insert(sel, k, True)
    return Tl, Tr, float(g)


#: the LMI certifies γ = (1 + CERT_SLACK) × the fast value (a strict LMI needs a little room)
CERT_SLACK = 2e-3
#: the value is "certified" when the LMI is infeasible (1 − REPRO_TOL) below it: no constant scaling
#: does better by more than this, so two runs (or machines) agree to it whatever the optimiser did
REPRO_TOL = 5e-3
#: the LMI's realisation may be truncated by up to this fraction of the value (Glover's bound)
TRUNC_BUDGET = 2e-4
#: Hankel singular values below this fraction of the largest are truncated before the LMI
HSV_TOL = 1e-8


def lmi_realisation(G0, budget: float = 0.0):
    """(G_b, bound): a balanced realisation of the stable G0 truncated to the smallest order whose
    Glover bound 2 Σ σ_discarded on ‖G0 − G_b‖∞ is ≤ ``budget`` (slycot ab09ad; at least the states
    with σ > HSV_TOL·σ_1 are dropped: those are numerically non-minimal), and that bound.

    Why: the loops hold nearly non-minimal states — the ws quasi-integrators at −1e-5 (their
    residues are 1e-7…1e-5: the controller's own quasi-integrator nearly cancels them) and the
    copies of the weights inside the central controllers — and on those the bounded-real-lemma LMI
    is degenerate: Clarabel failed on it at any γ (even 10× the norm; 25 of 36 values uncertified
    before).  By the triangle inequality ‖L G0 L⁻¹‖∞ ≤ ‖L G_b L⁻¹‖∞ + ‖L‖ ‖L⁻¹‖ ‖G0 − G_b‖∞, and
    with L = X^{1/2} from the LMI (X_r ≽ I, so ‖L⁻¹‖ ≤ 1) the certificate for the full loop is
    γ + ‖L‖·bound (``muc_certified``); :func:`muc` also reports the exact norm of the full loop with
    that L.  Fewer states also make the LMI cheaper (the SDP grows like n⁶)."""
    import warnings
    from .reduction import balanced_truncation
    if G0.nstates == 0:
        return G0, 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")               # ab09ad: "nr set to the order of a minimal realisation"
        full = balanced_truncation(G0, G0.nstates)
        hsv = np.asarray(full.hsv, float)
        if not hsv.size or hsv[0] <= 0:
            return full.Kr, 0.0
        tail = 2.0 * np.concatenate([np.cumsum(hsv[::-1])[::-1], [0.0]])   # tail[k] = 2 Σ_{i≥k} σ_i
        k = int(np.argmax(tail <= max(budget, 0.0)))                      # smallest order within budget
        k = min(k, int(np.sum(hsv > HSV_TOL * hsv[0])))
        if k >= G0.nstates or k == 0:
            return full.Kr, float(tail[min(k, hsv.size)]) if k else float(tail[0])
        red = balanced_truncation(G0, k)
    return red.Kr, float(tail[k])


def _scaled(G, Tl, Tr):
    Tri = np.linalg.inv(Tr)
    return control.ss(G.A, G.B @ Tri, Tl @ G.C, Tl @ G.D @ Tri)


def muc(G, structure, rtol: float = 2e-3, solver: str = "CLARABEL", bracket: float = 0.95,
        certify: bool = True) -> dict:
    """μc of a stable closed loop: the exact norm of the best constant scaling found, LMI-certified.

    1. :func:`constant_scaling` from two starts (D = I and the real part of the frequency-wise
       optimal scaling at the highest peak of μ(ω)); each start's value is the exact
       norm ‖T_l G T_r⁻¹‖∞ (ab13dd), a rigorous upper bound of μc; the smallest is γ0.
    2. Certificate: the scaled bounded-real-lemma LMI on the prescaled loop T_l G T_r⁻¹ in a balanced
       realisation with its (nearly) non-minimal states truncated (:func:`lmi_realisation`), at
       γ = (1 + CERT_SLACK)·γ0 − bound (then 2 %, 10 % above γ0); feasible ⇒ μc ≤ ``muc_certified`` =
       γ + bound (Glover's bound of the truncation).  The LMI's own scaling X^{1/2} T is a further
       candidate (its exact norm ``muc_hinf_check``); the value ``muc`` is the smallest exact norm.

    3. Optimality: the LMI at (1 − REPRO_TOL)·value; infeasible ⇒ no constant scaling is 0.5 % better
       (``lmi_lower``), ``certified`` true; feasible ⇒ its scaling's exact norm is a new value, retried
       up to three times.

    Returns ``{"muc", "muc_fast" (step 1), "muc_hinf_check" (LMI scalings, best exact norm),
    "muc_certified" (LMI + truncation bound, or inf), "lmi_lower", "certified",
    "truncation_bound", "lmi_states", "starts" (exact norm per start), "unscaled_hinf", "scaling_left",
    "lmi_feasible", "stable"}``.  (``rtol``, ``bracket``: kept for callers; the bisection is gone.)
    """
    if G.nstates and np.max(np.linalg.eigvals(G.A).real) >= 0:
        return {"muc": float("inf"), "muc_hinf_check": float("inf"), "unscaled_hinf": float("inf"),
                "muc_certified": float("inf"), "certified": False,
                "scaling_left": None, "bisection_steps": 0, "stable": False}
    Tl, Tr, g0, starts = constant_scaling(G, structure, return_starts=True, n_peaks=1)
    value, L_best = g0, Tl
    out = {"muc_fast": g0, "starts": starts, "unscaled_hinf": float(hinf_norm(G)[0]), "lmi_feasible": False,
           "muc_certified": float("inf"), "muc_hinf_check": float("nan"), "truncation_bound": 0.0, "lmi_states": 0,
           "lmi_lower": None,
           "bisection_steps": 0, "stable": True}
    if certify:
        Gb, bound = lmi_realisation(_scaled(G, Tl, Tr), budget=TRUNC_BUDGET * g0)
        out.update(truncation_bound=bound, lmi_states=int(Gb.nstates))
        steps = 0

        def lmi_at(gam):
            nonlocal value, L_best, steps
            X = _lmi_feasible(Gb, structure, gam, solver)
            steps += 1
            if X is None:
                return False
            Ll, Lr = _sqrt_blocks(structure, X)
            out["_last_Lnorm"] = float(np.linalg.norm(Ll, 2))
            check = float(hinf_norm(_scaled(G, Ll @ Tl, Lr @ Tr))[0])
            if not np.isfinite(out["muc_hinf_check"]) or check < out["muc_hinf_check"]:
                out["muc_hinf_check"] = check
            if check < value:
                value, L_best = check, Ll @ Tl
            return True
        # upper certificate (and the LMI's own scaling as one more candidate)
        for slack in (CERT_SLACK, 0.02, 0.1):
            target = (1 + slack) * g0 - bound
            if target > 0 and lmi_at(target):
                # ‖L G0 L⁻¹‖ ≤ γ + ‖L‖ ‖L⁻¹‖ bound, ‖L⁻¹‖ ≤ 1 (X_r ≽ I): rigorous for the full loop
                out.update(lmi_feasible=True, muc_certified=float(target + out["_last_Lnorm"] * bound))
                break
        # optimality: no constant scaling 0.5 % below the value (LMI infeasible there) ⇒ reproducible
        if out["lmi_feasible"]:
            gam = value
            for _ in range(4):                         # feasible below: go down (new value or not)
                gam = (1 - REPRO_TOL) * min(gam, value)
                if not lmi_at(gam + bound):
                    out["lmi_lower"] = float(gam)
                    break
        out["bisection_steps"] = steps
    out.pop("_last_Lnorm", None)
    out.update(muc=float(value), scaling_left=np.asarray(L_best).tolist(),
               certified=bool(out["lmi_feasible"] and out.get("lmi_lower") is not None
                              and out["lmi_lower"] >= (1 - REPRO_TOL) * value * (1 - 1e-9)))
    return out


def _lmi_feasible(G, structure, gam: float, solver: str):
    """X (per block) of the scaled bounded-real-lemma LMI at γ, or None (see :func:`_muc_lmi`)."""
    prob, g2, Xs = _lmi_problem(G, structure)
    g2.value = gam ** 2
    import warnings
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")            # "solution may be inaccurate": rejected below
            prob.solve(solver=solver)
    except Exception:                                  # cvxpy SolverError: not certified here
        return None
    if prob.status != "optimal":
        return None
    return [np.array(X.value, float) if X.ndim else float(X.value) for X in Xs]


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


def _lmi_problem(G, structure):
    """cvxpy problem of the scaled bounded-real-lemma LMI of G (balanced A), parameter γ², variables X."""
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
    return cp.Problem(cp.Minimize(0), cons), g2, Xs


def _muc_lmi(G, structure, hi: float, lo: float, rtol: float, solver: str) -> dict:
    """Bisection of the scaled bounded-real-lemma LMI on [lo, hi]; X of the last feasible γ."""
    import cvxpy as cp
    prob, g2, Xs = _lmi_problem(G, structure)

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


@one_thread
def _muc_task(args):
    name, a, K2m, model, dI1, dI2, F, rtol = args
    G, st = loop_for(a, control.ss(*K2m), dI1, dI2, model, F)
    return name, a, muc(G, st, rtol=rtol)


def muc_all(controllers: dict, dI1, dI2, analyses=ANALYSES, F=plants.F_DEFAULT, rtol: float = 2e-3,
            workers: int | None = None) -> dict:
    """{analysis: {name: result}} for ``controllers`` = {name: (K2 (2×2 continuous), model)}.

    ``workers``: processes (default: one per core, at most 2 — the values are independent; each is
    deterministic, so the result does not depend on the number of workers)."""
    import os
    tasks = [(name, a, tuple(np.asarray(X, float) for X in (K2.A, K2.B, K2.C, K2.D)), model, dI1, dI2, F, rtol)
             for name, (K2, model) in controllers.items() for a in analyses]    # matrices: StateSpace won't pickle
    workers = min(2, os.cpu_count() or 1) if workers is None else int(workers)
    out = {a: {} for a in analyses}
    if workers <= 1 or len(tasks) <= 1:
        results = list(map(_muc_task, tasks))
    else:
        import concurrent.futures as cf
        from ..forking import fork_context, worker_init
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=fork_context(), initializer=worker_init) as pool:
            results = list(pool.map(_muc_task, tasks))
    for name, a, r in results:
        out[a][name] = r
    # analysis-major order, controllers in the given order (as before)
    return {a: {n: out[a][n] for n in controllers} for a in analyses}


def as_mimo(design) -> control.StateSpace:
    """2×2 continuous controller of a loaded design (diag(K, K) for a per-joint SISO design)."""
    K = control.ss(design.Ac, design.Bc, design.Cc, design.Dc)
    return K if design.mimo else control.append(K, K)
