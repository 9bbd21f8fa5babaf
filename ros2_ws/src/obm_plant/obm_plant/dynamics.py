"""Manipulator dynamics on the oscillating base (OBM_SPEC §2, [2.1]–[2.6]).

    M(q) q̈ + C(q, q̇) q̇ + D q̇ + G(q, qb) + H(q, q̇, q̇b, q̈b) = τ                     [2.1]

The kernels (prefix ``k_``) are Numba-compiled scalar functions on the packed parameter vector of
:meth:`RigParams.packed` (order ``J1, J2, m1, m2, a1, a2, l1, l2, D1, D2, Lx, Ly, g``); they are
the single definition used by the integrator, the headless runner, the ROS plant node and the
control laws. The array functions below wrap them for analysis and tests.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from .params import RigParams

_JIT = dict(cache=True)


@nb.njit(**_JIT)
def k_mass(p, q2):
    """Inertia matrix entries (M11, M12, M22) [2.2] [kg m²]."""
    J1, J2, m1, m2, a1, a2, l1 = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    c2 = math.cos(q2)
    M22 = m2 * a2 * a2 + J2
    M12 = m2 * (a2 * a2 + a2 * l1 * c2) + J2
    M11 = m1 * a1 * a1 + m2 * (a2 * a2 + l1 * l1 + 2.0 * a2 * l1 * c2) + J1 + J2
    return M11, M12, M22


@nb.njit(**_JIT)
def k_coriolis(p, q2, dq1, dq2):
    """C(q, q̇) q̇ [2.3] [N m]."""
    R = p[3] * p[5] * p[6]
    s2 = math.sin(q2)
    return -R * s2 * dq2 * (2.0 * dq1 + dq2), R * s2 * dq1 * dq1


@nb.njit(**_JIT)
def k_gravity(p, q1, q2, qb):
    """G(q, qb) [2.5] [N m]."""
    m1, m2, a1, a2, l1, g = p[2], p[3], p[4], p[5], p[6], p[12]
    s1 = math.sin(qb + q1)
    s12 = math.sin(qb + q1 + q2)
    G1 = -(m1 * a1 * s1 + m2 * (l1 * s1 + a2 * s12)) * g
    G2 = -m2 * a2 * s12 * g
    return G1, G2


@nb.njit(**_JIT)
def k_base(p, q1, q2, dq1, dq2, dqb, ddqb):
    """Base-motion coupling H(q, q̇, q̇b, q̈b) [2.6] [N m]."""
    J1, J2, m1, m2, a1, a2, l1, Lx, Ly = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[10], p[11]
    s1, c1 = math.sin(q1), math.cos(q1)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    s2, c2 = math.sin(q2), math.cos(q2)
    H1 = ((m1 * (a1 * a1 - a1 * Lx * s1 + a1 * Ly * c1)
           + m2 * (a2 * a2 + l1 * l1 - l1 * Lx * s1 + l1 * Ly * c1 - a2 * Lx * s12 + a2 * Ly * c12
                   + 2.0 * l1 * a2 * c2)
           + J1 + J2) * ddqb
          + (m1 * (a1 * Lx * c1 + a1 * Ly * s1)
             + m2 * (l1 * Lx * c1 + l1 * Ly * s1 + a2 * Lx * c12 + a2 * Ly * s12)) * dqb * dqb
          - 2.0 * m2 * a2 * l1 * s2 * dqb * dq2)
    H2 = ((m2 * (a2 * a2 + a2 * l1 * c2 - a2 * Lx * s12 + a2 * Ly * c12) + J2) * ddqb
          + m2 * (a2 * l1 * s2 + a2 * Lx * c12 + a2 * Ly * s12) * dqb * dqb
          + 2.0 * m2 * a2 * l1 * s2 * dqb * dq1)
    return H1, H2


@nb.njit(**_JIT)
def k_forward(p, q1, q2, dq1, dq2, qb, dqb, ddqb, tau1, tau2):
    """q̈ = M⁻¹(τ − C q̇ − D q̇ − G − H) [2.1] [rad/s²]."""
    M11, M12, M22 = k_mass(p, q2)
    c1, c2 = k_coriolis(p, q2, dq1, dq2)
    g1, g2 = k_gravity(p, q1, q2, qb)
    h1, h2 = k_base(p, q1, q2, dq1, dq2, dqb, ddqb)
    b1 = tau1 - c1 - p[8] * dq1 - g1 - h1
    b2 = tau2 - c2 - p[9] * dq2 - g2 - h2
    det = M11 * M22 - M12 * M12
    return (M22 * b1 - M12 * b2) / det, (M11 * b2 - M12 * b1) / det


# ---------------------------------------------------------------- array wrappers (analysis, tests)
def mass_matrix(p: RigParams, q) -> np.ndarray:
    """M(q) [2.2] as a 2×2 array [kg m²]."""
    M11, M12, M22 = k_mass(p.packed(), float(q[1]))
    return np.array([[M11, M12], [M12, M22]])


def coriolis(p: RigParams, q, dq) -> np.ndarray:
    """C(q, q̇) q̇ [2.3] [N m]."""
    return np.array(k_coriolis(p.packed(), float(q[1]), float(dq[0]), float(dq[1])))


def damping(p: RigParams) -> np.ndarray:
    """D = diag(D1, D2) [2.4] [N m s]."""
    return np.diag([p.D1, p.D2])


def gravity(p: RigParams, q, qb: float) -> np.ndarray:
    """G(q, qb) [2.5] [N m]."""
    return np.array(k_gravity(p.packed(), float(q[0]), float(q[1]), float(qb)))


def base_coupling(p: RigParams, q, dq, dqb: float, ddqb: float) -> np.ndarray:
    """H(q, q̇, q̇b, q̈b) [2.6] [N m]."""
    return np.array(k_base(p.packed(), float(q[0]), float(q[1]), float(dq[0]), float(dq[1]),
                           float(dqb), float(ddqb)))


def forward_dynamics(p: RigParams, q, dq, qb, dqb, ddqb, tau) -> np.ndarray:
    """q̈ from [2.1] [rad/s²]."""
    return np.array(k_forward(p.packed(), float(q[0]), float(q[1]), float(dq[0]), float(dq[1]),
                              float(qb), float(dqb), float(ddqb), float(tau[0]), float(tau[1])))


def kinetic_energy(p: RigParams, q, dq) -> float:
    """½ q̇ᵀ M(q) q̇ [J] (relative to the base; equals the total kinetic energy when the base is at rest)."""
    dq = np.asarray(dq, dtype=float)
    return 0.5 * float(dq @ mass_matrix(p, q) @ dq)


def potential_energy(p: RigParams, q, qb: float) -> float:
    """Gravitational potential of both links [J] (Y up, root at R(qb)[Lx, Ly]); ∂V/∂q = G [2.5]."""
    th1 = qb + q[0]
    th12 = th1 + q[1]
    y0 = math.sin(qb) * p.Lx + math.cos(qb) * p.Ly
    y1 = y0 + p.a1 * math.cos(th1)
    y2 = y0 + p.l1 * math.cos(th1) + p.a2 * math.cos(th12)
    return p.g * (p.m1 * y1 + p.m2 * y2)
