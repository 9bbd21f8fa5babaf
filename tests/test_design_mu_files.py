"""Every committed μ-synthesis design file (config/controllers/K1b*.json, K2b*.json, full order and
reduced) against its own claim, recomputed here from the spec and the file's controller alone.

For each file: Paug1b [4.77] or Paug2b [4.80] is rebuilt with the project's plant builders
(obm_control.design.plants, ΔI1/ΔI2 from the rig parameters), the file's continuous 2×2
error-feedback controller closes it (u = −K y, lft.lft_lower_ss), and μ of the closed loop M(jω),
z = M w, w = Δ z, is bounded for the structure of [4.81]–[4.83],

    Δ = blockdiag(δ1 I2, δ2 I2, Δ_P),  Δ_P ∈ C^{2×4} (Paug1b) or C^{4×4} (Paug2b),

with the scalars complex, as the files state ("scalars treated as complex": the μ that D-scaling and
D–K iteration see). Nothing of obm_control.design.mu or .dk is used, and of the file only its name
(configuration and oscillation model, checked against the file's own keys), F, the continuous
controller and, as one more frequency to look at, the claimed peak frequency:

* upper bound μ ≤ σ̄(T_l M T_r⁻¹), T_l = blockdiag(T1, T2, I4), T_r = blockdiag(T1, T2, I), T_i upper
  triangular with positive diagonal (D_i = T_iᴴT_i any Hermitian positive definite 2×2): one BFGS per
  frequency (run side by side) on the p-norm surrogate (p = 8, 64, 512) with an analytic gradient;
  the value kept is σ̄ at the scaling found, a valid bound whatever the optimiser did. Grid: 60 log
  points over the [4.88] range 0.1–1000 rad/s plus 7 points across every lightly damped closed-loop
  pole, two rounds of local refinement at the peak, and the file's claimed peak frequency. At the
  peak the D-scaling problem is also solved as the LMI Mᴴ X_l M ≼ β² X_r (cvxpy + Clarabel, bisection
  on β), σ̄ recomputed with the LMI's scaling: the optimiser must not be beaten by it;
* lower bound μ ≥ ρ(M Δ) for Δ in the structure with σ̄(Δ) ≤ 1: Δ aligned with the scaled principal
  singular vectors, then ρ(M Δ) maximised over the block phases and the rank-one Δ_P (BFGS); the
  perturbation Δ/λ (λ the dominant eigenvalue) is checked to make I − M Δ/λ singular — a destabilising
  perturbation of size 1/ρ. Computed at the peak of the upper bound and at the file's peak frequency.

Measured on the committed files (this machine): recomputed and claimed upper bounds agree within
0.4 % (K2b3red: the independent optimiser, even restarted from its neighbours' scalings, stays at
0.7615 against the claimed 0.7586 near 40 rad/s; the project's optimiser and its lower bound give
[0.7488, 0.7532] there), mostly within 1e-6; the lower bound meets the upper bound at the peak.
About 6 s CPU per file here (the neighbour restarts only near the peak, :func:`polish`: 7.4 s before).

The checks are on the file's claim (``mu_upper``, ``mu_lower``) whatever file is committed, so the
test keeps working when better designs replace these ones.
"""
import functools
import json
import re
import warnings
from pathlib import Path

import control
import numpy as np
import pytest
from scipy.optimize import minimize

from obm_control.design import lft, plants
from obm_control.design.inertia import vertex_matrices
from obm_plant.params import load_rig_params

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted(p for p in (ROOT / "config" / "controllers").glob("K[12]b*.json"))
MODELS = {"1": "single", "2": "double", "3": "bretschneider"}
W_RANGE = (0.1, 1000.0)                 # [4.88]
TOL_UPPER = 1e-2                        # |recomputed upper − claimed upper| / claimed upper (issue: 1 %; the
                                        # independent optimiser stalls at 0.4 % above the claim on K2b3red)
TOL_LOWER = 1e-3                        # a destabilising Δ may not beat the claimed upper bound by more


# --------------------------------------------------------------------------------------------
# plant, loop, structure (spec §7.4)
# --------------------------------------------------------------------------------------------

def closed_loop(path):
    """(M as a state space [w, w_p] → [z, z_p], number of performance inputs m_P, data)."""
    data = json.loads(path.read_text())
    m = re.fullmatch(r"K([12])b([123])(red)?", path.stem)
    assert m, path.name
    config, model = m.group(1) + "b", MODELS[m.group(2)]
    assert (data["configuration"], data["oscillation_model"]) == (config, model)
    dI1, dI2 = vertex_matrices(load_rig_params())
    build = plants.paug1b if config == "1b" else plants.paug2b
    P = build(model, dI1, dI2, tuple(data["F"]))
    c = data["continuous"]
    K = control.ss(*(np.asarray(c[k], float) for k in "ABCD"))
    assert K.ninputs == K.noutputs == 2
    cl = lft.lft_lower_ss(P, -K, 2, 2)          # the file stores ū = K e, e = −y
    m_p = 2 if config == "1b" else 4            # w_p = −r (1b) or [−r, n′] (2b); z_p = [Ws(−e), Wu u]
    assert (cl.noutputs, cl.ninputs) == (8, 4 + m_p)
    return cl, m_p, data


def freqresp(sys, w):
    A, B, C, D = (np.asarray(X, float) for X in (sys.A, sys.B, sys.C, sys.D))
    S = 1j * np.asarray(w)[:, None, None] * np.eye(A.shape[0])[None] - A[None]
    return C[None] @ np.linalg.solve(S, np.broadcast_to(B.astype(complex), (len(w),) + B.shape)) + D[None]


def grid(cl, n=60):
    w = np.logspace(np.log10(W_RANGE[0]), np.log10(W_RANGE[1]), n)
    extra = []
    for p in np.linalg.eigvals(cl.A):
        wn = abs(p)
        if p.imag > 0 and -p.real / wn < 0.2:
            zeta = max(-p.real / wn, 1e-4)
            extra += list(wn * (1 + zeta * np.array([-3.0, -1.5, -0.5, 0.0, 0.5, 1.5, 3.0])))
    w = np.unique(np.concatenate([w, extra]))
    return w[(w >= W_RANGE[0]) & (w <= W_RANGE[1])]


# --------------------------------------------------------------------------------------------
# upper bound: D-scalings (own BFGS on a p-norm surrogate; LMI at the peak)
# --------------------------------------------------------------------------------------------

def scalings(theta, m_p):
    """T_l (nw, 8, 8) and T_r⁻¹ (nw, 4 + m_p, 4 + m_p) for θ (nw, 8): per δ-block i
    T_i = [[e^{a}, b + jc], [0, e^{d}]], θ_i = (a, d, b, c); performance block I."""
    nw = theta.shape[0]
    Tl = np.broadcast_to(np.eye(8, dtype=complex), (nw, 8, 8)).copy()
    Tri = np.broadcast_to(np.eye(4 + m_p, dtype=complex), (nw, 4 + m_p, 4 + m_p)).copy()
    for i in range(2):
        a, d, b, c = (theta[:, 4 * i + k] for k in range(4))
        ea, ed, off = np.exp(a), np.exp(d), b + 1j * c
        s = slice(2 * i, 2 * i + 2)
        Tl[:, s, s] = np.stack([np.stack([ea, off], -1), np.stack([0 * ea, ed], -1)], -2)
        Tri[:, s, s] = np.stack([np.stack([1 / ea, -off / (ea * ed)], -1), np.stack([0 * ea, 1 / ed], -1)], -2)
    return Tl, Tri


def surrogate(theta, M, m_p, p):
    """Per frequency (1/2p) log Σ_k σ_k(A)^{2p}, A = T_l M T_r⁻¹, and its gradient in θ."""
    Tl, Tri = scalings(theta, m_p)
    A = Tl @ M @ Tri
    lam, V = np.linalg.eigh(np.conj(np.swapaxes(A, 1, 2)) @ A)
    ll = np.log(np.maximum(lam, 1e-300))
    lse = np.logaddexp.reduce(p * ll, axis=1)
    wk = np.exp((p - 1) * ll - lse[:, None])                     # λ_k^{p−1} / Σ λ^p
    W = (V * wk[:, None, :]) @ np.conj(np.swapaxes(V, 1, 2)) @ np.conj(np.swapaxes(A, 1, 2))
    AW, WA = A @ W, W @ A                                        # d(lse/2p) = Re tr(W dA)
    g = np.zeros_like(theta)
    for i in range(2):                                           # dA = dT_l T_l⁻¹ A − A dT_r T_r⁻¹
        s = slice(2 * i, 2 * i + 2)
        T = Tl[:, s, s]
        N = np.linalg.solve(T, AW[:, s, s] - WA[:, s, s])        # … = Re tr(N dT_i)
        g[:, 4 * i] = np.real(N[:, 0, 0] * T[:, 0, 0])
        g[:, 4 * i + 1] = np.real(N[:, 1, 1] * T[:, 1, 1])
        g[:, 4 * i + 2] = np.real(N[:, 1, 0])
        g[:, 4 * i + 3] = -np.imag(N[:, 1, 0])
    return lse / (2 * p), g


def bfgs(fg, x, iters=80):
    """Independent BFGS minimisations, one per row of x, run side by side (Armijo backtracking)."""
    nw, n = x.shape
    f, g = fg(x)
    H = np.broadcast_to(np.eye(n), (nw, n, n)).copy()
    active = np.ones(nw, bool)
    for _ in range(iters):
        d = -np.einsum("kij,kj->ki", H, g)
        slope = np.einsum("ki,ki->k", g, d)
        bad = slope >= 0
        H[bad], d[bad] = np.eye(n), -g[bad]
        slope[bad] = -np.einsum("ki,ki->k", g[bad], g[bad])
        t = np.minimum(1.0, 1.0 / np.maximum(np.abs(d).max(1), 1e-300))     # steps ≤ 1 in log scale
        ok = np.zeros(nw, bool)
        xn, fn, gn = x.copy(), f.copy(), g.copy()
        for _ls in range(25):
            xt = x + t[:, None] * d
            ft, gt = fg(xt)
            new = active & ~ok & (ft <= f + 1e-4 * t * slope)
            xn[new], fn[new], gn[new] = xt[new], ft[new], gt[new]
            ok |= new
            if np.all(ok | ~active):
                break
            t = np.where(ok, t, 0.5 * t)
        s_, y_ = xn - x, gn - g
        decrease = f - fn
        x, f, g = xn, fn, gn
        sy = np.einsum("ki,ki->k", s_, y_)
        upd = ok & (sy > 1e-14)
        if upd.any():
            r = 1.0 / sy[upd]
            V = np.eye(n)[None] - r[:, None, None] * np.einsum("ki,kj->kij", s_[upd], y_[upd])
            H[upd] = V @ H[upd] @ np.swapaxes(V, 1, 2) + r[:, None, None] * np.einsum("ki,kj->kij", s_[upd], s_[upd])
        active &= ok & (decrease > 1e-13 * np.maximum(1.0, np.abs(f))) & (np.abs(g).max(1) > 1e-10)
        if not active.any():
            break
    return x


def upper_bound(M, m_p, theta0=None):
    """σ̄(T_l M T_r⁻¹) per frequency at the scalings found, and the scalings θ."""
    theta = np.zeros((M.shape[0], 8)) if theta0 is None else theta0.copy()
    for p in (8, 64, 512):
        theta = bfgs(lambda x, p=p: surrogate(x, M, m_p, p), theta)
    Tl, Tri = scalings(theta, m_p)
    return np.linalg.norm(Tl @ M @ Tri, 2, axis=(1, 2)), theta


def polish(M, m_p, ub, th, sweeps=2, near=0.9):
    """Restart each frequency from its neighbours' scalings and keep the smaller bound (the scalings
    vary smoothly with ω; a start from D = I can stall: measured 0.790 against 0.753 at one point of
    K2b3red, the LMI failing there too). Only the frequencies whose bound is within ``near`` of the
    peak are restarted (repeated while restarts bring new ones within it): the others cannot be the
    peak, and an unpolished bound is still a valid bound (it can only err high)."""
    done = np.zeros(ub.size, bool)
    while True:
        todo = (ub >= near * ub.max()) & ~done
        if not todo.any():
            return ub, th
        idx = np.flatnonzero(todo)
        for _ in range(sweeps):           # both neighbours' starts in one batch
            starts = np.concatenate([np.roll(th, 1, axis=0)[todo], np.roll(th, -1, axis=0)[todo]])
            ub2, th2 = upper_bound(np.concatenate([M[todo], M[todo]]), m_p, starts)
            ub, th = ub.copy(), th.copy()
            for half in (slice(0, idx.size), slice(idx.size, 2 * idx.size)):
                better = ub2[half] < ub[idx]
                ub[idx[better]], th[idx[better]] = ub2[half][better], th2[half][better]
        done |= todo


def lmi_upper(M, m_p, beta0, rtol=1e-3):
    """min over D of σ̄: bisection on the LMI Mᴴ X_l M ≼ β² X_r, X_l = blockdiag(X1, X2, I4),
    X_r = blockdiag(X1, X2, I_{m_P}), X_i ≽ 0 Hermitian (cvxpy + Clarabel). Returns σ̄(X_l^{1/2} M X_r^{-1/2})
    with the scaling of the smallest feasible β (a valid bound) and the largest β found infeasible."""
    import cvxpy as cp
    X = [cp.Variable((2, 2), hermitian=True) for _ in range(2)]
    Z = np.zeros

    def bd(n_last):
        return cp.bmat([[X[0], Z((2, 2)), Z((2, n_last))], [Z((2, 2)), X[1], Z((2, n_last))],
                        [Z((n_last, 2)), Z((n_last, 2)), np.eye(n_last)]])
    b2 = cp.Parameter(nonneg=True)
    lhs = M.conj().T @ bd(4) @ M - b2 * bd(m_p)
    prob = cp.Problem(cp.Minimize(0), [0.5 * (lhs + lhs.H) << 0, X[0] >> 0, X[1] >> 0])

    def solve(beta):
        b2.value = beta ** 2
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")                  # "solution may be inaccurate"
                prob.solve(solver="CLARABEL")
        except cp.error.SolverError:
            return None
        return [x.value for x in X] if prob.status == "optimal" else None

    lo, hi = 0.99 * beta0, 1.002 * beta0
    best = solve(hi)
    if best is None:
        return float("inf"), lo
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        r = solve(mid)
        if r is None:
            lo = mid
        else:
            hi, best = mid, r
    Tl, Tr = np.eye(8, dtype=complex), np.eye(4 + m_p, dtype=complex)
    for i, Xi in enumerate(best):
        lam, V = np.linalg.eigh(0.5 * (Xi + Xi.conj().T))
        R = (V * np.sqrt(np.maximum(lam, 1e-300))) @ V.conj().T
        Tl[2 * i:2 * i + 2, 2 * i:2 * i + 2] = R
        Tr[2 * i:2 * i + 2, 2 * i:2 * i + 2] = R
    return float(np.linalg.norm(Tl @ M @ np.linalg.inv(Tr), 2)), lo


# --------------------------------------------------------------------------------------------
# lower bound: a destabilising perturbation in the structure
# --------------------------------------------------------------------------------------------

def delta(x, m_p):
    """Δ = blockdiag(e^{jφ1} I2, e^{jφ2} I2, u vᴴ/(‖u‖‖v‖)), x = [φ1, φ2, Re u, Im u, Re v, Im v]."""
    u = x[2:2 + m_p] + 1j * x[2 + m_p:2 + 2 * m_p]
    v = x[2 + 2 * m_p:6 + 2 * m_p] + 1j * x[6 + 2 * m_p:10 + 2 * m_p]
    D = np.zeros((4 + m_p, 8), complex)
    D[0:2, 0:2] = np.exp(1j * x[0]) * np.eye(2)
    D[2:4, 2:4] = np.exp(1j * x[1]) * np.eye(2)
    D[4:, 4:] = np.outer(u / np.linalg.norm(u), np.conj(v) / np.linalg.norm(v))
    return D


def lower_bound(M, m_p, theta):
    """ρ(M Δ) maximised over the structure, started from the scaled principal singular vectors."""
    Tl, Tri = scalings(theta[None], m_p)
    U, _, Vh = np.linalg.svd(Tl[0] @ M @ Tri[0])
    xw = Tri[0] @ Vh[0].conj()                                   # M xw = σ yz
    yz = np.linalg.solve(Tl[0], U[:, 0])
    x0 = np.concatenate([[np.angle(np.vdot(yz[0:2], xw[0:2])), np.angle(np.vdot(yz[2:4], xw[2:4]))],
                         xw[4:].real, xw[4:].imag, yz[4:].real, yz[4:].imag])

    def rho(x):
        return np.max(np.abs(np.linalg.eigvals(M @ delta(x, m_p))))
    r = minimize(lambda x: -rho(x), x0, method="BFGS", options={"gtol": 1e-10, "maxiter": 400})
    x = r.x if -r.fun >= rho(x0) else x0
    D = delta(x, m_p)
    lam = np.linalg.eigvals(M @ D)
    lam = lam[np.argmax(np.abs(lam))]
    # the destabilising perturbation Δ/λ: in the structure, σ̄ = 1/|λ|, det(I − M Δ/λ) = 0
    smin = np.linalg.svd(np.eye(8) - M @ D / lam, compute_uv=False)[-1]
    return float(abs(lam)), float(np.linalg.norm(D, 2)), float(smin)


# --------------------------------------------------------------------------------------------
# the recomputation and the checks
# --------------------------------------------------------------------------------------------

def recompute(path):
    cl, m_p, data = closed_loop(path)
    stable = float(np.max(np.linalg.eigvals(cl.A).real))
    w = grid(cl)
    ub, th = polish(freqresp(cl, w), m_p, *upper_bound(freqresp(cl, w), m_p))
    for _ in range(2):                                           # local refinement at the peak
        k = int(np.argmax(ub))
        wl = np.geomspace(w[max(k - 1, 0)], w[min(k + 1, w.size - 1)], 13)[1:-1]
        ubl, thl = upper_bound(freqresp(cl, wl), m_p, np.repeat(th[k:k + 1], wl.size, 0))
        w, ub, th = np.concatenate([w, wl]), np.concatenate([ub, ubl]), np.concatenate([th, thl])
        o = np.argsort(w)
        w, ub, th = w[o], ub[o], th[o]
        ub, th = polish(freqresp(cl, w), m_p, ub, th, sweeps=1)
    k = int(np.argmax(ub))
    Mk = freqresp(cl, w[k:k + 1])[0]
    lmi, _ = lmi_upper(Mk, m_p, ub[k])
    out = {"stable": stable, "n_grid": int(w.size), "w_peak": float(w[k]), "optimiser": float(ub[k]), "lmi": lmi,
           "upper_grid": min(float(ub[k]), lmi)}
    lk = lower_bound(Mk, m_p, th[k])
    # at the file's own peak frequency (warm start from the nearest grid point)
    wf = float(data["w_peak_rad_s"])
    Mf = freqresp(cl, [wf])
    ubf, thf = upper_bound(Mf, m_p, th[np.argmin(np.abs(np.log(w / wf)))][None])
    lf = lower_bound(Mf[0], m_p, thf[0])
    out.update(upper_at_file_w=float(ubf[0]), lower_at_file_w=lf[0], upper=max(out["upper_grid"], float(ubf[0])),
               lower=max(lk[0], lf[0]), lower_grid=lk[0], delta_norm=max(lk[1], lf[1]), det_smin=max(lk[2], lf[2]))
    return out, data


def test_the_mu_design_files_are_there():
    names = {p.stem for p in FILES}
    assert {f"K{c}b{j}{r}" for c in "12" for j in "123" for r in ("", "red")} <= names


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_mu_claim_of_the_design_file(path):
    r, data = recompute(path)
    up, lo = float(data["mu_upper"]), float(data["mu_lower"])
    assert r["stable"] < 0, "the file's controller does not stabilise its generalized plant"
    # the recomputed bounds bracket μ: valid D-scaling bounds, destabilising perturbations of size 1/lower
    assert r["delta_norm"] <= 1 + 1e-9 and r["det_smin"] < 1e-9
    assert r["lower_grid"] <= r["upper_grid"] * (1 + 1e-6)
    assert r["lower_at_file_w"] <= r["upper_at_file_w"] * (1 + 1e-6)
    # the LMI (exact D-scaling optimum up to the solver) finds no scaling better than the optimiser's
    assert r["optimiser"] <= r["lmi"] * (1 + 2e-3)
    # the file's claim: lower ≤ upper; the upper bound recomputed at the claimed peak frequency is the
    # claimed value; nowhere on the [4.88] range is the bound higher; no destabilising perturbation is
    # smaller than the claimed upper bound allows, and the claimed lower bound is not above μ's upper bound
    assert lo <= up * (1 + 1e-9)
    assert r["upper_at_file_w"] == pytest.approx(up, rel=TOL_UPPER)
    assert r["upper"] <= up * (1 + TOL_UPPER)
    assert r["lower"] <= up * (1 + TOL_LOWER)
    assert lo <= r["upper"] * (1 + TOL_UPPER)


# --------------------------------------------------------------------------------------------
# the designs against the γ-iteration designs and the reduction against Glover's bound
# --------------------------------------------------------------------------------------------

def siso_loop(name_ij, config, model):
    """Closed loop of the committed γ-iteration design K_ij (diag(K, K)) on Paug1b/Paug2b."""
    data = json.loads((ROOT / "config" / "controllers" / f"{name_ij}.json").read_text())
    dI1, dI2 = vertex_matrices(load_rig_params())
    build = plants.paug1b if config == "1b" else plants.paug2b
    P = build(model, dI1, dI2, tuple(data["F"]))
    c = data["continuous"]
    K = control.ss(*(np.asarray(c[k], float) for k in "ABCD"))
    return lft.lft_lower_ss(P, -control.append(K, K), 2, 2)


def siso_mu_lower(cl, m_p):
    """Lower bound of μ of a loop: destabilising perturbations at the peak of the upper bound."""
    w = grid(cl)
    ub, th = upper_bound(freqresp(cl, w), m_p)
    best = 0.0
    for k in np.argsort(ub)[-3:]:
        lam, dnorm, smin = lower_bound(freqresp(cl, w[k:k + 1])[0], m_p, th[k])
        assert dnorm <= 1 + 1e-9 and smin < 1e-9                 # a true destabilising perturbation
        best = max(best, lam)
    return best, float(ub.max())


@functools.lru_cache(maxsize=None)
def siso_bounds(name_ij, config, model, m_p):
    """:func:`siso_mu_lower` of :func:`siso_loop`, once per γ-iteration design and structure (a full
    design and its reduction share them)."""
    return siso_mu_lower(siso_loop(name_ij, config, model), m_p)


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_mu_design_beats_its_start_and_the_gamma_iteration_designs(path):
    """μ of each design on its own structure is at most that of the γ-iteration designs K1j and K2j
    (the D–K iteration's starting controllers, diag(K, K)): the design's upper bound (the claim, checked
    against an independent recomputation above) against a *lower* bound of the SISO design's μ
    (a destabilising perturbation found here) — a comparison that holds whatever the optimisers did."""
    data = json.loads(path.read_text())
    m = re.fullmatch(r"K([12])b([123])(red)?", path.stem)
    config, model = m.group(1) + "b", MODELS[m.group(2)]
    m_p = 2 if config == "1b" else 4
    for c in "12":
        lo, up = siso_bounds(f"K{c}{m.group(2)}", config, model, m_p)
        assert lo <= up * (1 + 1e-6)
        assert float(data["mu_upper"]) <= lo * (1 + 1e-3), f"K{c}{m.group(2)} has mu >= {lo:.4f}"
    # the recorded start: iteration 0 is one of those designs, and the design is not worse than it
    it0 = data["dk_iterations"][0]
    if "start" in it0:
        assert it0["start"] in (f"K1{m.group(2)}", f"K2{m.group(2)}", "hinf_unscaled")
        assert float(data["mu_upper"]) <= float(it0["mu_upper"]) * (1 + 1e-3)


def _hankel_values(K):
    """Hankel singular values of a stable K, square-root method: real Schur basis, Gramians by scipy's
    Lyapunov solver (Bartels–Stewart, not slycot), σ = svd(W_o^{1/2} W_c^{1/2}) (the product of the
    factors keeps the small values that eig(W_c W_o) loses when σ_1/σ_n ~ 1e8)."""
    from scipy.linalg import schur, solve_continuous_lyapunov
    A, B, C = (np.asarray(X, float) for X in (K.A, K.B, K.C))
    T, Z = schur(A, output="real")
    A, B, C = T, Z.T @ B, C @ Z

    def sqrt_psd(W):
        lam, V = np.linalg.eigh(0.5 * (W + W.T))
        return (V * np.sqrt(np.maximum(lam, 0.0))) @ V.T
    Wc = solve_continuous_lyapunov(A, -B @ B.T)
    Wo = solve_continuous_lyapunov(A.T, -C.T @ C)
    return np.linalg.svd(sqrt_psd(Wo) @ sqrt_psd(Wc), compute_uv=False)


def _norm_below(E, gamma):
    """‖E‖∞ < γ for a stable E with D = 0: the Hamiltonian [[A, BBᵀ/γ²], [−CᵀC, −Aᵀ]] has no
    eigenvalue on the imaginary axis (bounded-real lemma; no slycot)."""
    A, B, C = (np.asarray(X, float) for X in (E.A, E.B, E.C))
    H = np.block([[A, B @ B.T / gamma ** 2], [-C.T @ C, -A.T]])
    lam = np.linalg.eigvals(H)
    return bool(np.min(np.abs(lam.real) / np.maximum(np.abs(lam), 1.0)) > 1e-9)


RED_FILES = [p for p in FILES if p.stem.endswith("red")]


@pytest.mark.parametrize("path", RED_FILES, ids=[p.stem for p in RED_FILES])
def test_reduced_design_stable_and_within_glovers_bound(path):
    """The reduced controller K_r (the file) against its full-order design (K<ibj>.json): the loop
    F_l(P, K_r) is stable; the Hankel singular values of K, recomputed from its Gramians (scipy
    Lyapunov solves, not slycot; 5 % to cover their accuracy at σ_n/σ_1 ~ 1e-8), give Glover's bound
    2 Σ_{i>r} σ_i, and ‖K − K_r‖∞ is below it (Hamiltonian test at the bound) and not below σ_{r+1}
    (a grid value of the error)."""
    cl, _, data = closed_loop(path)
    assert np.max(np.linalg.eigvals(cl.A).real) < 0
    full = json.loads(path.with_name(path.stem[:-3] + ".json").read_text())
    K = control.ss(*(np.asarray(full["continuous"][k], float) for k in "ABCD"))
    Kr = control.ss(*(np.asarray(data["continuous"][k], float) for k in "ABCD"))
    assert np.max(np.linalg.eigvals(K.A).real) < 0
    hsv = _hankel_values(K)
    r = Kr.nstates
    assert r == int(data["order"]) < K.nstates
    # agreement with the file (ab09ad) to the accuracy of the Lyapunov solves: σ_1 ~ 3e7 here
    np.testing.assert_allclose(hsv, np.asarray(data["reduction"]["hankel_singular_values"]),
                               rtol=0.05, atol=1e-9 * hsv[0])
    bound = 2 * hsv[r:].sum() * 1.05 + 1e-9 * hsv[0]
    E = K - Kr
    np.testing.assert_allclose(np.asarray(E.D, float), 0.0, atol=1e-9 * max(1.0, np.abs(K.D).max()))
    E = control.ss(E.A, E.B, E.C, np.zeros_like(np.asarray(E.D, float)))
    assert _norm_below(E, bound)
    w = np.logspace(-3, 5, 4000)
    err = np.linalg.svd(freqresp(E, w), compute_uv=False)[:, 0].max()
    assert hsv[r] * 0.95 <= err <= bound
