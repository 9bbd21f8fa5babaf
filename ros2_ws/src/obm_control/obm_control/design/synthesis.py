"""SISO H∞ synthesis by γ-iteration, fast-mode removal and discretisation (spec §7.5, [4.84]–[4.89]).

Method (docs/hinf.md):

1. γ_opt of ‖F_l(Paug, K)‖∞ by γ-iteration (bisection of slycot ``sb10ad``, job 1).
2. The *suboptimal central controller* at γ = (1 + margin)·γ_opt rounded up to four significant
   digits (``sb10ad`` job 4). Near γ_opt one controller pole runs off to −∞ (−1.6e8…−2.5e9 rad/s
   at γ_opt); a 10 % margin keeps it below the Nyquist frequency π/Ts (≈ −190…−270 rad/s). The
   rounding makes the γ the controller is computed at the same on every CPU and BLAS (the
   bisection's γ_opt differs in its tenth digit between them).
3. Any controller mode still faster than ``w_fast`` (default π/Ts) is residualised
   (singular perturbation: the low-frequency response, K(0) included, is kept).
4. The controller's realisation is balanced by a diagonal similarity of powers of two
   (:func:`ss_balance`, exact in floating point): the central controller's A has entries from
   1e-5 to 8e5, its balanced form spreads them over far fewer decades, so its frequency response
   and discretisation are computed from well-scaled numbers.
5. First-order-hold (triangle-hold) discretisation at Ts: poles map exactly (z = e^{λTs}, so
   the internal-model resonances stay at the base frequencies) and the frequency response
   matches the continuous one to −2 dB / 0.5° at π/(2Ts) (Tustin: −2.8 dB / 15°).

Sign convention: ``sb10ad`` closes u = K_h y with y = q − r; the stored controller is the
error-feedback K = −K_h (ū = K e, e = r − q), so that S = (1 + P K)⁻¹ (§7.6).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np
import slycot
from scipy.linalg import schur, solve_sylvester

from . import plants, weights as W
from .lft import lft_lower_ss

#: configuration label → generalized-plant builder [4.70], [4.72]
CONFIGS = {"1": plants.paug1, "2": plants.paug2}
#: controller index j → oscillation model (spec §7.5)
MODELS = {"1": "single", "2": "double", "3": "bretschneider"}
CONTROLLER_NAMES = tuple(f"K{c}{j}" for c in CONFIGS for j in MODELS)

DEFAULT_MARGIN = 0.10  # docs/hinf.md: keeps every controller pole below π/Ts
DEFAULT_TS = 0.01


@dataclass
class HinfDesign:
    """One SISO γ-iteration design K_ij, used as diag(K, K) [4.89].

    Attributes
    ----------
    name : str
        'K11' … 'K23'.
    config, model : str
        System configuration ('1' or '2') and oscillation model of ws.
    gamma_opt : float
        Optimal γ from the bisection (upper estimate within ``gtol``).
    gamma_bound : float
        γ used for the central controller, (1 + margin)·γ_opt rounded up to 4 significant digits.
    gamma : float
        Achieved closed-loop H∞ norm ‖F_l(Paug, K_h)‖∞ of the (reduced) controller (ab13dd).
    K : control.StateSpace
        Continuous error-feedback controller (ū = K e) after fast-mode removal.
    Kd : control.StateSpace
        Discrete controller (FOH by default, Ts).
    removed_poles : ndarray
        Residualised controller poles (empty if none).
    """

    name: str
    config: str
    model: str
    F: tuple
    margin: float
    Ts: float
    w_fast: float
    gamma_opt: float
    gamma_bound: float
    gamma: float
    gamma_full: float
    K: control.StateSpace
    Kd: control.StateSpace
    removed_poles: np.ndarray
    rcond: np.ndarray
    discretisation: str = "foh"
    gtol: float = 1e-6
    weights: dict = field(default_factory=dict)

    @property
    def order(self) -> int:
        return int(self.K.nstates)

    def poles(self) -> np.ndarray:
        return sort_roots(np.linalg.eigvals(self.K.A))

    def zeros(self) -> np.ndarray:
        return sort_roots(control.zeros(self.K))


def sort_roots(z) -> np.ndarray:
    """Roots sorted by real part then imaginary part (deterministic order for files)."""
    z = np.asarray(z, complex)
    return z[np.lexsort((z.imag, z.real))]


def parse_name(name: str) -> tuple[str, str]:
    """'K22' → ('2', 'double')."""
    if len(name) != 3 or name[0] != "K" or name[1] not in CONFIGS or name[2] not in MODELS:
        raise ValueError(f"controller name {name!r} is not one of {', '.join(CONTROLLER_NAMES)}")
    return name[1], MODELS[name[2]]


def hinf_norm(sys: control.StateSpace) -> tuple[float, float]:
    """H∞ norm (peak gain, peak frequency) of a stable continuous system by slycot ``ab13dd``."""
    A, B, C, D = (np.asarray(X, float) for X in (sys.A, sys.B, sys.C, sys.D))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    gpeak, fpeak = slycot.ab13dd("C", "I", "N", "D", n, m, p, A, np.eye(n), B, C, D)
    return float(gpeak), float(fpeak)


def gamma_iteration(P: control.StateSpace, nmeas: int = 1, ncon: int = 1,
                    gamma0: float = 1e3, gtol: float = 1e-6) -> float:
    """γ_opt by bisection on the admissibility of the Glover–Doyle controller (sb10ad job 1)."""
    A, B, C, D = (np.asarray(X, float) for X in (P.A, P.B, P.C, P.D))
    out = slycot.sb10ad(A.shape[0], B.shape[1], C.shape[0], ncon, nmeas, gamma0, A, B, C, D,
                        job=1, gtol=gtol)
    return float(out[0])


def central_controller(P: control.StateSpace, gamma: float, nmeas: int = 1,
                       ncon: int = 1) -> tuple[control.StateSpace, np.ndarray]:
    """Suboptimal central H∞ controller at a fixed γ (sb10ad job 4); u = K_h y."""
    A, B, C, D = (np.asarray(X, float) for X in (P.A, P.B, P.C, P.D))
    out = slycot.sb10ad(A.shape[0], B.shape[1], C.shape[0], ncon, nmeas, gamma, A, B, C, D, job=4)
    return control.ss(out[1], out[2], out[3], out[4]), np.asarray(out[9])


def remove_fast_modes(K: control.StateSpace, w_fast: float) -> tuple[control.StateSpace, np.ndarray]:
    """Residualise the modes with |λ| > w_fast (singular perturbation approximation).

    The state is split by an ordered real Schur form and a Sylvester block
    diagonalisation into slow (x1) and fast (x2) parts; setting ẋ2 = 0 gives
    K_r = (A1, B1, C1, D − C2 A2⁻¹ B2), which keeps K(0) exactly.

    Returns the reduced controller and the removed poles.
    """
    A, B, C, D = (np.asarray(X, float) for X in (K.A, K.B, K.C, K.D))
    T, Z, k = schur(A, output="real", sort=lambda re, im: np.hypot(re, im) <= w_fast)
    n = A.shape[0]
    if k == n:
        return K, np.array([], complex)
    A11, A12, A22 = T[:k, :k], T[:k, k:], T[k:, k:]
    X = solve_sylvester(A11, -A22, -A12)          # A11 X − X A22 = −A12
    Tm = np.eye(n)
    Tm[:k, k:] = X
    Ti = np.eye(n)
    Ti[:k, k:] = -X
    Ab, Bb, Cb = Ti @ T @ Tm, Ti @ Z.T @ B, C @ Z @ Tm
    A1, A2, B1, B2, C1, C2 = Ab[:k, :k], Ab[k:, k:], Bb[:k], Bb[k:], Cb[:, :k], Cb[:, k:]
    Kr = control.ss(A1, B1, C1, D - C2 @ np.linalg.solve(A2, B2))
    return Kr, sort_roots(np.linalg.eigvals(A22))


def ss_balance(K: control.StateSpace, max_iter: int = 100) -> control.StateSpace:
    """The realisation T⁻¹AT, T⁻¹B, CT, D with T = diag(2^k) chosen by Osborne's iteration so that each
    state's row of [A B] and column of [A; C] (off-diagonal 2-norms) are about equal (as MATLAB's
    ``ssbal``). Powers of two: the similarity itself adds no rounding; the transfer function is the same."""
    A, B, C, D = (np.array(X, float) for X in (K.A, K.B, K.C, K.D))
    n = A.shape[0]
    for _ in range(max_iter):
        changed = False
        for i in range(n):
            r = np.hypot(np.linalg.norm(np.delete(A[i], i)), np.linalg.norm(B[i]))
            c = np.hypot(np.linalg.norm(np.delete(A[:, i], i)), np.linalg.norm(C[:, i]))
            if r == 0.0 or c == 0.0:
                continue
            f = 2.0 ** round(0.5 * np.log2(r / c))      # row i / f, column i · f
            if f != 1.0 and (r / f + c * f) < 0.95 * (r + c):
                A[i, :] /= f
                B[i, :] /= f
                A[:, i] *= f
                C[:, i] *= f
                changed = True
        if not changed:
            break
    return control.ss(A, B, C, D)


def round_up_sig(x: float, digits: int = 4) -> float:
    """``x`` > 0 rounded up to ``digits`` significant digits (the γ of the central controller)."""
    e = int(np.floor(np.log10(x))) - digits + 1
    y = float(f"{np.ceil(x / 10.0 ** e - 1e-9) * 10.0 ** e:.{digits}g}")
    return y if y >= x else float(f"{y + 10.0 ** e:.{digits}g}")


def discretise(K: control.StateSpace, Ts: float, method: str = "foh") -> control.StateSpace:
    """Discrete controller for the Ts loop: 'foh' (default, triangle-hold equivalent), 'tustin' or 'zoh'."""
    return control.c2d(K, Ts, method=method)


def design_siso(name: str, margin: float = DEFAULT_MARGIN, Ts: float = DEFAULT_TS,
                w_fast: float | None = None, F=plants.F_DEFAULT, method: str = "foh",
                gtol: float = 1e-6) -> HinfDesign:
    """γ-iteration design of K_ij (configurations 1, 2) [4.84]–[4.89].

    Parameters
    ----------
    name : str
        'K11' … 'K23'.
    margin : float
        Suboptimality: the central controller is computed at (1 + margin)·γ_opt (rounded up to four
        significant digits, :func:`round_up_sig`).
    Ts : float
        Sampling period of the discrete controller.
    w_fast : float, optional
        Residualise controller modes faster than this (rad/s); default the Nyquist
        frequency π/Ts.
    """
    config, model = parse_name(name)
    w_fast = np.pi / Ts if w_fast is None else float(w_fast)
    P = CONFIGS[config](model, F)
    g_opt = gamma_iteration(P, gtol=gtol)
    g_bound = round_up_sig((1.0 + margin) * g_opt)
    Kh_full, rcond = central_controller(P, g_bound)
    g_full = hinf_norm(lft_lower_ss(P, Kh_full, 1, 1))[0]
    Kh, removed = remove_fast_modes(Kh_full, w_fast)
    Kh = ss_balance(Kh)
    cl = lft_lower_ss(P, Kh, 1, 1)
    if np.max(np.linalg.eigvals(cl.A).real) >= 0.0:
        raise RuntimeError(f"{name}: closed loop unstable after removing modes {removed}")
    K = -Kh
    wspec = W.WeightSpec(W.oscillation_frequencies(model))
    return HinfDesign(name=name, config=config, model=model, F=tuple(map(float, F)), margin=margin,
                      Ts=Ts, w_fast=w_fast, gamma_opt=g_opt, gamma_bound=g_bound,
                      gamma=hinf_norm(cl)[0], gamma_full=g_full, K=K, Kd=discretise(K, Ts, method),
                      removed_poles=removed, rcond=rcond, discretisation=method, gtol=gtol,
                      weights=wspec.as_dict())


def discrete_match(K: control.StateSpace, Kd: control.StateSpace, w) -> np.ndarray:
    """Relative error |K_d(e^{jωTs}) − K(jω)| / |K(jω)| at frequencies ``w`` (rad/s)."""
    w = np.asarray(w, float)
    Kc = np.asarray(K(1j * w)).reshape(-1)
    Kz = np.asarray(Kd(np.exp(1j * w * Kd.dt))).reshape(-1)
    return np.abs(Kz - Kc) / np.abs(Kc)


def discrete_loop_poles(Kd: control.StateSpace, F=plants.F_DEFAULT) -> np.ndarray:
    """Poles of the sampled loop: ZOH-discretised plant [4.62] with the discrete controller."""
    Pd = control.c2d(plants.virtual_plant(F), Kd.dt, method="zoh")
    return np.linalg.eigvals(control.feedback(Pd * Kd, 1).A)


def _nearest_rel(targets, roots) -> list[float]:
    """For each target root, |target − nearest root| / |target|."""
    roots = np.asarray(roots, complex)
    return [float(np.min(np.abs(roots - t)) / abs(t)) for t in np.asarray(targets, complex)]


def expected_structure(design: HinfDesign) -> dict:
    """Roots §7.5 expects: ws poles among K's poles; plant, wu (and wn for K2j) poles among its zeros."""
    zeros = list(np.linalg.eigvals(plants.virtual_plant(design.F).A)) + list(W.wu().poles())
    if design.config == "2":
        zeros += list(W.wn().poles())
    return {"poles": W.ws_poles(W.oscillation_frequencies(design.model)),
            "zeros": sort_roots(zeros)}


def structural_check(design: HinfDesign) -> dict:
    """Relative distances of the expected roots (§7.5) to the nearest controller pole/zero."""
    exp = expected_structure(design)
    return {"ws_poles_in_K_poles": dict(zip(map(str, exp["poles"]), _nearest_rel(exp["poles"], design.poles()))),
            "zeros_in_K_zeros": dict(zip(map(str, exp["zeros"]), _nearest_rel(exp["zeros"], design.zeros())))}


def design_checks(design: HinfDesign, n_w: int = 400) -> dict:
    """Numbers stored with a design: discrete stability and the continuous/discrete match.

    ``match_rel_err_*``: max |K_d(e^{jωTs}) − K(jω)|/|K(jω)| for ω up to ω_N/10 and ω_N/2;
    ``match_gain_db_max_*`` / ``match_phase_deg_max_*``: max gain (dB) / phase (°) difference
    up to ω_N/2 and 0.9 ω_N (ω_N = π/Ts).
    """
    wN = np.pi / design.Ts
    w = np.logspace(-2, np.log10(0.99 * wN), n_w)
    rel = discrete_match(design.K, design.Kd, w)
    Kc = np.asarray(design.K(1j * w)).reshape(-1)
    Kz = np.asarray(design.Kd(np.exp(1j * w * design.Ts))).reshape(-1)
    gain_db = np.abs(20 * np.log10(np.abs(Kz / Kc)))
    phase_deg = np.abs(np.degrees(np.angle(Kz / Kc)))
    return {
        "discrete_controller_spectral_radius": float(np.max(np.abs(np.linalg.eigvals(design.Kd.A)))),
        "discrete_loop_spectral_radius": float(np.max(np.abs(discrete_loop_poles(design.Kd, design.F)))),
        "nyquist_rad_s": wN,
        "match_rel_err_max_to_wN_over_10": float(rel[w <= wN / 10].max()),
        "match_rel_err_max_to_wN_over_2": float(rel[w <= wN / 2].max()),
        "match_gain_db_max_to_wN_over_2": float(gain_db[w <= wN / 2].max()),
        "match_phase_deg_max_to_wN_over_2": float(phase_deg[w <= wN / 2].max()),
        "match_gain_db_max_to_0.9wN": float(gain_db[w <= 0.9 * wN].max()),
        "match_phase_deg_max_to_0.9wN": float(phase_deg[w <= 0.9 * wN].max()),
        "structure_rel_dist": structural_check(design),
    }
