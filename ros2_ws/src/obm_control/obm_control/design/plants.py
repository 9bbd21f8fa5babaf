"""Virtual linear plant and generalized plants of the H∞ designs (spec §7.1, §7.4).

Signal conventions (per joint, SISO configurations 1 and 2):

* exogenous inputs: w1 = −r (reference, sign as in [4.69]) and, for configuration 2,
  the unweighted noise n′ with n = wn·n′;
* performance outputs: z1 = ws·(−e) with −e = q − r (+ n), z2 = wu·ū;
* measurement: y = q − r (+ n); the synthesised controller closes ū = K_h y.

The design files store the *error-feedback* controller K = −K_h (ū = K e, e = r − q),
so that S = (1 + P K)⁻¹ as in the spec (§7.6); see :mod:`.synthesis`.
"""
from __future__ import annotations

import control
import numpy as np

from . import weights as W
from .inertia import phi_prime

#: linear state feedback gains F = [F1, F2] [4.62]
F_DEFAULT = (66.0, 24.0)


def virtual_plant(F=F_DEFAULT) -> control.StateSpace:
    """Per-joint virtual linear plant [4.62]: ẋ = [[0, 1], [−F1, −F2]] x + [0, 1]ᵀ ū, y = q.

    Transfer function P(s) = 1/(s² + F2 s + F1).
    """
    F1, F2 = map(float, F)
    return control.ss([[0.0, 1.0], [-F1, -F2]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])


def sigma1(F=F_DEFAULT) -> control.StateSpace:
    """System configuration 1, Σ1 [4.69]: inputs [−r, ū], outputs [−e, ū, y]."""
    P = virtual_plant(F)
    B = np.hstack([np.zeros((2, 1)), P.B])
    C = np.vstack([P.C, np.zeros((1, 2)), P.C])
    D = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    return control.ss(P.A, B, C, D)


def sigma2(F=F_DEFAULT) -> control.StateSpace:
    """System configuration 2, Σ2 [4.71]: inputs [−r, n, ū], outputs [−e, ū, y] (n on −e and y)."""
    P = virtual_plant(F)
    B = np.hstack([np.zeros((2, 2)), P.B])
    C = np.vstack([P.C, np.zeros((1, 2)), P.C])
    D = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 0.0]])
    return control.ss(P.A, B, C, D)


def paug1(model: str, F=F_DEFAULT) -> control.StateSpace:
    """Paug1 = diag(ws, wu, 1)·Σ1 [4.70] (S/KS mixed sensitivity); inputs [−r, ū], outputs [z1, z2, y]."""
    out_w = control.append(W.ws_for_model(model), W.wu(), control.ss([], [], [], [[1.0]]))
    return out_w * sigma1(F)


def paug2(model: str, F=F_DEFAULT) -> control.StateSpace:
    """Paug2 = diag(ws, wu, 1)·Σ2·diag(1, wn, 1) [4.72]–[4.73]; inputs [−r, n′, ū]."""
    one = control.ss([], [], [], [[1.0]])
    out_w = control.append(W.ws_for_model(model), W.wu(), one)
    in_w = control.append(one, W.wn(), one)
    return out_w * sigma2(F) * in_w


def uncertain_plant(dI1: np.ndarray, dI2: np.ndarray, F=F_DEFAULT) -> control.StateSpace:
    """P′ of [4.75]: state [q1, q2, q̇1, q̇2], inputs [w (4), u (2)], outputs [z (4), q (2)].

    With w = Δ_I z, F_u(P′, Δ_I) is the MIMO virtual plant q̈ = (I + ΔI)⁻¹(u − F1 q − F2 q̇).
    """
    F1, F2 = map(float, F)
    Pp = phi_prime(dI1, dI2)
    P11, P12, P21, P22 = Pp[:4, :4], Pp[:4, 4:], Pp[4:, :4], Pp[4:, 4:]
    Z2, I2 = np.zeros((2, 2)), np.eye(2)
    A = np.block([[Z2, I2], [-F1 * P22, -F2 * P22]])
    B = np.block([[np.zeros((2, 4)), Z2], [P21, P22]])
    C = np.block([[-F1 * P12, -F2 * P12], [I2, Z2]])
    D = np.block([[P11, P12], [np.zeros((2, 4)), Z2]])
    return control.ss(A, B, C, D)


def _sigma_b(dI1, dI2, F, with_noise: bool) -> control.StateSpace:
    """Σ1b [4.76] / Σ2b [4.78]: inputs [w, −r, (n), u], outputs [z, −e, u, y]."""
    Pu = uncertain_plant(dI1, dI2, F)
    A, B, C, D = Pu.A, Pu.B, Pu.C, Pu.D
    Bw, Bu = B[:, :4], B[:, 4:]
    Cz, Cq = C[:4], C[4:]
    Dzw, Dzu = D[:4, :4], D[:4, 4:]
    I2, Z = np.eye(2), np.zeros
    ext = [I2, I2] if with_noise else [I2]          # −r (and n) enter −e and y
    nx = len(ext) * 2
    Bn = np.hstack([Bw, Z((4, nx)), Bu])
    Cn = np.vstack([Cz, Cq, Z((2, 4)), Cq])
    Dn = np.block([[Dzw, Z((4, nx)), Dzu],
                   [Z((2, 4)), np.hstack(ext), Z((2, 2))],
                   [Z((2, 4)), Z((2, nx)), I2],
                   [Z((2, 4)), np.hstack(ext), Z((2, 2))]])
    return control.ss(A, Bn, Cn, Dn)


def _identity(n: int) -> control.StateSpace:
    return control.ss([], [], [], np.eye(n))


def paug1b(model: str, dI1: np.ndarray, dI2: np.ndarray, F=F_DEFAULT) -> control.StateSpace:
    """Paug1b = blockdiag(I4, Ws, Wu)·Σ1b [4.76]–[4.77].

    Inputs [w (4), −r (2), u (2)], outputs [z (4), Ws(−e) (2), Wu u (2), y (2)].
    """
    out_w = control.append(_identity(4), W.diag2(W.ws_for_model(model)), W.diag2(W.wu()), _identity(2))
    return out_w * _sigma_b(dI1, dI2, F, with_noise=False)


def paug2b(model: str, dI1: np.ndarray, dI2: np.ndarray, F=F_DEFAULT) -> control.StateSpace:
    """Paug2b = blockdiag(I4, Ws, Wu)·Σ2b·blockdiag(I6, Wn, I2) [4.78]–[4.80].

    Inputs [w (4), −r (2), n′ (2), u (2)]; the spec prints blockdiag(I6, Wn) and omits the
    identity on the control input u (as in the SISO diag(1, wn, 1) of [4.73]).
    """
    out_w = control.append(_identity(4), W.diag2(W.ws_for_model(model)), W.diag2(W.wu()), _identity(2))
    in_w = control.append(_identity(6), W.diag2(W.wn()), _identity(2))
    return out_w * _sigma_b(dI1, dI2, F, with_noise=True) * in_w
