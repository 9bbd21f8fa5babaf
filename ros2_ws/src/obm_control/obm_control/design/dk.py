"""μ-synthesis by D–K iteration for configurations 1b and 2b (spec §7.4–§7.5, [4.81]–[4.89]).

Generalized plants Paug1b / Paug2b (:mod:`.plants`) with inputs [w (4), w_p, u (2)] and outputs
[z (4), z_p (4), y (2)]; the structure of [4.81]–[4.83] is Δ = blockdiag(δ1 I2, δ2 I2, Δ_P)
(:func:`.mu.structure_1b`, :func:`.mu.structure_2b`).

One iteration (docs/mu.md):

1. μ analysis of F_l(P, K): upper bound on the [4.88] grid plus points around every lightly
   damped pole of the weights and of the closed loop (spec §7.5 note), peak refined locally.
   The optimal scalings at each ω are D_i(ω) = T_i(ω)* T_i(ω) with T_i upper triangular, positive
   diagonal (:mod:`.mu`), the performance block normalised to d = 1 [4.86]–[4.87].
2. Fit: the diagonal entries |t_11|, |t_22| by stable minimum-phase rational functions with real
   poles and zeros (log-magnitude least squares, weighted by μ(ω)²; the lowest order up to
   ``max_order`` whose weighted rms error is below ``fit_tol_db``); the off-diagonal t_12, with the
   phase of the fitted t_11 applied, by a stable real-pole expansion (linear least squares).
   T_i(s) = [[t_11, t_12], [0, t_22]] is then stable with a stable inverse, and
   D_i(jω) = T_i(jω)* T_i(jω) reproduces the optimal scaling up to the stated fit error.
3. Absorb: P_s = blockdiag(T_l(s), I) · P · blockdiag(T_r(s)⁻¹, I).
4. H∞ synthesis on P_s (slycot ``sb10ad`` job 4 at fixed γ inside our own bisection; a γ is
   accepted only if the closed loop is stable and its exact norm (``ab13dd``) is ≤ γ).

Iteration 0 is the best of the γ-iteration designs K1j, K2j (diag(K, K)); iterate until the peak μ
upper bound decreases by less than 0.5 % (cap 20), keep the best controller (never worse than the
start); each synthesised controller's modes faster than π/Ts are residualised (as in
:mod:`.synthesis`) before it is analysed, so the analysed controller is the kept one; FOH
discretisation at Ts.
The stored controller is error feedback ū = K e, e = r − q (2×2 MIMO), K = −K_h.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import control
import numpy as np
import slycot
from scipy.optimize import least_squares

from . import mu as MU
from . import plants, weights as W
from .inertia import vertex_matrices
from .blas import one_thread
from .lft import lft_lower_ss
from .synthesis import DEFAULT_TS, MODELS, discretise, hinf_norm, remove_fast_modes, sort_roots, ss_balance
from obm_msgs_py.errors import RunFailed

#: μ-synthesis controller names: K1b1…K1b3 (Paug1b), K2b1…K2b3 (Paug2b)
MU_NAMES = tuple(f"K{c}b{j}" for c in ("1", "2") for j in MODELS)
#: reduced orders: twice the order of the matching SISO design (spec §7.5)
REDUCED_ORDER = {"K1b1": 12, "K1b2": 16, "K1b3": 16, "K2b1": 14, "K2b2": 18, "K2b3": 18}
NMEAS = NCON = 2


class DesignError(RunFailed, RuntimeError):
    """A design that cannot be completed (infeasible γ, unstable fit, destabilising reduction)."""


def parse_mu_name(name: str) -> tuple[str, str]:
    """'K1b2' → ('1b', 'double')."""
    if name not in MU_NAMES:
        raise ValueError(f"controller name {name!r} is not one of {', '.join(MU_NAMES)}")
    return name[1:3], MODELS[name[3]]


def generalized_plant(config: str, model: str, params=None, F=plants.F_DEFAULT):
    """(Paug1b or Paug2b, structure) for the oscillation ``model`` (ΔI1, ΔI2 at width 10 mm)."""
    from obm_plant.params import load_rig_params
    dI1, dI2 = vertex_matrices(params or load_rig_params())
    if config == "1b":
        return plants.paug1b(model, dI1, dI2, F), MU.structure_1b()
    if config == "2b":
        return plants.paug2b(model, dI1, dI2, F), MU.structure_2b()
    raise ValueError(f"configuration {config!r}: allowed 1b, 2b")


# --------------------------------------------------------------------------------------------
# H∞ synthesis with a verified γ
# --------------------------------------------------------------------------------------------

def _sb10ad(P, gamma):
    """Central controller at fixed γ (sb10ad job 4) with one extra zero exogenous input
    (avoids slycot 0.7.1's spurious D11 rejection on these plants); u = K_h y."""
    A, B, C, D = (np.asarray(X, float) for X in (P.A, P.B, P.C, P.D))
    nw = B.shape[1] - NCON
    B = np.hstack([B[:, :nw], np.zeros((A.shape[0], 1)), B[:, nw:]])
    D = np.hstack([D[:, :nw], np.zeros((D.shape[0], 1)), D[:, nw:]])
    out = slycot.sb10ad(A.shape[0], B.shape[1], C.shape[0], NCON, NMEAS, gamma, A, B, C, D, job=4)
    return control.ss(out[1], out[2], out[3], out[4])


def _verified(P, gamma):
    """K_h at γ if the loop is stable and ‖F_l(P, K_h)‖∞ ≤ γ (exact), else None."""
    try:
        Kh = _sb10ad(P, gamma)
    except Exception:                               # slycot: no admissible controller at this γ
        return None
    cl = lft_lower_ss(P, Kh, NMEAS, NCON)
    if cl.nstates and np.max(np.linalg.eigvals(cl.A).real) >= 0.0:
        return None
    g = hinf_norm(cl)[0]
    if not np.isfinite(g) or g > gamma * (1 + 1e-6):
        return None
    return Kh, g


def hinf_synthesis(P, gamma_hi: float = 1e4, margin: float = 0.05, rtol: float = 1e-2, guess: float | None = None):
    """Smallest verified γ (log bisection on [γ_lo, γ_hi]) and the controller at (1 + margin)·γ.

    The plant's realisation is balanced first (:func:`.synthesis.ss_balance`, a diagonal similarity
    by powers of two: same transfer function, same controller input/output).  Without it sb10ad's
    Riccati solutions on the scaled plants (scalings spanning five decades, the ws quasi-integrator
    at −1e-5) are wrong by orders of magnitude: "admissible" controllers whose exact closed-loop norm
    is 20–160× the γ asked for, or "no stabilising controller" at γ above one that worked
    (docs/mu.md).  Every γ is still verified (stability + ab13dd).

    ``guess``: a norm known to be attainable on ``P`` (the fit check of the previous controller) to
    bracket the bisection; the result does not depend on it beyond the bisection tolerance.

    Returns (K_h, achieved norm, γ_min).  Raises :class:`DesignError` if no γ ≤ γ_hi is feasible.
    """
    P = ss_balance(P)
    hi = _verified(P, gamma_hi)
    if hi is None:
        raise DesignError(f"H-infinity synthesis infeasible for gamma <= {gamma_hi:g}")
    cand = _verified(P, hi[1] * 1.0001)             # the achieved norm is (nearly) feasible itself
    if cand is not None:
        hi, gamma_hi = cand, hi[1] * 1.0001
    lo = gamma_hi / 10
    if guess is not None and guess < gamma_hi:
        # bracket around a known attainable norm (the previous controller on this plant): a feasible
        # γ there moves the top down; the bottom 0.6·guess is checked, and lowered while feasible
        r = _verified(P, guess * 1.0001)
        if r is not None:
            hi, gamma_hi = r, guess * 1.0001
        lo = 0.6 * min(guess, gamma_hi)
        while lo > gamma_hi / 10:
            r = _verified(P, lo)
            if r is None:
                break
            hi, gamma_hi, lo = r, lo, 0.6 * lo
    while gamma_hi - lo > rtol * gamma_hi:
        mid = np.sqrt(lo * gamma_hi)
        r = _verified(P, mid)
        if r is None:
            lo = mid
        else:
            hi, gamma_hi = r, mid
    g_min = gamma_hi
    fin = _verified(P, (1 + margin) * g_min)
    if fin is None:
        fin = hi
    return fin[0], fin[1], g_min


# --------------------------------------------------------------------------------------------
# Scaling fits
# --------------------------------------------------------------------------------------------

def _mag_model(x, w, n):
    """log|t(jω)| for t = k Π(s + z_i)/(s + p_i), x = [log k, log z (n), log p (n)]."""
    lk, lz, lp = x[0], x[1:1 + n], x[1 + n:]
    w2 = (w ** 2)[:, None]
    return lk + 0.5 * np.sum(np.log(w2 + np.exp(2 * lz)[None]), 1) - 0.5 * np.sum(np.log(w2 + np.exp(2 * lp)[None]), 1)


def _mag_jac(x, w, n):
    w2 = (w ** 2)[:, None]
    z2, p2 = np.exp(2 * x[1:1 + n])[None], np.exp(2 * x[1 + n:])[None]
    return np.hstack([np.ones((w.size, 1)), z2 / (w2 + z2), -p2 / (w2 + p2)])


def fit_minphase(w, mag, weight, order: int):
    """Stable minimum-phase t(s) of ``order`` (real poles and zeros) fitting |t(jω)| = mag.

    Returns (control.StateSpace, weighted rms error [dB], max error [dB]).
    """
    w, lm = np.asarray(w, float), np.log(np.asarray(mag, float))
    sw = np.sqrt(np.asarray(weight, float))
    if order == 0:
        lk = float(np.sum(sw ** 2 * lm) / np.sum(sw ** 2))
        t = control.ss([], [], [], [[np.exp(lk)]])
        err = 20 / np.log(10) * (lk - lm)
    else:
        ws = np.geomspace(0.1, 1000.0, order + 2)[1:-1]
        best = None
        for shift in (0.5, 2.0):
            x0 = np.concatenate([[np.median(lm)], np.log(ws * shift), np.log(ws / shift)])
            r = least_squares(lambda x: sw * (_mag_model(x, w, order) - lm), x0, method="trf",
                              jac=lambda x: sw[:, None] * _mag_jac(x, w, order),
                              bounds=(np.concatenate([[-50], np.full(2 * order, np.log(1e-2))]),
                                      np.concatenate([[50], np.full(2 * order, np.log(3e3))])))
            if best is None or r.cost < best.cost:
                best = r
        x = best.x
        z, p = -np.exp(x[1:1 + order]), -np.exp(x[1 + order:])
        t = control.ss(control.zpk(z, p, np.exp(x[0])))
        err = 20 / np.log(10) * (_mag_model(x, w, order) - lm)
    rms = float(np.sqrt(np.sum(sw ** 2 * err ** 2) / np.sum(sw ** 2)))
    return t, rms, float(np.max(np.abs(err)))


def fit_stable(w, data, weight, poles):
    """Stable t(s) = c0 + Σ c_k /(s + π_k) (real c) fitting complex ``data`` (linear least squares)."""
    w, data = np.asarray(w, float), np.asarray(data, complex)
    sw = np.sqrt(np.asarray(weight, float))
    basis = np.column_stack([np.ones_like(w, complex)] + [1.0 / (1j * w + pk) for pk in poles])
    Ab = np.vstack([(sw[:, None] * basis).real, (sw[:, None] * basis).imag])
    bb = np.concatenate([(sw * data).real, (sw * data).imag])
    c, *_ = np.linalg.lstsq(Ab, bb, rcond=None)
    n = len(poles)
    t = control.ss(-np.diag(poles), c[1:].reshape(n, 1), np.ones((1, n)), [[c[0]]]) if n else \
        control.ss([], [], [], [[c[0]]])
    fit = basis @ c
    rel = float(np.sqrt(np.sum(sw ** 2 * np.abs(fit - data) ** 2) / max(np.sum(sw ** 2 * np.abs(data) ** 2), 1e-300)))
    return t, rel


def _row(t11, t12, t22):
    """State space of T = [[t11, t12], [0, t22]] (2 inputs, 2 outputs)."""
    top = control.append(t11, t12)                              # 2 in, 2 out (diag)
    Tt = control.ss(top.A, top.B, np.asarray(top.C).sum(0, keepdims=True), np.asarray(top.D).sum(0, keepdims=True))
    bot = control.ss(t22.A, np.hstack([np.zeros((t22.nstates, 1)), np.asarray(t22.B)]) if t22.nstates else
                     np.zeros((0, 2)), t22.C, np.hstack([[[0.0]], np.asarray(t22.D)]))
    T = control.append(Tt, bot)                                 # 4 in, 2 out
    A, B, C, D = T.A, np.asarray(T.B), T.C, np.asarray(T.D)
    # inputs of Tt: [u1, u2] (t11 on u1, t12 on u2); of bot: [u1, u2]
    Bm = B[:, :2] + B[:, 2:]
    Dm = D[:, :2] + D[:, 2:]
    return control.ss(A, Bm, C, Dm)


def ss_inverse(T):
    """Inverse of a biproper square state-space system (A − B D⁻¹ C, B D⁻¹, −D⁻¹ C, D⁻¹)."""
    A, B, C, D = (np.asarray(X, float) for X in (T.A, T.B, T.C, T.D))
    Di = np.linalg.inv(D)
    if A.shape[0] == 0:
        return control.ss([], [], [], Di)
    return control.ss(A - B @ Di @ C, B @ Di, -Di @ C, Di)


@dataclass
class ScalingFit:
    """Fitted dynamic scalings of one D–K iteration."""

    Tl: control.StateSpace
    Tr_inv: control.StateSpace
    orders: list
    err_db: list
    offdiag_rel_err: list

    def as_dict(self):
        return {"orders_diag": self.orders, "fit_rms_db": self.err_db, "offdiag_rel_err": self.offdiag_rel_err,
                "states_left": int(self.Tl.nstates), "states_right": int(self.Tr_inv.nstates)}


def fit_scalings(w, theta, structure, ub, max_order: int = 3, fit_tol_db: float = 0.5,
                 offdiag: bool = True) -> ScalingFit:
    """Fit T_i(s) for every repeated-scalar block of the structure (full blocks: d = 1 only).

    ``offdiag=False`` fits only the diagonal of T_i (t_12 = 0)."""
    w = np.asarray(w, float)
    sc = MU._Scaling(structure)
    bl = sc.blocks(theta)
    weight = (ub / ub.max()) ** 2 + 1e-2
    # hold the end values flat outside the grid, so that the fitted scalings do not wander off
    # beyond it (the H∞ synthesis sees all frequencies; the D11 path dominates at ω → ∞)
    lo_w, hi_w = w[0] * np.array([1e-3, 1e-2, 1e-1]), w[-1] * np.array([10.0, 100.0, 1000.0])
    w_ext = np.concatenate([lo_w, w, hi_w])
    idx = np.concatenate([np.zeros(3, int), np.arange(w.size), np.full(3, w.size - 1)])
    weight_ext = np.concatenate([np.ones(3), weight, np.ones(3)])
    Ts_, orders, errs, offs = [], [], [], []
    for (kind, T), b in zip(bl, structure):
        if kind != "s":
            continue
        if b[1] != 2:
            raise DesignError("dynamic scaling fits are implemented for 2×2 repeated-scalar blocks")
        diag = []
        for k in (0, 1):
            mag = np.abs(T[idx, k, k])
            for n in range(max_order + 1):
                fit = fit_minphase(w_ext, mag, weight_ext, n)
                if fit[1] <= fit_tol_db:
                    break
            diag.append(fit)
            orders.append(n)
            errs.append(fit[1])
        t11 = diag[0][0]
        ph = np.exp(1j * np.angle(np.asarray(t11(1j * w_ext)).reshape(-1)))
        target = ph * T[idx, 0, 1]
        if not offdiag or np.max(np.abs(target)) < 1e-6 * np.max(np.abs(T[:, 0, 0])):
            t12, rel = control.ss([], [], [], [[0.0]]), 0.0
        else:
            poles = np.geomspace(0.1, 1000.0, 5)
            t12, rel = fit_stable(w_ext, target, weight_ext, poles)
        offs.append(rel)
        Ts_.append(_row(t11, t12, diag[1][0]))
    Tinv = [ss_inverse(T) for T in Ts_]
    for T in Tinv:
        if T.nstates and np.max(np.linalg.eigvals(T.A).real) >= 0:
            raise DesignError("scaling fit has a non-minimum-phase factor (unstable inverse)")
    rows, cols = MU._sizes(structure)
    nf_l = sum(r for r, b in zip(rows, structure) if b[0] == "f")
    nf_r = sum(c for c, b in zip(cols, structure) if b[0] == "f")
    Tl = control.append(*Ts_, control.ss([], [], [], np.eye(nf_l)))
    Tri = control.append(*Tinv, control.ss([], [], [], np.eye(nf_r)))
    return ScalingFit(Tl, Tri, orders, errs, offs)


def checked_fit(P, Kh, res, structure, max_order: int = 3, fit_tol_db: float = 0.5):
    """Candidate fits (orders ``max_order`` − 1 and ``max_order``, with and without t_12); keep the
    one whose scaled loop T_l F_l(P, K) T_r⁻¹ (current K) has the smallest peak on the grid.

    Returns (fit, that norm).  The norm is ≥ the peak μ upper bound; their ratio is the fit quality."""
    cl = closed_loop(P, Kh)
    best = None
    for order in sorted({max(max_order - 1, 0), max_order}):
        for off in (True, False):
            try:
                f = fit_scalings(res["w"], res["theta"], structure, res["upper"], order, fit_tol_db, off)
            except DesignError:
                continue
            # candidates ranked on the grid (cheap); the exact norm is computed for the winner
            g = float(np.max(np.linalg.svd(MU.freqresp(f.Tl * cl * f.Tr_inv, res["w"]), compute_uv=False)[:, 0]))
            if best is None or g < best[1]:
                best = (f, g)
    if best is None:
        raise DesignError("no stable minimum-phase scaling fit")
    return best[0], hinf_norm(best[0].Tl * cl * best[0].Tr_inv)[0]


def absorb(P, fit: ScalingFit):
    """P_s = blockdiag(T_l, I_ny) · P · blockdiag(T_r⁻¹, I_nu)."""
    Iy = control.ss([], [], [], np.eye(NMEAS))
    Iu = control.ss([], [], [], np.eye(NCON))
    return control.append(fit.Tl, Iy) * P * control.append(fit.Tr_inv, Iu)


# --------------------------------------------------------------------------------------------
# μ analysis of a loop
# --------------------------------------------------------------------------------------------

def analysis_grid(P, extra_poles=()) -> np.ndarray:
    """[4.88] grid refined around lightly damped poles of P (the weights) and ``extra_poles``."""
    poles = np.concatenate([np.linalg.eigvals(P.A), np.asarray(extra_poles, complex)])
    pts = MU.resonance_points(poles)
    pts = pts[(pts > MU.GRID[0]) & (pts < MU.GRID[1])]
    return MU.default_grid(pts)


def closed_loop(P, Kh):
    cl = lft_lower_ss(P, Kh, NMEAS, NCON)
    if cl.nstates and np.max(np.linalg.eigvals(cl.A).real) >= 0:
        raise DesignError("closed loop is unstable")
    return cl


#: surrogate schedule inside the iteration (fast) and for reported values (within ~0.2 % of the LMI)
FAST_P, FINAL_P = (8, 64), (8, 64, 256)


def loop_mu(P, Kh, structure, lower: bool = False, p_schedule=FINAL_P, warm: dict | None = None) -> dict:
    """μ bracket of F_l(P, K_h) on the refined grid (see :func:`.mu.mu_curve`).

    ``warm``: a previous result (its ``w``, ``theta``); its scalings, interpolated in log ω, start the
    optimiser (the bound is σ̄ at the scaling found, whatever the start)."""
    cl = closed_loop(P, Kh)
    w = analysis_grid(P, np.linalg.eigvals(cl.A) if cl.nstates else ())
    theta0 = None
    if warm is not None:
        lw = np.log(np.asarray(warm["w"], float))
        th = np.asarray(warm["theta"], float)
        theta0 = np.column_stack([np.interp(np.log(w), lw, th[:, k]) for k in range(th.shape[1])])
    return MU.mu_curve(cl, structure, w, theta0=theta0, lower=lower, p_schedule=p_schedule)


# --------------------------------------------------------------------------------------------
# D–K iteration
# --------------------------------------------------------------------------------------------

@dataclass
class MuDesign:
    """A D–K design K_ibj (2×2 error-feedback controller ū = K e)."""

    name: str
    config: str
    model: str
    F: tuple
    Ts: float
    K: control.StateSpace
    Kd: control.StateSpace
    iterations: list
    best_iteration: int
    mu_upper: float
    mu_lower: float
    w_peak: float
    hinf_scaled: float
    order_full: int
    removed_poles: np.ndarray
    wall_s: float
    discretisation: str = "foh"
    parameters: dict = field(default_factory=dict)
    mu_curve: dict = field(default_factory=dict)
    hsv: list = field(default_factory=list)
    reduction: dict = field(default_factory=dict)

    @property
    def order(self) -> int:
        return int(self.K.nstates)

    @property
    def mu_iterations(self) -> list:
        return [it["mu_upper"] for it in self.iterations]

    def poles(self):
        return sort_roots(np.linalg.eigvals(self.K.A))


def _log(msg, stream):
    if stream is not None:
        print(msg, file=stream, flush=True)


#: convergence of the D–K iteration: stop when the peak μ upper bound decreases by less than this
DEFAULT_RTOL = 5e-3
#: iteration cap
DEFAULT_MAX_ITER = 20
#: starting controllers: the unscaled H∞ design and the γ-iteration designs K1j, K2j as diag(K, K)
START_CHOICES = ("auto", "siso", "hinf", "all")


def peak_lower(P, Kh, structure, res) -> float:
    """Power-iteration lower bound of μ at the peak of the upper bound (and its two neighbours)."""
    k = int(np.argmax(res["upper"]))
    idx = sorted({max(k - 1, 0), k, min(k + 1, res["w"].size - 1)})
    M = MU.freqresp(closed_loop(P, Kh), res["w"][idx])
    return float(np.max(MU.mu_lower(M, structure, starts=MU.scaled_starts(M, res["theta"][idx], structure))))


def start_candidates(name: str, config: str, model: str, P, F, margin: float, start: str) -> dict:
    """{label: K_h} starting controllers of the iteration (``start``: see :data:`START_CHOICES`).

    ``hinf``: H∞ synthesis on the unscaled plant (D = I, the textbook K_0); ``siso``: the γ-iteration
    designs K1j and K2j of the same oscillation model [4.84]–[4.89] as diag(K, K) (u = K_h y, K_h = −K);
    ``auto`` = ``siso`` (the unscaled H∞ design starts at μ 11–93 on these plants, the SISO designs at
    0.54–1.07: measured, docs/mu.md); ``all`` = both."""
    out = {}
    if start in ("hinf", "all"):
        Kh, _, _ = hinf_synthesis(P, margin=margin)
        out["hinf_unscaled"] = Kh
    if start in ("auto", "siso", "all"):
        from .synthesis import design_siso
        j = name[3]
        for c in ("1", "2"):
            try:
                K = design_siso(f"K{c}{j}", F=F).K
            except Exception as exc:                       # a failing SISO design is not a start
                _log(f"{name}: start K{c}{j} unavailable ({exc})", sys.stderr)
                continue
            out[f"K{c}{j}"] = -control.append(K, K)
    return out


def _select_for_reduction(name, P, structure, iterates, best, reduced_order, progress):
    """(iterate, record): the kept iterate, looking at the μ of its balanced truncation too."""
    from .reduction import balanced_truncation
    order = REDUCED_ORDER[name] if reduced_order is None else int(reduced_order)
    if order <= 0:
        return best, None

    def red_mu(itr):
        Kh = itr[1]
        if Kh.nstates <= order:
            return itr[2]
        try:
            Kr = balanced_truncation(-Kh, order).Kr
            return float(loop_mu(P, -Kr, structure, p_schedule=FAST_P, warm=itr[3])["peak_upper"])
        except Exception:                             # destabilising truncation, ab09ad failure
            return float("inf")
    scores = {best[0]: red_mu(best)}
    if scores[best[0]] > 1.01 * best[2]:
        for itr in sorted(iterates, key=lambda x: x[2]):
            if itr[0] in scores or itr[2] > 1.05 * best[2] or itr[2] > iterates[0][2]:
                continue                              # never worse than the start (iteration 0)
            scores[itr[0]] = red_mu(itr)
    by_it = {itr[0]: itr for itr in iterates}
    pick = min(scores, key=lambda k: (max(by_it[k][2], scores[k]), by_it[k][2]))
    if pick != best[0]:
        _log(f"{name}: iteration {pick} kept (mu {by_it[pick][2]:.4f}, reduced {scores[pick]:.4f}) instead of "
             f"{best[0]} (mu {best[2]:.4f}, reduced {scores[best[0]]:.4f})", progress)
    return by_it[pick], {"reduced_order": order, "reduced_mu_upper_by_iteration": {str(k): v for k, v in scores.items()},
                         "kept_iteration": int(pick), "best_full_iteration": int(best[0])}


@one_thread
def dk_iteration(name: str, max_iter: int = DEFAULT_MAX_ITER, max_order: int = 3, fit_tol_db: float = 0.5,
                 margin: float = 0.05, Ts: float = DEFAULT_TS, F=plants.F_DEFAULT, params=None,
                 progress=sys.stderr, rtol: float = DEFAULT_RTOL, start: str = "auto",
                 reduced_order: int | None = None) -> MuDesign:
    """D–K iteration for ``name`` ∈ K1b1…K2b3 (see module docstring).

    Iteration 0 is the starting controller (the best of the ``start`` candidates by peak μ); each
    further iteration fits the scalings of the previous loop, absorbs them and synthesises.  The
    iteration stops when the peak μ upper bound decreases by less than ``rtol`` (relative) from the
    previous iteration, or after ``max_iter`` iterations; the best controller is kept, so the design
    is never worse than its start on its own structure.

    Parameters
    ----------
    max_iter : int
        Maximum number of D–K iterations, the start included (each: synthesis, μ analysis, fit).
    max_order : int
        Maximum order of each fitted diagonal scaling entry.
    fit_tol_db : float
        Accept the lowest fit order whose μ-weighted rms log-magnitude error is below this.
    margin : float
        Suboptimality of the controller of each iteration, γ = (1 + margin) γ_min.
    rtol : float
        Convergence: relative decrease of the peak μ upper bound below which the iteration stops.
    start : str
        'auto' / 'siso' (best of K1j, K2j as diag(K, K)), 'hinf' (H∞ on the unscaled plant) or 'all'.
    reduced_order : int, optional
        Order of the reduced design (default :data:`REDUCED_ORDER`); 0 = do not look at it.  If the
        balanced truncation of the best iterate is > 1 % worse than it, the iterates within 5 % of
        the best (and not above the start's μ) are compared by max(μ full, μ reduced) and the best of
        those is kept (the flown controllers are the reduced ones).
    progress : file or None
        Where the per-iteration progress line goes.
    """
    if start not in START_CHOICES:
        raise ValueError(f"start {start!r}: allowed {', '.join(START_CHOICES)}")
    t0, c0 = time.perf_counter(), time.process_time()
    config, model = parse_mu_name(name)
    P, structure = generalized_plant(config, model, params, F)
    cands = start_candidates(name, config, model, P, F, margin, start)
    if not cands:
        raise DesignError(f"{name}: no starting controller")
    start_mu = {}
    best_start = None
    for label, Kh in cands.items():
        try:
            r = loop_mu(P, Kh, structure, p_schedule=FAST_P)
        except DesignError:
            continue
        start_mu[label] = float(r["peak_upper"])
        if best_start is None or r["peak_upper"] < best_start[2]["peak_upper"]:
            best_start = (label, Kh, r)
    if best_start is None:
        raise DesignError(f"{name}: no stabilising starting controller")
    label0, Kh, res = best_start
    cl0 = closed_loop(P, Kh)
    g0 = hinf_norm(cl0)[0]
    iters = [{"iteration": 0, "start": label0, "mu_upper": res["peak_upper"],
              "mu_lower": peak_lower(P, Kh, structure, res), "w_peak": res["w_peak"],
              "hinf_scaled": g0, "gamma": g0, "gamma_min": None, "order_K": int(Kh.nstates), "fit": None,
              "n_grid": int(res["w"].size), "wall_s": time.perf_counter() - t0}]
    _log(f"{name} it 0: start {label0} (candidates " + ", ".join(f"{k} {v:.4f}" for k, v in start_mu.items())
         + f"), mu_peak = {res['peak_upper']:.4f} at {res['w_peak']:.3f} rad/s, order K {Kh.nstates}", progress)
    best = (0, Kh, res["peak_upper"], res, g0, np.array([], complex))
    iterates = [best]
    prev = res["peak_upper"]
    stop = "max_iter"
    for it in range(1, max_iter):
        ti = time.perf_counter()
        try:
            fit, g_fit = checked_fit(P, Kh, res, structure, max_order, fit_tol_db)
        except DesignError as exc:
            _log(f"{name} it {it}: {exc}; stopping", progress)
            stop = f"fit failed: {exc}"
            break
        iters[-1]["fit_check_hinf"] = g_fit
        Ps = absorb(P, fit)
        try:
            Kh_full, g_ach, g_min = hinf_synthesis(Ps, margin=margin, guess=g_fit)
            # the controller that would be flown: modes faster than π/Ts residualised (DC gain kept);
            # the iteration analyses and fits this one, so the kept design is what was analysed
            Kh, removed = remove_fast_modes(Kh_full, np.pi / Ts)
            res = loop_mu(P, Kh, structure, p_schedule=FAST_P, warm=res)
        except DesignError as exc:
            _log(f"{name} it {it}: synthesis failed ({exc}); keeping iteration {best[0]}", progress)
            stop = f"synthesis failed: {exc}"
            break
        rec = {"iteration": it, "mu_upper": res["peak_upper"], "mu_lower": peak_lower(P, Kh, structure, res),
               "w_peak": res["w_peak"], "hinf_scaled": g_ach, "gamma": (1 + margin) * g_min, "gamma_min": g_min,
               "order_K": int(Kh.nstates), "order_K_synthesis": int(Kh_full.nstates),
               "n_removed_fast": int(len(removed)), "fit": fit.as_dict(), "n_grid": int(res["w"].size),
               "wall_s": time.perf_counter() - ti}
        # "fit" = the scalings absorbed for this iteration's synthesis (fitted to the previous loop)
        iters.append(rec)
        _log(f"{name} it {it}: mu in [{rec['mu_lower']:.4f}, {res['peak_upper']:.4f}] at {res['w_peak']:.3f} rad/s, "
             f"||D F_l(P,K) D^-1||_inf = {g_ach:.4f}, order K {Kh.nstates}, fit orders {fit.orders}"
             f"  [{rec['wall_s']:.1f} s]", progress)
        iterates.append((it, Kh, res["peak_upper"], res, g_ach, removed))
        if res["peak_upper"] < best[2]:
            best = iterates[-1]
        if res["peak_upper"] > prev * (1 - rtol):
            stop = "converged"
            break
        prev = res["peak_upper"]
    best, selection = _select_for_reduction(name, P, structure, iterates, best, reduced_order, progress)
    it_b, Kh, mu_b, res_b, g_b, removed_b = best
    Kh_r, removed = remove_fast_modes(Kh, np.pi / Ts)      # no-op: done in the iteration
    removed = np.concatenate([removed_b, removed])
    res_b = loop_mu(P, Kh_r, structure, warm=res_b)
    Mb = MU.freqresp(closed_loop(P, Kh_r), res_b["w"])
    lb = MU.mu_lower(Mb, structure, starts=MU.scaled_starts(Mb, res_b["theta"], structure))
    K = -Kh_r
    d = MuDesign(name=name, config=config, model=model, F=tuple(map(float, F)), Ts=Ts, K=K,
                 Kd=discretise(K, Ts, "foh"), iterations=iters, best_iteration=it_b,
                 mu_upper=float(res_b["peak_upper"]), mu_lower=float(np.max(lb)), w_peak=float(res_b["w_peak"]),
                 hinf_scaled=float(g_b), order_full=int(Kh_r.nstates), removed_poles=removed,
                 wall_s=time.perf_counter() - t0,
                 parameters={"max_iter": max_iter, "max_order": max_order, "fit_tol_db": fit_tol_db,
                             "margin": margin, "rtol": rtol, "start": start, "start_chosen": label0,
                             "start_mu_upper": start_mu, "stop_reason": stop, "n_iterations": len(iters),
                             "selection": selection,
                             "design_cpu_s": time.process_time() - c0,
                             "load_average_1min": float(np.round(__import__("os").getloadavg()[0], 2))},
                 mu_curve={"w": res_b["w"].tolist(), "upper": res_b["upper"].tolist(), "lower": lb.tolist()})
    _log(f"{name}: best iteration {it_b} of {len(iters)} ({stop}), mu in [{d.mu_lower:.4f}, {d.mu_upper:.4f}], "
         f"order {d.order_full}, {d.wall_s:.1f} s", progress)
    return d


# --------------------------------------------------------------------------------------------
# Reduction and design files
# --------------------------------------------------------------------------------------------

@one_thread
def reduce_design(d: MuDesign, order: int | None = None, params=None) -> MuDesign:
    """Balanced truncation of a D–K design to ``order`` (default :data:`REDUCED_ORDER`).

    Raises :class:`DesignError` if the reduced loop F_l(P, K_r) is unstable.
    """
    from .reduction import balanced_truncation
    t0 = time.perf_counter()
    order = REDUCED_ORDER[d.name] if order is None else int(order)
    red = balanced_truncation(d.K, order)
    P, structure = generalized_plant(d.config, d.model, params, d.F)
    try:
        res = loop_mu(P, -red.Kr, structure)
    except DesignError:
        raise DesignError(f"{d.name}red: the order-{red.order} balanced truncation destabilises the loop") from None
    Mb = MU.freqresp(closed_loop(P, -red.Kr), res["w"])
    lb = MU.mu_lower(Mb, structure, starts=MU.scaled_starts(Mb, res["theta"], structure))
    return MuDesign(name=d.name + "red", config=d.config, model=d.model, F=d.F, Ts=d.Ts, K=red.Kr,
                    Kd=discretise(red.Kr, d.Ts, d.discretisation), iterations=d.iterations,
                    best_iteration=d.best_iteration, mu_upper=float(res["peak_upper"]), mu_lower=float(np.max(lb)),
                    w_peak=float(res["w_peak"]), hinf_scaled=d.hinf_scaled, order_full=d.order_full,
                    removed_poles=d.removed_poles, wall_s=time.perf_counter() - t0, parameters=d.parameters,
                    mu_curve={"w": res["w"].tolist(), "upper": res["upper"].tolist(), "lower": lb.tolist()},
                    hsv=red.hsv.tolist(), reduction=red.as_dict())


def discrete_loop_radius(Kd, F=plants.F_DEFAULT) -> float:
    """Spectral radius of the sampled loop: ZOH plant diag(P, P) [4.62] with the 2×2 discrete K."""
    Pd = control.c2d(control.append(plants.virtual_plant(F), plants.virtual_plant(F)), Kd.dt, method="zoh")
    cl = control.feedback(Pd * Kd, np.eye(2))
    return float(np.max(np.abs(np.linalg.eigvals(cl.A))))


def design_dict(d: MuDesign) -> dict:
    """Design-file dictionary (format of :mod:`.designfile`, with ``"mimo": true``)."""
    from .designfile import FORMAT, VERSION, _roots, _ss_dict
    wspec = W.WeightSpec(W.oscillation_frequencies(d.model))
    iters = [{k: v for k, v in it.items()} for it in d.iterations]
    return {
        "format": FORMAT, "version": VERSION, "name": d.name, "mimo": True,
        "kind": "mu_synthesis_dk" + ("_balanced_truncation" if d.reduction else ""),
        "configuration": d.config, "oscillation_model": d.model,
        "sign_convention": "u_bar = K e with e = r - q (error feedback), one 2x2 controller",
        "gamma": d.hinf_scaled,
        "mu_upper": d.mu_upper, "mu_lower": d.mu_lower, "w_peak_rad_s": d.w_peak,
        "mu_structure": "blockdiag(delta1 I2, delta2 I2, Delta_P) [4.81]-[4.83], scalars treated as complex",
        "mu_iterations": [it["mu_upper"] for it in d.iterations], "dk_iterations": iters,
        "best_iteration": d.best_iteration,
        "scaling_orders": [it["fit"]["orders_diag"] if it["fit"] else None for it in d.iterations],
        "order_full": d.order_full, "order": d.order,
        "reduction": d.reduction or None,
        "poles": _roots(d.poles()), "removed_poles": _roots(d.removed_poles),
        "F": list(d.F), "Ts": d.Ts, "discretisation": d.discretisation,
        "continuous": _ss_dict(d.K), "discrete": {**_ss_dict(d.Kd), "dt": float(d.Kd.dt)},
        "weights": wspec.as_dict(),
        "parameters": {**d.parameters, "design_wall_s": d.wall_s, "script": "scripts/design_controllers.py",
                       "synthesis": "slycot sb10ad job 4 inside a verified gamma bisection (ab13dd)"},
        "checks": {"discrete_controller_spectral_radius": float(np.max(np.abs(np.linalg.eigvals(d.Kd.A)))),
                   "discrete_loop_spectral_radius": discrete_loop_radius(d.Kd, d.F)},
        "mu_curve": d.mu_curve,
        "software": {"control": control.__version__, "slycot": slycot.__version__, "numpy": np.__version__},
    }


def write_mu_design(d: MuDesign, path) -> "Path":
    import json
    from pathlib import Path
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(design_dict(d), indent=1) + "\n")
    return path
