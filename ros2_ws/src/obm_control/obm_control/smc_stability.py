"""Stability of the SMC-RSSI sliding surface (OBM_SPEC §9, Lemma 6.1, Theorems 6.1–6.2).

On s = 0 the error of one joint obeys, with x = [z, e], z = ∫e dt,

    ẋ = A_e(e) x,   A_e(e) = [[0, 1], [−b(e), −a(e)]].

Reference gains a0 = a(π), b0 = b(π), α = a0/2. With complex eigenvalues −α ± jβ (b0 > α²) the
transformation S_e = [[1, 1], [−α + β, −α − β]] gives P_e(π) = [[−α, −β], [β, −α]]; with real ones
−α ± β (β = √(α² − b0)) the same S_e is the eigenvector matrix (the nominal and robust sets, whose b(π)
is almost b_min, are of this kind). V = xᵀ(S_e⁻¹)ᵀS_e⁻¹x = yᵀy, y = S_e⁻¹x, so V̇ = yᵀ(P_eᵀ + P_e)y with
P_e(e) = S_e⁻¹ A_e(e) S_e: V decreases where λ_max(P_eᵀ + P_e) < 0 (Lemma 6.1). That exact test is done
here over e ∈ [0, π] (a, b are even in e): a grid, then the boundary of every failing band refined by
root finding on λ_max(e) (a closed-form 2×2 eigenvalue, no iteration).

Theorem 6.1 (invariant set from the level sets of V): if V decreases for |e| < e_f (the first failure
e_f > 0), the ellipse {V ≤ c*} with c* = e_f² / (S_e S_eᵀ)₂₂ touches |e| = e_f and is invariant. When
the failing band contains e = 0 (all three parameter sets here) V proves no set around the origin.

Theorem 6.2 (energy-function argument) as a procedure: W(z, e) = ½ z² + Φ(e), Φ(e) = ∫₀^e σ/b(σ) dσ, has
Ẇ = z e + e ė / b(e) = −a(e) e² / b(e) ≤ 0 for every e (a, b > 0), zero only on e = 0, where ė = −b z
forces z = 0 (LaSalle). Every level set {W ≤ c} is compact (Φ(e) ≥ e²/(2 b_max)) and invariant, so the
surface dynamics converge from any error, the band where V fails included. The numbers reported: Ẇ
on a grid of the (z, e) plane (checked against a finite difference of W along the flow), the level of
the start (z, e) = (0, π) and its extents, and a simulated surface trajectory on which W decreases
monotonically while V does not.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

from .laws.smc import JointGains, SmcParameters

E_MAX = math.pi


def reference_transform(g: JointGains):
    """(S_e, α, β, complex?) of the reference gains a(π), b(π)."""
    a0, b0 = float(g.a(E_MAX)), float(g.b(E_MAX))
    alpha = a0 / 2.0
    disc = b0 - alpha * alpha
    beta = math.sqrt(abs(disc))
    return np.array([[1.0, 1.0], [-alpha + beta, -alpha - beta]]), alpha, beta, disc > 0


def lambda_max(g: JointGains, e, S=None):
    """λ_max(P_eᵀ + P_e) at the errors e (closed-form 2×2 symmetric eigenvalue), vectorised."""
    S = reference_transform(g)[0] if S is None else S
    Si = np.linalg.inv(S)
    e = np.asarray(e, dtype=float)
    a, b = g.a(e), g.b(e)
    # P = Si A S with A = [[0, 1], [-b, -a]]: A S = [[S10, S11], [-b S00 - a S10, -b S01 - a S11]]
    AS = np.empty(e.shape + (2, 2))
    AS[..., 0, 0], AS[..., 0, 1] = S[1, 0], S[1, 1]
    AS[..., 1, 0] = -b * S[0, 0] - a * S[1, 0]
    AS[..., 1, 1] = -b * S[0, 1] - a * S[1, 1]
    P = Si @ AS
    N = P + np.swapaxes(P, -1, -2)
    tr, det = N[..., 0, 0] + N[..., 1, 1], N[..., 0, 0] * N[..., 1, 1] - N[..., 0, 1] * N[..., 1, 0]
    return tr / 2 + np.sqrt(np.maximum(tr * tr / 4 - det, 0.0))


def fail_bands(g: JointGains, n_grid: int = 20001, xtol: float = 1e-12) -> list[list[float]]:
    """Bands [lo, hi] ⊂ [0, π] of |e| where P_eᵀ + P_e is not negative definite (λ_max ≥ 0)."""
    S = reference_transform(g)[0]
    e = np.linspace(0.0, E_MAX, n_grid)
    lam = lambda_max(g, e, S)
    bad = lam >= 0.0
    f = lambda x: float(lambda_max(g, np.array(x), S))      # noqa: E731
    bands, k = [], 0
    while k < n_grid:
        if not bad[k]:
            k += 1
            continue
        j = k
        while j + 1 < n_grid and bad[j + 1]:
            j += 1
        lo = 0.0 if k == 0 else brentq(f, e[k - 1], e[k], xtol=xtol)
        hi = E_MAX if j == n_grid - 1 else brentq(f, e[j], e[j + 1], xtol=xtol)
        bands.append([lo, hi])
        k = j + 1
    return bands


def v_invariant_level(g: JointGains, bands) -> dict:
    """Theorem 6.1: the largest level set of V inside the region where V decreases around e = 0."""
    S = reference_transform(g)[0]
    SS = S @ S.T
    if bands and bands[0][0] == 0.0:
        return {"level": None, "reason": "V fails at e = 0 (band starts at 0): no invariant ellipse of V "
                                          "around the origin; see the energy function"}
    e_f = bands[0][0] if bands else E_MAX
    c = e_f * e_f / SS[1, 1]
    return {"level": c, "e_bound": e_f, "z_bound": math.sqrt(c * SS[0, 0])}


def energy_phi(g: JointGains, e: float) -> float:
    """Φ(e) = ∫₀^e σ/b(σ) dσ."""
    return quad(lambda x: x / float(g.b(x)), 0.0, e, limit=200)[0]


def energy_phi_fn(g: JointGains, e_max: float = 1.5 * E_MAX, n: int = 4001):
    """Φ as a vectorised function: the antiderivative of a cubic spline of σ/b(σ) on [0, e_max] (Φ is even)."""
    from scipy.interpolate import CubicSpline
    x = np.linspace(0.0, e_max, n)
    P = CubicSpline(x, x / g.b(x)).antiderivative()
    return lambda e: P(np.abs(np.asarray(e, dtype=float)))


def surface_rhs(g: JointGains):
    return lambda t, x: [x[1], -float(g.b(x[1])) * x[0] - float(g.a(x[1])) * x[1]]


def energy_check(g: JointGains, n: int = 81, z_max: float | None = None) -> dict:
    """Ẇ on a (z, e) grid: the closed form −a e²/b and a finite difference of W along the flow."""
    z_max = z_max or 2.0 * math.sqrt(2.0 * energy_phi(g, E_MAX))
    Z, E = np.meshgrid(np.linspace(-z_max, z_max, n), np.linspace(-E_MAX, E_MAX, n))
    closed = -g.a(E) * E * E / g.b(E)
    h = 1e-7
    phi = energy_phi_fn(g)
    W = lambda z, e: 0.5 * z * z + phi(e)        # noqa: E731
    rhs_z, rhs_e = E, -g.b(E) * Z - g.a(E) * E
    fd = (W(Z + h * rhs_z, E + h * rhs_e) - W(Z - h * rhs_z, E - h * rhs_e)) / (2 * h)
    return {"wdot_max": float(closed.max()) + 0.0, "wdot_fd_max_abs_error": float(np.abs(fd - closed).max()),
            "grid": [n, n], "z_range": [-z_max, z_max], "e_range": [-E_MAX, E_MAX]}


def surface_trajectory(g: JointGains, x0=(0.0, E_MAX), T: float = 20.0, n: int = 4001):
    """Integrate the surface dynamics; returns t, x (n, 2), V(t), W(t)."""
    t = np.linspace(0.0, T, n)
    sol = solve_ivp(surface_rhs(g), (0.0, T), list(x0), t_eval=t, rtol=1e-10, atol=1e-12, method="LSODA")
    x = sol.y.T
    Si = np.linalg.inv(reference_transform(g)[0])
    y = x @ Si.T
    V = (y * y).sum(axis=1)
    W = 0.5 * x[:, 0] ** 2 + energy_phi_fn(g)(x[:, 1])
    return t, x, V, W


def analyse_joint(g: JointGains, *, n_grid: int = 20001, energy_grid: int = 41) -> dict:
    S, alpha, beta, cplx = reference_transform(g)
    bands = fail_bands(g, n_grid)
    t, x, V, W = surface_trajectory(g)
    c0 = energy_phi(g, E_MAX)
    dW = np.diff(W)
    return {
        "a0": float(g.a(E_MAX)), "b0": float(g.b(E_MAX)), "alpha": alpha, "beta": beta,
        "eigenvalues": "complex -alpha +- j beta" if cplx else "real -alpha +- beta",
        "S_e": S.tolist(),
        "fail_bands": bands,
        "fail_bands_deg": [[math.degrees(lo), math.degrees(hi)] for lo, hi in bands],
        "lambda_max_range": [float(lambda_max(g, np.linspace(0, E_MAX, 2001)).min()),
                             float(lambda_max(g, np.linspace(0, E_MAX, 2001)).max())],
        "v_invariant_set": v_invariant_level(g, bands),
        "energy": {
            **energy_check(g, energy_grid),
            "start": [0.0, E_MAX], "level": c0, "z_bound": math.sqrt(2.0 * c0), "e_bound": E_MAX,
            "trajectory_W_monotone": bool(np.all(dW <= 1e-12 * max(1.0, c0))),
            "trajectory_V_max_increase": float(max(0.0, np.diff(V).max())),
            "trajectory_final_norm": float(np.hypot(*x[-1])),
        },
    }


def analyse(params: SmcParameters, **kw) -> dict:
    """Per-joint analysis of a parameter set (the ``--json`` of scripts/smc_stability.py)."""
    joints = [analyse_joint(g, **kw) for g in params.joints]
    return {"set": params.set, "joints": joints, "fail_bands": [j["fail_bands"] for j in joints]}


def plot_stability(params: SmcParameters, result: dict, directory) -> list:
    """a(e), b(e); λ of P_eᵀ + P_e against e; the invariant set (W levels, V levels, a trajectory)."""
    from pathlib import Path

    import matplotlib.pyplot as plt
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    e = np.linspace(-E_MAX, E_MAX, 1001)
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for j, g in enumerate(params.joints):
        axes[0, j].plot(e, g.a(e))
        axes[0, j].set_ylabel("a(e)")
        axes[1, j].plot(e, g.b(e), color="C1")
        axes[1, j].set_ylabel("b(e)")
        axes[1, j].set_xlabel("e [rad]")
        axes[0, j].set_title(f"joint {j + 1} ({params.set})")
    fig.tight_layout()
    files.append(out / f"smc_gains_{params.set}.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    e = np.linspace(0, E_MAX, 2001)
    for j, g in enumerate(params.joints):
        S = reference_transform(g)[0]
        Si = np.linalg.inv(S)
        lam = np.array([np.linalg.eigvalsh(P + P.T) for P in
                        (Si @ np.array([[0, 1], [-float(g.b(x)), -float(g.a(x))]]) @ S for x in e)])
        axes[j].plot(e, lam[:, 0], label="λ_min")
        axes[j].plot(e, lam[:, 1], label="λ_max")
        axes[j].axhline(0, color="k", lw=0.6)
        for lo, hi in result["joints"][j]["fail_bands"]:
            axes[j].axvspan(lo, hi, color="r", alpha=0.15, label="V fails")
        axes[j].set_xlabel("|e| [rad]")
        axes[j].set_title(f"eigenvalues of P_eᵀ+P_e, joint {j + 1}")
        axes[j].legend()
    fig.tight_layout()
    files.append(out / f"smc_lemma61_{params.set}.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    for j, g in enumerate(params.joints):
        en = result["joints"][j]["energy"]
        zb = 1.2 * en["z_bound"]
        Z, E = np.meshgrid(np.linspace(-zb, zb, 121), np.linspace(-1.2 * E_MAX, 1.2 * E_MAX, 121))
        W = 0.5 * Z * Z + energy_phi_fn(g)(E)
        axes[j].contour(Z, E, W, levels=[en["level"]], colors="C2")
        axes[j].contourf(Z, E, W, levels=[0, en["level"]], colors=["C2"], alpha=0.15)
        _, x, _, _ = surface_trajectory(g)
        axes[j].plot(x[:, 0], x[:, 1], color="C0", lw=1, label="surface trajectory from e = π")
        for lo, hi in result["joints"][j]["fail_bands"]:
            for sgn in (1, -1):
                axes[j].axhspan(sgn * lo, sgn * hi, color="r", alpha=0.1)
        axes[j].set_xlabel("∫e [rad s]")
        axes[j].set_ylabel("e [rad]")
        axes[j].set_title(f"invariant set {{W ≤ W(0, π)}}, joint {j + 1}")
        axes[j].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    files.append(out / f"smc_invariant_set_{params.set}.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return [str(f) for f in files]


# ---------------------------------------------------------------- the discrete-time law (docs/smc.md [D12]–[D14])
def discrete_surface_step(g: JointGains, Ts: float, z, e, iters: int = 60):
    """One sample of the implicit law's sliding dynamics [D12]: on s_k = s_{k+1} = 0 with the exact state,
    the ZOH double integrator gives e_{k+1} = e_k + Ts/2 (ė_k + ė_{k+1}) with ė = −a(e) e − b(e) z and
    z_{k+1} = z_k + Ts e_{k+1} (the law's rectangular ∫e), solved for e_{k+1} by damped Newton (vectorised).
    Returns (z_{k+1}, e_{k+1})."""
    z, e = np.asarray(z, dtype=float), np.asarray(e, dtype=float)
    rhs = e - 0.5 * Ts * (g.a(e) * e + g.b(e) * z)
    x = e.copy()
    for _ in range(iters):
        a, b = g.a(x), g.b(x)
        F = x + 0.5 * Ts * (a * x + b * (z + Ts * x)) - rhs
        dF = 1.0 + 0.5 * Ts * (a + g.da(x) * x + g.db(x) * (z + Ts * x) + b * Ts)
        step = F / np.maximum(dF, 0.25)
        x = x - step
        if np.all(np.abs(step) <= 1e-15 * (1.0 + np.abs(x))):
            break
    return z + Ts * x, x


def discrete_surface_matrix(a: float, b: float, Ts: float) -> np.ndarray:
    """[D13]: the map (z_k, e_k) → (z_{k+1}, e_{k+1}) of :func:`discrete_surface_step` with the gains frozen."""
    lhs = np.array([[1.0, -Ts], [0.5 * Ts * b, 1.0 + 0.5 * Ts * a]])
    rhs = np.array([[1.0, 0.0], [-0.5 * Ts * b, 1.0 - 0.5 * Ts * a]])
    return np.linalg.solve(lhs, rhs)


def discrete_frozen_norm(g: JointGains, Ts: float, e) -> np.ndarray:
    """‖S_e⁻¹ M(a(e), b(e)) S_e‖₂ at the errors e: V = |S_e⁻¹ x|² decreases over one sample where < 1 (the
    discrete Lemma 6.1; as Ts → 0 it is 1 + Ts λ_max(P_eᵀ + P_e)/2 + O(Ts²))."""
    S = reference_transform(g)[0]
    Si = np.linalg.inv(S)
    return np.array([np.linalg.norm(Si @ discrete_surface_matrix(float(g.a(x)), float(g.b(x)), Ts) @ S, 2)
                     for x in np.atleast_1d(np.asarray(e, dtype=float))])


def discrete_fail_bands(g: JointGains, Ts: float, n_grid: int = 4001) -> list[list[float]]:
    """Bands of |e| ∈ [0, π] where :func:`discrete_frozen_norm` ≥ 1 (grid, edges refined by Brent)."""
    e = np.linspace(0.0, E_MAX, n_grid)
    f = discrete_frozen_norm(g, Ts, e) - 1.0
    bad = f >= 0.0
    bands, i = [], 0
    h = lambda x: float(discrete_frozen_norm(g, Ts, x)[0]) - 1.0       # noqa: E731
    while i < n_grid:
        if not bad[i]:
            i += 1
            continue
        j = i
        while j + 1 < n_grid and bad[j + 1]:
            j += 1
        lo = e[i] if i == 0 else brentq(h, e[i - 1], e[i], xtol=1e-12)
        hi = e[j] if j == n_grid - 1 else brentq(h, e[j], e[j + 1], xtol=1e-12)
        bands.append([float(lo), float(hi)])
        i = j + 1
    return bands


def discrete_energy_check(g: JointGains, Ts: float, n: int = 61, z_max: float | None = None) -> dict:
    """[D14]: ΔW = W(z_{k+1}, e_{k+1}) − W(z_k, e_k) of the nonlinear map :func:`discrete_surface_step` on a
    (z, e) grid, W = ½ z² + Φ(e) (Theorem 6.2's function), and a trajectory from (0, π) (20 s, at most
    20000 samples)."""
    z_max = z_max or 2.0 * math.sqrt(2.0 * energy_phi(g, E_MAX))
    Z, E = np.meshgrid(np.linspace(-z_max, z_max, n), np.linspace(-E_MAX, E_MAX, n))
    phi = energy_phi_fn(g)
    W = lambda z, e: 0.5 * z * z + phi(e)        # noqa: E731
    Z1, E1 = discrete_surface_step(g, Ts, Z, E)
    dW = W(Z1, E1) - W(Z, E)
    z, e, Ws = np.array([0.0]), np.array([E_MAX]), [float(W(0.0, E_MAX))]
    for _ in range(min(20000, int(round(20.0 / Ts)))):
        z, e = discrete_surface_step(g, Ts, z, e)
        Ws.append(float(W(z, e)[0]))
    Ws = np.array(Ws)
    scale = max(1.0, Ws[0])
    inside = W(Z, E) <= Ws[0]                    # the level set of the start (0, π)
    return {"dW_max": float(dW.max()), "dW_max_relative": float((dW / np.maximum(W(Z, E), 1e-300)).max()),
            "start_level": float(Ws[0]), "dW_max_in_start_level": float(dW[inside].max()),
            "start_level_invariant": bool(np.all(W(Z1, E1)[inside] <= Ws[0] * (1 + 1e-12))),
            "grid": [n, n], "z_range": [-z_max, z_max], "e_range": [-E_MAX, E_MAX],
            "trajectory_W_monotone": bool(np.all(np.diff(Ws) <= 1e-12 * scale)),
            "trajectory_final_norm": float(math.hypot(z[0], e[0]))}


def analyse_discrete(params: SmcParameters, Ts: float, n_grid: int = 4001) -> dict:
    """The RSSI analysis carried to the implicit law at sampling period Ts (docs/smc.md [D12]–[D14]): per joint
    the frozen-gain contraction bands of V (discrete Lemma 6.1), the energy check of W over one sample
    (discrete Theorem 6.2), the sliding eigenvalues at e = 0, and the spectral radius of the law's whole
    linearised loop (observer, reaching layer; :func:`obm_control.laws.smc.implicit_spectral_radius`)."""
    from .laws.smc import implicit_spectral_radius, layer_for, observer_bandwidth_for, observer_gains
    joints = []
    for g in params.joints:
        bands = discrete_fail_bands(g, Ts, n_grid)
        M0 = discrete_surface_matrix(float(g.a(0.0)), float(g.b(0.0)), Ts)
        joints.append({"fail_bands": bands, "fail_bands_deg": [[math.degrees(lo), math.degrees(hi)] for lo, hi in bands],
                       "frozen_norm_range": [float(v) for v in (lambda x: (x.min(), x.max()))(
                           discrete_frozen_norm(g, Ts, np.linspace(0.0, E_MAX, 401)))],
                       "sliding_eigenvalues_at_0": [complex(v) for v in np.linalg.eigvals(M0)],
                       "energy": discrete_energy_check(g, Ts)})
    loop = {}
    for deg in (0.18, 0.0018):
        res = math.radians(deg)
        L = observer_gains(Ts, observer_bandwidth_for(res))
        loop[f"{deg:g}deg"] = implicit_spectral_radius(params, Ts, L, layer_for(res))
    return {"set": params.set, "Ts": Ts, "joints": joints, "fail_bands": [j["fail_bands"] for j in joints],
            "loop_spectral_radius": loop}
