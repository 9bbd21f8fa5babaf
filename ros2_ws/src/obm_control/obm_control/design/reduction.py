"""Controller order reduction by balanced truncation (spec §7.5).

For a stable K with Hankel singular values σ_1 ≥ … ≥ σ_n, the balanced truncation K_r of
order r satisfies the a-priori bound  ‖K − K_r‖∞ ≤ 2 Σ_{i>r} σ_i  (Glover / Enns).
Implementation: slycot ``ab09ad`` (square-root balanced truncation, no equilibration); the
bound and the achieved error (exact H∞ norm of K − K_r by ``ab13dd``) are both returned.
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import slycot

from .synthesis import hinf_norm


@dataclass
class Reduction:
    """Result of :func:`balanced_truncation`."""

    Kr: control.StateSpace
    hsv: np.ndarray
    order: int
    bound: float
    error: float

    def as_dict(self) -> dict:
        return {"order": self.order, "hankel_singular_values": self.hsv.tolist(),
                "apriori_bound_2sum_discarded": self.bound, "hinf_error": self.error}


def hankel_singular_values(K: control.StateSpace) -> np.ndarray:
    """Hankel singular values of a stable continuous system (decreasing)."""
    return balanced_truncation(K, K.nstates).hsv


def balanced_truncation(K: control.StateSpace, order: int) -> Reduction:
    """Balanced truncation of a stable continuous system to ``order`` states.

    Raises ValueError if K is not asymptotically stable (the bound needs a stable K).
    """
    A, B, C, D = (np.asarray(X, float) for X in (K.A, K.B, K.C, K.D))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if n and np.max(np.linalg.eigvals(A).real) >= 0:
        raise ValueError("balanced truncation needs an asymptotically stable system")
    order = int(min(order, n))
    nr, Ar, Br, Cr, hsv = slycot.ab09ad("C", "B", "N", n, m, p, A, B, C, nr=order, tol=0.0)
    Kr = control.ss(Ar[:nr, :nr], Br[:nr], Cr[:, :nr], D)
    hsv = np.asarray(hsv, float)
    bound = float(2.0 * np.sum(hsv[nr:]))
    err = hinf_norm(K - Kr)[0] if nr < n else 0.0
    return Reduction(Kr, hsv, int(nr), bound, float(err))
