"""Kinematics of the rig (OBM_SPEC §1) and the inverse kinematics of §6 ([5.4]–[5.5]).

Positions are in the inertial frame O-XY (Y up) [m]; angles [rad].
"""
from __future__ import annotations

import math

import numpy as np

from .params import RigParams


def _u(theta):
    """u(θ) = R(θ)[0, 1]ᵀ = [−sin θ, cos θ]ᵀ."""
    return np.array([-np.sin(theta), np.cos(theta)])


def root_position(p: RigParams, qb):
    """Manipulator root p0 = R(qb)[Lx, Ly]ᵀ [m]."""
    c, s = np.cos(qb), np.sin(qb)
    return np.array([c * p.Lx - s * p.Ly, s * p.Lx + c * p.Ly])


def link_positions(p: RigParams, q, qb):
    """(p0, p1, pe, p2, pp): root, Link-1 CoM, elbow, Link-2 CoM, payload centre [m] (§1)."""
    p0 = root_position(p, qb)
    th1 = qb + q[0]
    th12 = th1 + q[1]
    p1 = p0 + p.a1 * _u(th1)
    pe = p0 + p.l1 * _u(th1)
    p2 = pe + p.a2 * _u(th12)
    pp = pe + p.l2 * _u(th12)
    return p0, p1, pe, p2, pp


def payload_position(p: RigParams, q, qb) -> np.ndarray:
    """Payload centre pp = pe + l2 u(qb + q1 + q2) [m] (the position-control point)."""
    return link_positions(p, q, qb)[4]


def inverse_kinematics(p: RigParams, x: float, y: float, qb: float) -> tuple[float, float]:
    """Joint angles (r1, r2) placing the payload centre at (x, y) [5.4]–[5.5] (elbow branch r2 ≥ 0).

    Uses atan2 throughout (spec §6 Note). Raises ``ValueError`` for an unreachable target.
    """
    L = math.hypot(p.Lx, p.Ly)
    beta = math.atan2(p.Ly, p.Lx)
    rbx = L * math.cos(qb + beta) - x
    rby = y - L * math.sin(qb + beta)
    psi = (rbx * rbx + rby * rby - p.l1**2 - p.l2**2) / (2.0 * p.l1 * p.l2)
    if abs(psi) > 1.0 + 1e-9:
        raise ValueError(f"target ({x:.4f}, {y:.4f}) m is outside the workspace (psi = {psi:.3f})")
    psi = min(1.0, max(-1.0, psi))      # the straight arm (q2 = 0) sits exactly on the boundary
    r2 = math.atan2(math.sqrt(1.0 - psi * psi), psi)
    r1 = math.atan2(rbx, rby) - math.atan2(p.l2 * math.sin(r2), p.l1 + p.l2 * math.cos(r2)) - qb
    return r1, r2
