"""Inertia-uncertainty model of the H∞ design (spec §7.1–§7.2, [4.41]–[4.57], [4.74]).

The nonlinear state feedback [4.32] leaves (I + ΔI(q)) q̈ = u + d with

    ΔI(q) = M_n⁻¹(q) (M(q) − M_n(q)) = Δm2 · M_n⁻¹(q) M′(q)                     [4.41]

which is covered by the two-vertex extended polytope ΔI ≈ ν3 (ν1 ΔI1 + ν2 ΔI2)
[4.42], ΔI1 = ΔI(width 10 mm, q2 = 0°), ΔI2 = ΔI(width 10 mm, q2 = 180°).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from obm_plant.dynamics import mass_matrix
from obm_plant.params import RigParams, with_payload

from .lft import polytope_lft

#: payload widths (mm) and q2 range spanned by the uncertainty set (spec §7.2)
WIDTHS_MM = tuple(float(w) for w in range(11))
Q2_RANGE = (0.0, np.pi)


def delta_inertia(nominal: RigParams, width_mm: float, q2: float) -> np.ndarray:
    """ΔI(q) = M_n⁻¹(q)(M(q) − M_n(q)) [4.41] for payload ``width_mm`` (depends on q2 only)."""
    return _delta_inertia(nominal, with_payload(nominal, width_mm), q2)


def _delta_inertia(nominal: RigParams, payload: RigParams, q2: float) -> np.ndarray:
    q = (0.0, q2)
    Mn = mass_matrix(nominal, q)
    return np.linalg.solve(Mn, mass_matrix(payload, q) - Mn)


def vertex_matrices(nominal: RigParams, width_mm: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """ΔI1 = ΔI(width, q2 = 0°), ΔI2 = ΔI(width, q2 = 180°) of [4.42]."""
    return delta_inertia(nominal, width_mm, 0.0), delta_inertia(nominal, width_mm, np.pi)


def vec(X: np.ndarray) -> np.ndarray:
    """vec(X) = [X11, X12, X21, X22]ᵀ (row-major, spec §7.2)."""
    return np.asarray(X, float).reshape(-1)


@dataclass(frozen=True)
class InertiaUncertainty:
    """Result of :func:`inertia_uncertainty` (spec §7.2, Table 4.1, [4.48]–[4.50])."""

    dI1: np.ndarray
    dI2: np.ndarray
    eps1: float
    eps2: float
    ranges: dict  # {"dI11": (min, max), ...}
    widths_mm: tuple
    n_q2: int

    def as_dict(self) -> dict:
        return {"dI1": self.dI1.tolist(), "dI2": self.dI2.tolist(), "eps1": self.eps1,
                "eps2": self.eps2, "dI_range": {k: list(v) for k, v in self.ranges.items()}}


def inertia_uncertainty(nominal: RigParams, widths_mm=WIDTHS_MM, n_q2: int = 181) -> InertiaUncertainty:
    """ΔI set over widths × q2 ∈ [0°, 180°], its polytope fit quality and entry ranges.

    Each dI = vec ΔI(q) is projected orthogonally onto span{vec ΔI1, vec ΔI2}
    [4.48]; ε1 = max‖dI − dI*‖ / max‖dI‖ [4.49], ε2 = max σ̄(vec⁻¹(dI − dI*)) [4.50].

    Parameters
    ----------
    nominal : RigParams
        Nominal (5 mm) parameters.
    widths_mm : sequence of float
        Payload widths of the set (default 0, 1, …, 10 mm).
    n_q2 : int
        Number of q2 grid points on [0, π] (default 1° spacing).
    """
    dI1, dI2 = vertex_matrices(nominal, max(widths_mm))
    q2 = np.linspace(*Q2_RANGE, n_q2)
    payloads = [with_payload(nominal, w) for w in widths_mm]
    dI = np.array([[vec(_delta_inertia(nominal, pw, x)) for x in q2] for pw in payloads]).reshape(-1, 4)
    V = np.column_stack([vec(dI1), vec(dI2)])
    Q, _ = np.linalg.qr(V)
    resid = dI - (dI @ Q) @ Q.T
    eps1 = float(np.max(np.linalg.norm(resid, axis=1)) / np.max(np.linalg.norm(dI, axis=1)))
    eps2 = float(max(np.linalg.norm(r.reshape(2, 2), 2) for r in resid))
    names = ("dI11", "dI12", "dI21", "dI22")
    ranges = {k: (float(dI[:, i].min()), float(dI[:, i].max())) for i, k in enumerate(names)}
    return InertiaUncertainty(dI1, dI2, eps1, eps2, ranges, tuple(widths_mm), n_q2)


def phi(dI1: np.ndarray, dI2: np.ndarray) -> np.ndarray:
    """Φ with I + ΔI = F_u(Φ, Δ_I) [4.57]; partition (4, 4).

    Φ = [[0, 0, ΔI1 − ΔI2], [½ I2, 0, ½(ΔI1 + ΔI2)], [0, I2, I2]], i.e. S(Ψ2, Ψ1)
    of Theorem 4.4 for l = 2 [4.54] with I2 added to the (2, 2) block.
    """
    S, _ = polytope_lft([dI1, dI2], extended=True)
    S = S.copy()
    S[4:, 4:] += np.eye(2)
    return S


def phi_prime(dI1: np.ndarray, dI2: np.ndarray) -> np.ndarray:
    """Φ′ with (I + ΔI)⁻¹ = F_u(Φ′, Δ_I) [4.74]; partition (4, 4).

    Φ′ = [[Φ11 − Φ12 Φ22⁻¹ Φ21, −Φ12 Φ22⁻¹], [Φ22⁻¹ Φ21, Φ22⁻¹]] (inverse of an
    upper LFT), which for [4.57] is
    [[0, −(ΔI1−ΔI2), −(ΔI1−ΔI2)], [½ I2, −½(ΔI1+ΔI2), −½(ΔI1+ΔI2)], [0, I2, I2]].
    """
    P = phi(dI1, dI2)
    P11, P12, P21, P22 = P[:4, :4], P[:4, 4:], P[4:, :4], P[4:, 4:]
    P22i = np.linalg.inv(P22)
    return np.block([[P11 - P12 @ P22i @ P21, -P12 @ P22i], [P22i @ P21, P22i]])


def delta_I_block(delta1: float, delta2: float) -> np.ndarray:
    """Δ_I = blockdiag(δ1 I2, δ2 I2) [4.55]."""
    return np.diag([delta1, delta1, delta2, delta2]).astype(float)
