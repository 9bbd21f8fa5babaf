"""State-dependent-coefficient (SDC) stability analysis of the H∞ loops [4.95]–[4.105] (spec §7.6).

Closed loop of the rig (base at rest, qb = q̇b = q̈b = 0, reference 0) with the nominal
compensation [4.32], the linear feedback [4.62] and the continuous 2×2 controller
ξ̇ = Ac ξ + Bc e, ū = Cc ξ + Dc e, e = r − q = −q (diag(K, K) for the SISO designs):

    M(q) q̈ = −ΔC̃(q, q̇) q̇ − ΔG̃(q) q + M_n(q) (−F1 q − F2 q̇ + ū)

so with x = [q, q̇, ξ]  ẋ = A(x) x,

    A = [[0, I2, 0], [A21, A22, A23], [−Bc, 0, Ac]]
    A21 = M⁻¹(−F1 M_n − M_n Dc − ΔG̃),  A22 = M⁻¹(−F2 M_n − ΔC̃),  A23 = M⁻¹ M_n Cc   [4.97]–[4.100]

(the signs of Bc, Dc follow the stored error-feedback convention ū = K e; the spec's
ξ̇ = Ac ξ + Bc q is the same loop with Bc → −Bc).  SDC factors used (exact, ΔX = X(payload) − X(nominal)):

    ΔG̃ = −g [[Δm2 l1 s(q1) + Δ(m2a2) s(q12), Δ(m2a2) s(q12)], [Δ(m2a2) s(q12), Δ(m2a2) s(q12)]]
    ΔC̃ = ΔR sin q2 [[−2 q̇2, −q̇2], [q̇1, 0]],   ΔR = Δ(m2a2) l1,   s(x) = sin x / x,  q12 = q1 + q2

A(x) does not depend on ξ, so every statement below holds for all ξ ∈ R^m (the ξ range is the
whole space; the spec leaves it free).  Reported: max Re λ(A(x)) over the grid
[−π/2, π/2]² × [−5, 5] × [−12, 12] of (q, q̇) [4.101]–[4.102], and Theorem 4.5's region: with U
diagonalising A(0) (U → Re U + Im U if complex), the largest q̄2 such that
max λ((U A(x) U⁻¹)ᵀ + U A(x) U⁻¹) < 0 on the grid of Λ = [−π/10, π/10] × [−q̄2, q̄2] × [−5, 5] × [−12, 12]
[4.103]–[4.105] (None when already the slice q2 = 0 fails).  Both are grid evaluations.
"""
from __future__ import annotations

import numpy as np

from obm_plant.params import RigParams, with_payload

from .plants import F_DEFAULT

WIDTHS_MM = tuple(range(11))
Q_RANGE, DQ1_RANGE, DQ2_RANGE = np.pi / 2, 5.0, 12.0
Q1_LYAP = np.pi / 10


def _sinc(x):
    return np.sinc(np.asarray(x) / np.pi)          # sin x / x


def _mass(p: RigParams, q2):
    """M(q) stack for an array of q2 ([2.2] with M1, M2, R)."""
    c = np.cos(q2)
    M = np.empty(np.shape(q2) + (2, 2))
    M[..., 0, 0] = p.M1 + 2 * p.R * c
    M[..., 0, 1] = M[..., 1, 0] = p.M2 + p.R * c
    M[..., 1, 1] = p.M2
    return M


def sdc_matrix(K, nominal: RigParams, payload: RigParams, q, dq, F=F_DEFAULT) -> np.ndarray:
    """A(x) of [4.97]–[4.100] for arrays q (..., 2), dq (..., 2); K = (Ac, Bc, Cc, Dc), 2×2 controller."""
    Ac, Bc, Cc, Dc = (np.atleast_2d(np.asarray(X, float)) for X in K)
    q, dq = np.asarray(q, float), np.asarray(dq, float)
    sh = q.shape[:-1]
    nk = Ac.shape[0]
    F1, F2 = F
    q1, q2 = q[..., 0], q[..., 1]
    dm = payload.m2 - nominal.m2
    dma = payload.m2 * payload.a2 - nominal.m2 * nominal.a2
    g = nominal.g
    s1, s12 = _sinc(q1), _sinc(q1 + q2)
    dG = np.empty(sh + (2, 2))
    dG[..., 0, 0] = -g * (dm * nominal.l1 * s1 + dma * s12)
    dG[..., 0, 1] = dG[..., 1, 0] = dG[..., 1, 1] = -g * dma * s12
    dR = dma * nominal.l1
    sq = np.sin(q2)
    dC = np.zeros(sh + (2, 2))
    dC[..., 0, 0] = -2 * dR * sq * dq[..., 1]
    dC[..., 0, 1] = -dR * sq * dq[..., 1]
    dC[..., 1, 0] = dR * sq * dq[..., 0]
    Mn, M = _mass(nominal, q2), _mass(payload, q2)
    Minv = np.linalg.inv(M)
    A = np.zeros(sh + (4 + nk, 4 + nk))
    A[..., 0:2, 2:4] = np.eye(2)
    A[..., 2:4, 0:2] = Minv @ (-F1 * Mn - Mn @ Dc - dG)
    A[..., 2:4, 2:4] = Minv @ (-F2 * Mn - dC)
    A[..., 2:4, 4:] = Minv @ Mn @ Cc
    A[..., 4:, 0:2] = -Bc
    A[..., 4:, 4:] = Ac
    return A


def closed_loop_rhs(K, nominal: RigParams, payload: RigParams, x, F=F_DEFAULT) -> np.ndarray:
    """ẋ from the rig's own dynamics (obm_plant, base at rest) with the law [4.32] + [4.62] + K.

    Independent of :func:`sdc_matrix` (used to check A(0) and A(x) x = f(x))."""
    from obm_plant.dynamics import coriolis, damping, forward_dynamics, gravity, mass_matrix
    Ac, Bc, Cc, Dc = (np.atleast_2d(np.asarray(X, float)) for X in K)
    x = np.asarray(x, float)
    q, dq, xi = x[:2], x[2:4], x[4:]
    e = -q
    ub = Cc @ xi + Dc @ e
    u = -F[0] * q - F[1] * dq + ub
    tau = coriolis(nominal, q, dq) + gravity(nominal, q, 0.0) + damping(nominal) @ dq + mass_matrix(nominal, q) @ u
    ddq = forward_dynamics(payload, q, dq, 0.0, 0.0, 0.0, tau)
    return np.concatenate([dq, ddq, Ac @ xi + Bc @ e])


def _grid(n_q: int, n_dq: int, q1_max=Q_RANGE, q2_vals=None):
    q1 = np.linspace(-q1_max, q1_max, n_q)
    q2 = np.linspace(-Q_RANGE, Q_RANGE, n_q) if q2_vals is None else q2_vals
    d1 = np.linspace(-DQ1_RANGE, DQ1_RANGE, n_dq)
    d2 = np.linspace(-DQ2_RANGE, DQ2_RANGE, n_dq)
    G = np.stack(np.meshgrid(q1, q2, d1, d2, indexing="ij"), -1)
    return G[..., :2], G[..., 2:]


def max_re_lambda(K, nominal, payload, n_q: int = 7, n_dq: int = 5, F=F_DEFAULT) -> float:
    """max Re λ(A(x)) over the (q, q̇) grid [4.101]–[4.102]."""
    q, dq = _grid(n_q, n_dq)
    A = sdc_matrix(K, nominal, payload, q.reshape(-1, 2), dq.reshape(-1, 2), F)
    return float(np.max(np.linalg.eigvals(A).real))


def lyapunov_transform(A0: np.ndarray) -> np.ndarray:
    """U with U A(0) U⁻¹ diagonal (U = V⁻¹); U → Re U + Im U if complex (Theorem 4.5)."""
    _, V = np.linalg.eig(A0)
    U = np.linalg.inv(V)
    if np.iscomplexobj(U) and np.max(np.abs(U.imag)) > 0:
        U = U.real + U.imag
    return np.real(U)


def lyapunov_q2_bar(K, nominal, payload, q2_max=Q_RANGE, n_q2: int = 46, n_q1: int = 3, n_dq: int = 3,
                    F=F_DEFAULT):
    """Largest q̄2 (grid) of Theorem 4.5's region; None if the slice q2 = 0 already fails."""
    A0 = sdc_matrix(K, nominal, payload, np.zeros(2), np.zeros(2), F)
    U = lyapunov_transform(A0)
    Ui = np.linalg.inv(U)
    q2s = np.linspace(0.0, q2_max, n_q2)
    vals = np.concatenate([q2s, -q2s[1:]])
    q, dq = _grid(n_q1, n_dq, q1_max=Q1_LYAP, q2_vals=vals)
    A = sdc_matrix(K, nominal, payload, q.reshape(-1, 2), dq.reshape(-1, 2), F)
    T = U @ A @ Ui
    lam = np.linalg.eigvalsh(T + np.swapaxes(T, -1, -2))[..., -1].reshape(q.shape[:-1])
    worst = lam.max(axis=(0, 2, 3))                  # per q2 value
    ok_pos, ok_neg = worst[:n_q2] < 0, np.concatenate([[worst[0] < 0], worst[n_q2:] < 0])
    ok = ok_pos & ok_neg
    if not ok[0]:
        return None
    k = int(np.argmin(ok)) - 1 if not ok.all() else n_q2 - 1
    return float(q2s[k])


def sdc_report(controllers: dict, nominal: RigParams, widths=WIDTHS_MM, F=F_DEFAULT) -> dict:
    """{name: {"max_re_lambda": [per width], "q2_bar": [per width]}} for {name: (Ac, Bc, Cc, Dc)}."""
    payloads = [with_payload(nominal, w) for w in widths]
    out = {}
    for name, K in controllers.items():
        out[name] = {"max_re_lambda": [max_re_lambda(K, nominal, p, F=F) for p in payloads],
                     "q2_bar": [lyapunov_q2_bar(K, nominal, p, F=F) for p in payloads]}
    return out


def grid_description() -> dict:
    return {"max_re_lambda_grid": "q1, q2 in [-pi/2, pi/2] (7 points), dq1 in [-5, 5], dq2 in [-12, 12] (5 points)",
            "lyapunov_grid": "q1 in [-pi/10, pi/10] (3), q2 in [-q2_bar, q2_bar] (2 deg steps up to pi/2), "
                             "dq1, dq2 at {min, 0, max}",
            "xi_range": "all of R^m (A(x) does not depend on the controller state xi)",
            "widths_mm": list(WIDTHS_MM)}
