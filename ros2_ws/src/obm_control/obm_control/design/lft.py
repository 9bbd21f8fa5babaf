"""Linear fractional transformations and the extended matrix polytope (spec §7.2).

Conventions (Zhou–Doyle–Glover):

* lower LFT  ``F_l(M, K) = M11 + M12 K (I − M22 K)⁻¹ M21``
* upper LFT  ``F_u(M, Δ) = M22 + M21 Δ (I − M11 Δ)⁻¹ M12``
* Redheffer star product ``S(P, Q)``: P's lower channel is closed by Q's upper
  channel, so that ``F_u(S(P, Q), Δ) = F_u(Q, F_u(P, Δ))`` and
  ``F_l(S(P, Q), K) = F_l(P, F_l(Q, K))``  [4.25].

A partition is given by the size of the (1, 1) block: ``p1`` rows, ``m1`` columns.
The functions work for real or complex matrices (frequency-response samples).

The polytope part implements Theorem 4.4 ([4.17]–[4.24]) and Corollary 4.1 in
general form: l vertices X_i ∈ R^{n×m}.
"""
from __future__ import annotations

import control
import numpy as np


def _blocks(M: np.ndarray, p1: int, m1: int):
    M = np.asarray(M)
    return M[:p1, :m1], M[:p1, m1:], M[p1:, :m1], M[p1:, m1:]


def lft_lower(M: np.ndarray, K: np.ndarray, p1: int, m1: int) -> np.ndarray:
    """Lower LFT F_l(M, K) = M11 + M12 K (I − M22 K)⁻¹ M21.

    Parameters
    ----------
    M : (p1 + p2, m1 + m2) array
    K : (m2, p2) array
    p1, m1 : int
        Size of M11.
    """
    M11, M12, M21, M22 = _blocks(M, p1, m1)
    K = np.atleast_2d(K)
    X = np.linalg.solve(np.eye(M22.shape[0]) - M22 @ K, M21)
    return M11 + M12 @ K @ X


def lft_upper(M: np.ndarray, D: np.ndarray, p1: int, m1: int) -> np.ndarray:
    """Upper LFT F_u(M, Δ) = M22 + M21 Δ (I − M11 Δ)⁻¹ M12 [4.17].

    Parameters
    ----------
    M : array, partitioned with M11 of size (p1, m1)
    D : (m1, p1) array, the perturbation Δ
    """
    M11, M12, M21, M22 = _blocks(M, p1, m1)
    D = np.atleast_2d(D)
    X = np.linalg.solve(np.eye(p1) - M11 @ D, M12)
    return M22 + M21 @ D @ X


def star(P: np.ndarray, Q: np.ndarray, p_dims: tuple[int, int],
         q_dims: tuple[int, int]) -> tuple[np.ndarray, tuple[int, int]]:
    """Redheffer star product S(P, Q) [4.25].

    P's lower channel (P22: outputs → Q's upper inputs) is connected to Q's upper
    channel (Q11).  Requires rows(P22) = cols(Q11) and cols(P22) = rows(Q11).

    Parameters
    ----------
    P, Q : arrays
    p_dims, q_dims : (p1, m1)
        Size of the (1, 1) block of P and of Q.

    Returns
    -------
    S : array
        [[P11 + P12 Q11 (I − P22 Q11)⁻¹ P21, P12 (I − Q11 P22)⁻¹ Q12],
         [Q21 (I − P22 Q11)⁻¹ P21,          Q22 + Q21 P22 (I − Q11 P22)⁻¹ Q12]]
    dims : (p1, m1)
        Partition of S: (rows of P11, cols of P11).
    """
    P11, P12, P21, P22 = _blocks(P, *p_dims)
    Q11, Q12, Q21, Q22 = _blocks(Q, *q_dims)
    if P22.shape != (Q11.shape[1], Q11.shape[0]):
        raise ValueError(f"star product: P22 is {P22.shape}, Q11 is {Q11.shape}")
    A = np.linalg.inv(np.eye(P22.shape[0]) - P22 @ Q11)
    B = np.linalg.inv(np.eye(Q11.shape[0]) - Q11 @ P22)
    S = np.block([[P11 + P12 @ Q11 @ A @ P21, P12 @ B @ Q12],
                  [Q21 @ A @ P21, Q22 + Q21 @ P22 @ B @ Q12]])
    return S, (P11.shape[0], P11.shape[1])


def lft_lower_ss(P: control.StateSpace, K: control.StateSpace, nmeas: int,
                 ncon: int) -> control.StateSpace:
    """State-space lower LFT F_l(P, K) for the standard H∞ loop (u = K y).

    The last ``nmeas`` outputs of P are measurements y, the last ``ncon`` inputs
    are controls u.  Closed-loop state [x_P, x_K].  Handles D22 ≠ 0 and Dk ≠ 0.
    """
    A, B, C, D = (np.asarray(X, float) for X in (P.A, P.B, P.C, P.D))
    nz, nw = C.shape[0] - nmeas, B.shape[1] - ncon
    B1, B2 = B[:, :nw], B[:, nw:]
    C1, C2 = C[:nz], C[nz:]
    D11, D12, D21, D22 = D[:nz, :nw], D[:nz, nw:], D[nz:, :nw], D[nz:, nw:]
    Ak, Bk, Ck, Dk = (np.atleast_2d(np.asarray(X, float)) for X in (K.A, K.B, K.C, K.D))
    nk = Ak.shape[0]
    Bk, Ck = Bk.reshape(nk, nmeas), Ck.reshape(ncon, nk)
    # u = Dk y + Ck xk,  y = C2 x + D21 w + D22 u  ->  (I − D22 Dk) y = C2 x + D22 Ck xk + D21 w
    E = np.linalg.inv(np.eye(nmeas) - D22 @ Dk)
    Yx, Yk, Yw = E @ C2, E @ D22 @ Ck, E @ D21
    Ux, Uk, Uw = Dk @ Yx, Dk @ Yk + Ck, Dk @ Yw
    Acl = np.block([[A + B2 @ Ux, B2 @ Uk], [Bk @ Yx, Ak + Bk @ Yk]])
    Bcl = np.vstack([B1 + B2 @ Uw, Bk @ Yw])
    Ccl = np.hstack([C1 + D12 @ Ux, D12 @ Uk])
    Dcl = D11 + D12 @ Uw
    return control.ss(Acl, Bcl, Ccl, Dcl)


# --------------------------------------------------------------------------------------
# Extended matrix polytope, Theorem 4.4 / Corollary 4.1
# --------------------------------------------------------------------------------------

def polytope_psi1(X: list[np.ndarray]) -> np.ndarray:
    """Ψ1 ∈ R^{n(l+1) × (nl+m)} of Theorem 4.4 [4.18].

    Block rows: [0 … 0 | X1 − X2], [I 0 … 0 | X2 − X3], …, [0 … I 0 | X_l],
    [0 … 0 I | 0].  ``F_u(Ψ1, Ξ) = ξ_l Σ ν_k X_k`` with Ξ = blockdiag(ξ_i I_n) and
    ν_k = (1 − ξ_{k−1}) Π_{j=k}^{l−1} ξ_j [4.21]–[4.23].  Partition (nl, nl).
    """
    X = [np.atleast_2d(np.asarray(x, float)) for x in X]
    l = len(X)
    n, m = X[0].shape
    if l < 1 or any(x.shape != (n, m) for x in X):
        raise ValueError("polytope vertices must be l ≥ 1 matrices of equal shape")
    psi = np.zeros((n * (l + 1), n * l + m))
    for k in range(l):  # right column: X_k − X_{k+1}, last X_l
        psi[k * n:(k + 1) * n, n * l:] = X[k] - X[k + 1] if k < l - 1 else X[k]
    for k in range(1, l + 1):  # sub-diagonal identities
        psi[k * n:(k + 1) * n, (k - 1) * n:k * n] = np.eye(n)
    return psi


def polytope_psi2(n: int, l: int, extended: bool = True) -> np.ndarray:
    """Ψ2 ∈ R^{2nl × 2nl} mapping |δ_i| ≤ 1 onto ξ_i [4.19], [4.24].

    Extended (Theorem 4.4): ξ_i = (1 + δ_i)/2 for i < l, ξ_l = δ_l ∈ [−1, 1].
    Conventional (Corollary 4.1, ``extended=False``): ξ_i = (1 + δ_i)/2 for all i.
    Partition (nl, nl).
    """
    nl = n * l
    psi = np.zeros((2 * nl, 2 * nl))
    psi[:nl, nl:] = np.eye(nl)
    psi[nl:, :nl] = np.eye(nl)
    half = nl - n if extended else nl
    psi[nl:nl + half, :half] *= 0.5
    psi[nl:nl + half, nl:nl + half] = 0.5 * np.eye(half)
    return psi


def polytope_lft(X: list[np.ndarray], extended: bool = True) -> tuple[np.ndarray, tuple[int, int]]:
    """S(Ψ2, Ψ1) with F_u(S(Ψ2, Ψ1), Δ) ∈ polytope, Δ = blockdiag(δ_i I_n) [4.17].

    Returns the matrix and its partition (nl, nl).
    """
    X = [np.atleast_2d(np.asarray(x, float)) for x in X]
    n, l = X[0].shape[0], len(X)
    return star(polytope_psi2(n, l, extended), polytope_psi1(X), (n * l, n * l), (n * l, n * l))


def delta_block(deltas, n: int) -> np.ndarray:
    """Δ = blockdiag(δ_1 I_n, …, δ_l I_n) [4.17]."""
    return np.kron(np.diag(np.asarray(deltas, float)), np.eye(n))


def xi_to_nu(xi) -> np.ndarray:
    """ν_1…ν_{l+1} from the independent ξ_1…ξ_l [4.21]–[4.22] (ξ_0 = 0, ν_{l+1} = ξ_l)."""
    xi = np.asarray(xi, float)
    l = xi.size
    xi_ext = np.concatenate([[0.0], xi])  # xi_ext[k] = ξ_k
    nu = np.empty(l + 1)
    for k in range(1, l + 1):
        nu[k - 1] = (1.0 - xi_ext[k - 1]) * np.prod(xi_ext[k:l])  # Π_{j=k}^{l-1} ξ_j
    nu[l] = xi[l - 1]
    return nu


def nu_to_xi(nu) -> np.ndarray:
    """Inverse of [4.21]: ξ_j = Σ_{k≤j} ν_k / Σ_{k≤j+1} ν_k for j < l, ξ_l = ν_{l+1}.

    (0/0, which occurs only when ν_1 = … = ν_{j+1} = 0, is resolved as ξ_j = 0.)
    """
    nu = np.asarray(nu, float)
    l = nu.size - 1
    c = np.cumsum(nu[:l])
    xi = np.empty(l)
    for j in range(1, l):
        xi[j - 1] = c[j - 1] / c[j] if c[j] > 0 else 0.0
    xi[l - 1] = nu[l]
    return xi


def xi_to_delta(xi, extended: bool = True) -> np.ndarray:
    """δ with F_u(Ψ2, Δ) = Ξ: δ_i = 2ξ_i − 1 (ξ_l = δ_l for the extended polytope) [4.24]."""
    d = 2.0 * np.asarray(xi, float) - 1.0
    if extended:
        d[-1] = xi[-1]
    return d


def polytope_point(X: list[np.ndarray], nu) -> np.ndarray:
    """ΔX = ν_{l+1} Σ_i ν_i X_i (extended matrix polytope [4.12])."""
    nu = np.asarray(nu, float)
    return nu[-1] * sum(v * np.asarray(x, float) for v, x in zip(nu[:-1], X))
