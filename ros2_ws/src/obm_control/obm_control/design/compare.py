"""Design checks by input–output quantities: do two controller designs describe the same controller?

A re-synthesised H∞ design differs from a committed one by ~1e-9 (relative) between CPUs and BLAS
kernels, and its state coordinates may change (balancing, another Schur ordering) without changing
the controller. Matrices are therefore never compared; the quantities compared here are
realisation-independent and well conditioned:

* the continuous frequency response K(jω) and the discrete one K_d(e^{jωTs}) on a log grid up to
  0.99·π/Ts (:func:`default_grid`), as the relative error ‖K_a − K_b‖₂ / max(‖K_a‖₂, ‖K_b‖₂) per
  frequency (the spectral norm, so 2×2 μ-synthesis controllers are handled like SISO ones);
* γ: the claimed ``gamma`` of each design or, with ``gamma="loop"``, the H∞ norm of the weighted
  closed loop ‖F_l(Paug, −K)‖∞ recomputed from each controller (configurations 1 and 2, [4.70],
  [4.72]).

Conditioning: a change of state coordinates done in floating point perturbs the response by about
eps·‖A‖·cond(eigenvectors). On the poorly scaled K22 realisation committed before the power-of-two
balancing (‖A‖ ≈ 1e6 for poles of at most 212 rad/s) an orthogonal change moved the response at the
ζ = 0.01 internal-model resonances by ≈ 2e-7 relative; on the balanced file, by ≈ 2e-11.

:func:`peak_gain` is an H∞ norm that does not use slycot (grid, scipy refinement, Hamiltonian
eigenvalues), for checking ``ab13dd`` values independently.

Accepted designs: a design-file path (loaded and validated by :func:`~.designfile.load_design`), a
parsed design-file dictionary (read as it is, not validated: a perturbed or even unstable design is
compared too), a :class:`~.designfile.ControllerDesign`, a :class:`~.synthesis.HinfDesign` or :class:`~.dk.MuDesign`
(anything with ``K`` and ``Kd`` state spaces), or a law holding a ``design`` (``HinfLaw``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: default grid: this many log-spaced points from W_MIN rad/s to 0.99 of the Nyquist frequency
N_GRID, W_MIN, NYQUIST_FRACTION = 400, 1e-2, 0.99


@dataclass(frozen=True)
class _IO:
    """Input–output description of one design (continuous and discrete state space, γ, metadata)."""

    cont: tuple
    disc: tuple
    Ts: float
    gamma: float | None
    configuration: str | None
    model: str | None
    F: tuple | None


def default_grid(Ts: float, n: int = N_GRID, w_min: float = W_MIN) -> np.ndarray:
    """Log-spaced frequencies [rad/s] from ``w_min`` to 0.99·π/Ts (``n`` points)."""
    return np.logspace(np.log10(w_min), np.log10(NYQUIST_FRACTION * np.pi / Ts), int(n))


def _abcd(sys) -> tuple:
    return tuple(np.atleast_2d(np.asarray(getattr(sys, k), float)) for k in ("A", "B", "C", "D"))


def _io(x) -> _IO:
    from .designfile import ControllerDesign, load_design
    if isinstance(x, (str, Path)):
        x = load_design(x)
    elif isinstance(x, dict):
        return _io_dict(x)
    elif not isinstance(x, ControllerDesign) and hasattr(x, "design") and not hasattr(x, "K"):
        x = x.design                                          # a law (HinfLaw) holding its design
    if isinstance(x, ControllerDesign):
        d = x.data
        return _IO((x.Ac, x.Bc, x.Cc, x.Dc), (x.Ad, x.Bd, x.Cd, x.Dd), float(x.Ts), float(x.gamma),
                   str(d.get("configuration")) if d.get("configuration") is not None else None,
                   d.get("oscillation_model"), tuple(map(float, x.F)))
    if hasattr(x, "K") and hasattr(x, "Kd"):
        g = getattr(x, "gamma", None)
        if g is None:
            g = getattr(x, "hinf_scaled", None)
        F = getattr(x, "F", None)
        return _IO(_abcd(x.K), _abcd(x.Kd), float(x.Kd.dt), None if g is None else float(g),
                   getattr(x, "config", None), getattr(x, "model", None),
                   None if F is None else tuple(map(float, F)))
    raise TypeError(f"not a controller design: {type(x).__name__}")


def _io_dict(d: dict) -> _IO:
    """A parsed design-file dictionary, not validated (a perturbed or unstable design is compared too)."""
    try:
        cont, disc = (tuple(np.atleast_2d(np.asarray(d[b][k], float)) for k in "ABCD")
                      for b in ("continuous", "discrete"))
        Ts = float(d["discrete"]["dt"])
    except (KeyError, TypeError, ValueError) as exc:
        raise TypeError(f"not a design-file dictionary ({type(exc).__name__}: {exc})") from None
    n = cont[0].shape[0] if cont[0].size else 0
    cont = tuple(X.reshape(shape) for X, shape in zip(cont, _shapes(cont, n)))
    nd = disc[0].shape[0] if disc[0].size else 0
    disc = tuple(X.reshape(shape) for X, shape in zip(disc, _shapes(disc, nd)))
    g = d.get("gamma")
    F = d.get("F")
    return _IO(cont, disc, Ts, None if g is None else float(g),
               None if d.get("configuration") is None else str(d["configuration"]), d.get("oscillation_model"),
               None if F is None else tuple(map(float, F)))


def _shapes(abcd, n):
    """Shapes of (A, B, C, D) with n states (a static gain has empty A, B, C)."""
    D = abcd[3]
    p, m = D.shape
    return (n, n), (n, m), (p, n), (p, m)


def _response(abcd, s) -> np.ndarray:
    """Transfer matrix stack (nw, p, m) of (A, B, C, D) at the complex points ``s``."""
    A, B, C, D = abcd
    n = A.shape[0]
    s = np.asarray(s, complex)
    if n == 0:
        return np.broadcast_to(D.astype(complex), (s.size,) + D.shape).copy()
    X = np.linalg.solve(s[:, None, None] * np.eye(n)[None] - A[None],
                        np.broadcast_to(B.astype(complex), (s.size,) + B.shape))
    return C[None] @ X + D[None]


def responses(design, w=None) -> dict:
    """Frequency responses of a design: ``{"w", "continuous": K(jω), "discrete": K_d(e^{jωTs})}``.

    Parameters
    ----------
    design : path, dict, ControllerDesign, HinfDesign, MuDesign or HinfLaw
    w : array_like, optional
        Frequencies [rad/s]; default :func:`default_grid` of the design's Ts.

    Returns
    -------
    dict
        ``w`` (nw,), ``continuous`` and ``discrete`` (nw, p, m) complex arrays.
    """
    io = _io(design)
    w = default_grid(io.Ts) if w is None else np.asarray(w, float)
    return {"w": w, "continuous": _response(io.cont, 1j * w),
            "discrete": _response(io.disc, np.exp(1j * w * io.Ts))}


def _rel(Ga: np.ndarray, Gb: np.ndarray) -> np.ndarray:
    if Ga.shape != Gb.shape:
        return np.full(Ga.shape[0], np.inf)
    num = np.linalg.norm(Ga - Gb, 2, axis=(1, 2))
    den = np.maximum(np.linalg.norm(Ga, 2, axis=(1, 2)), np.linalg.norm(Gb, 2, axis=(1, 2)))
    return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.where(num > 0, np.inf, 0.0))


def loop_gamma(design) -> float:
    """‖F_l(Paug, −K)‖∞ of a configuration-1 or -2 design, recomputed from its continuous controller.

    Paug is rebuilt from the design's configuration, oscillation model and F ([4.70], [4.72]); the
    stored error-feedback controller K closes the loop as u = −K y (y = q − r). The norm is slycot
    ``ab13dd``'s.

    Raises
    ------
    ValueError
        For a design that is not a SISO configuration-1/2 design (μ-synthesis designs claim the norm
        of a scaled loop, whose scalings are not stored).
    """
    import control

    from . import plants
    from .lft import lft_lower_ss
    from .synthesis import CONFIGS, hinf_norm
    io = _io(design)
    if io.configuration not in CONFIGS or io.model is None or io.cont[3].shape != (1, 1):
        raise ValueError(f"loop_gamma: configuration {io.configuration!r} is not a SISO γ-iteration design")
    P = CONFIGS[io.configuration](io.model, io.F if io.F is not None else plants.F_DEFAULT)
    cl = lft_lower_ss(P, -control.ss(*io.cont), 1, 1)
    if cl.nstates and np.max(np.linalg.eigvals(cl.A).real) >= 0.0:
        return float("inf")
    return hinf_norm(cl)[0]


def design_mismatch(a, b, *, w=None, gamma: str | None = "claimed") -> dict:
    """Input–output differences between two designs, per quantity.

    Parameters
    ----------
    a, b : path, dict, ControllerDesign, HinfDesign, MuDesign or HinfLaw
        The designs (see the module docstring).
    w : array_like, optional
        Frequencies [rad/s]; default :func:`default_grid` of ``a``'s Ts (400 log-spaced points from
        0.01 rad/s to 0.99·π/Ts).
    gamma : {"claimed", "loop", None}
        Compare the designs' claimed γ, the recomputed closed-loop norm of each (:func:`loop_gamma`),
        or no γ.

    Returns
    -------
    dict
        ``continuous`` / ``discrete``: max over ``w`` of ‖K_a − K_b‖₂ / max(‖K_a‖₂, ‖K_b‖₂) (inf if the
        input/output sizes or the sampling periods differ); ``w_worst_continuous`` / ``w_worst_discrete``
        the frequencies of those maxima; ``gamma``: |γ_a − γ_b| / max(γ_a, γ_b) (0 with ``gamma=None``,
        inf if a design has no γ).
    """
    A, B = _io(a), _io(b)
    w = default_grid(A.Ts) if w is None else np.asarray(w, float)
    rc = _rel(_response(A.cont, 1j * w), _response(B.cont, 1j * w))
    if abs(A.Ts - B.Ts) > 1e-12 * max(A.Ts, B.Ts):
        rd = np.full(w.size, np.inf)
    else:
        z = np.exp(1j * w * A.Ts)
        rd = _rel(_response(A.disc, z), _response(B.disc, z))
    if gamma is None:
        rg = 0.0
    else:
        if gamma == "claimed":
            ga, gb = A.gamma, B.gamma
        elif gamma == "loop":
            ga, gb = loop_gamma(a), loop_gamma(b)
        else:
            raise ValueError(f"gamma={gamma!r}: allowed 'claimed', 'loop', None")
        if ga is None or gb is None or not (np.isfinite(ga) and np.isfinite(gb)):
            rg = float("inf")
        else:
            rg = abs(ga - gb) / max(abs(ga), abs(gb), 1e-300)
    return {"continuous": float(np.max(rc)), "discrete": float(np.max(rd)),
            "w_worst_continuous": float(w[int(np.argmax(rc))]), "w_worst_discrete": float(w[int(np.argmax(rd))]),
            "gamma": float(rg)}


def design_response_mismatch(a, b, *, w=None, gamma: str | None = "claimed") -> float:
    """Largest relative input–output difference between two designs (see :func:`design_mismatch`).

    Parameters
    ----------
    a, b : path, dict, ControllerDesign, HinfDesign, MuDesign or HinfLaw
        The designs.
    w : array_like, optional
        Frequencies [rad/s]; default 400 log-spaced points from 0.01 rad/s to 0.99·π/Ts.
    gamma : {"claimed", "loop", None}
        Which γ to compare (see :func:`design_mismatch`).

    Returns
    -------
    float
        max(continuous, discrete, gamma) of :func:`design_mismatch`. Two syntheses of the same
        design on different CPUs give ~1e-9; a design check passes at ≤ 1e-6.

    Examples
    --------
    >>> from obm_control.design.synthesis import design_siso
    >>> design_response_mismatch("config/controllers/K22.json", design_siso("K22")) < 1e-6  # doctest: +SKIP
    True
    """
    m = design_mismatch(a, b, w=w, gamma=gamma)
    return max(m["continuous"], m["discrete"], m["gamma"])


def peak_gain(sys, *, w=None, rtol: float = 1e-9, max_iter: int = 30) -> tuple[float, float]:
    """H∞ norm sup_ω σ̄(G(jω)) of a stable continuous system, without slycot (an independent check of
    ``ab13dd``).

    σ̄ on a dense log grid (plus points across every lightly damped pole and ω = 0), the largest local
    maxima refined by a bounded scalar search (scipy), then the Hamiltonian iteration of
    Boyd–Balakrishnan / Bruinsma–Steinbuch: at γ = (1 + 2 rtol)·(the best value found) the
    Hamiltonian has an eigenvalue jω exactly where σ_k(G(jω)) = γ, so the intervals between those
    frequencies are searched again until there are none (no frequency with σ̄ ≥ γ).

    Parameters
    ----------
    sys : state space (``A, B, C, D`` attributes)
        Stable continuous system.
    w : array_like, optional
        Initial grid [rad/s]; default 400 points from 1e-4 to 1e5 rad/s.
    rtol : float
        Relative accuracy of the returned norm.
    max_iter : int
        Maximum number of Hamiltonian iterations.

    Returns
    -------
    gain : float
        The H∞ norm (a value of σ̄ actually attained, within ``rtol`` of the supremum).
    w_peak : float
        Its frequency [rad/s] (0 for a peak at DC).

    Raises
    ------
    ValueError
        If the system is not stable.
    """
    from scipy.optimize import minimize_scalar
    A, B, C, D = _abcd(sys)
    n = A.shape[0]
    lam = np.linalg.eigvals(A) if n else np.array([])
    if n and np.max(lam.real) >= 0.0:
        raise ValueError("peak_gain: the system is not stable")

    def smax(wk):
        G = _response((A, B, C, D), 1j * np.atleast_1d(np.asarray(wk, float)))
        return np.linalg.norm(G, 2, axis=(1, 2))

    w = np.logspace(-4, 5, 400) if w is None else np.asarray(w, float)
    extra = [0.0]
    for p in lam:
        wn = abs(p)
        if p.imag > 0:
            extra += list(wn * (1 + max(-p.real / wn, 1e-6) * np.linspace(-3, 3, 13)))
        elif wn > 0:
            extra.append(wn)
    w = np.unique(np.concatenate([w, extra]))
    w = w[w >= 0.0]
    s = smax(w)

    def refine(lo, hi):
        if hi <= lo:
            return float(smax(lo)[0]), float(lo)
        if lo <= 0.0:
            lo = min(hi * 1e-6, 1e-12)
        r = minimize_scalar(lambda x: -smax(np.exp(x))[0], bounds=(np.log(lo), np.log(hi)), method="bounded",
                            options={"xatol": 1e-12})
        return float(-r.fun), float(np.exp(r.x))

    best, w_best = float(s.max()), float(w[int(np.argmax(s))])
    peaks = [k for k in range(w.size) if s[k] >= s[max(k - 1, 0)] and s[k] >= s[min(k + 1, w.size - 1)]]
    for k in sorted(peaks, key=lambda k: -s[k])[:5]:
        g, wk = refine(w[max(k - 1, 0)], w[min(k + 1, w.size - 1)])
        if g > best:
            best, w_best = g, wk
    for _ in range(max_iter):
        gam = (1 + 2 * rtol) * best
        R = gam ** 2 * np.eye(D.shape[1]) - D.T @ D
        Ri = np.linalg.inv(R)
        Ah = A + B @ Ri @ D.T @ C
        H = np.block([[Ah, B @ Ri @ B.T], [-C.T @ (np.eye(D.shape[0]) + D @ Ri @ D.T) @ C, -Ah.T]])
        ev = np.linalg.eigvals(H)
        om = np.sort(np.unique(np.abs(ev[np.abs(ev.real) < 1e-6 * np.maximum(1.0, np.abs(ev))].imag)))
        if om.size == 0:
            break
        edges = np.concatenate([[0.0], om, [om[-1] * 10 + 1.0]])
        improved = False
        for lo, hi in zip(edges[:-1], edges[1:]):
            g, wk = refine(lo, hi)
            if g > best * (1 + rtol):
                best, w_best, improved = g, wk, True
        if not improved:
            break
    return best, w_best
