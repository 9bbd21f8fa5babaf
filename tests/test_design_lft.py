"""LFTs, Redheffer star product and the extended matrix polytope (Theorem 4.4, Corollary 4.1)."""
import control
import numpy as np
import pytest

from obm_control.design import lft

RNG = np.random.default_rng(20260)


def rand(*shape, cplx=False):
    M = RNG.standard_normal(shape)
    return M + 1j * RNG.standard_normal(shape) if cplx else M


def solve_loop_lower(M, K, p1, m1):
    """F_l by solving the loop equations z = M11 w + M12 u, y = M21 w + M22 u, u = K y for w = I."""
    p2 = M.shape[0] - p1
    # unknowns [z (p1×m1), y (p2×m1)] stacked; u = K y
    M11, M12, M21, M22 = M[:p1, :m1], M[:p1, m1:], M[p1:, :m1], M[p1:, m1:]
    A = np.block([[np.eye(p1), -M12 @ K], [np.zeros((p2, p1)), np.eye(p2) - M22 @ K]])
    sol = np.linalg.solve(A, np.vstack([M11, M21]))
    return sol[:p1]


@pytest.mark.parametrize("cplx", [False, True])
def test_lower_and_upper_lft_against_loop_equations(cplx):
    for _ in range(20):
        p1, m1, p2, m2 = RNG.integers(1, 4, size=4)
        M = rand(p1 + p2, m1 + m2, cplx=cplx)
        K = 0.3 * rand(m2, p2, cplx=cplx)
        np.testing.assert_allclose(lft.lft_lower(M, K, p1, m1), solve_loop_lower(M, K, p1, m1), atol=1e-12)
        # F_u(M, Δ) is F_l of the block-swapped matrix
        D = 0.3 * rand(m1, p1, cplx=cplx)
        Msw = np.block([[M[p1:, m1:], M[p1:, :m1]], [M[:p1, m1:], M[:p1, :m1]]])
        np.testing.assert_allclose(lft.lft_upper(M, D, p1, m1), solve_loop_lower(Msw, D, p2, m2), atol=1e-12)


def test_star_product_composes_lfts():
    for _ in range(20):
        a1, b1, a2, b2, c1, d1 = RNG.integers(1, 4, size=6)
        # P: upper (a1 × b1), lower outputs a2, inputs b2; Q: upper (b2 × a2) so that it closes P's lower
        P = 0.5 * rand(a1 + a2, b1 + b2, cplx=True)
        Q = 0.5 * rand(b2 + c1, a2 + d1, cplx=True)
        S, dims = lft.star(P, Q, (a1, b1), (b2, a2))
        assert S.shape == (a1 + c1, b1 + d1) and dims == (a1, b1)
        K = 0.4 * rand(d1, c1, cplx=True)
        D = 0.4 * rand(b1, a1, cplx=True)
        np.testing.assert_allclose(lft.lft_lower(S, K, a1, b1),
                                   lft.lft_lower(P, lft.lft_lower(Q, K, b2, a2), a1, b1), atol=1e-11)
        np.testing.assert_allclose(lft.lft_upper(S, D, a1, b1),
                                   lft.lft_upper(Q, lft.lft_upper(P, D, a1, b1), b2, a2), atol=1e-11)
    with pytest.raises(ValueError):
        lft.star(np.eye(3), np.eye(3), (1, 1), (1, 2))


def random_stable_ss(n, m, p):
    A = RNG.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 1.0) * np.eye(n)
    return control.ss(A, RNG.standard_normal((n, m)), RNG.standard_normal((p, n)), RNG.standard_normal((p, m)))


def test_state_space_lower_lft_matches_pointwise():
    for _ in range(5):
        P = random_stable_ss(4, 3, 3)          # 2 exogenous + 1 control, 2 performance + 1 measurement
        K = random_stable_ss(2, 1, 1)
        K = control.ss(K.A, K.B, K.C, 0.2 * K.D)
        cl = lft.lft_lower_ss(P, K, nmeas=1, ncon=1)
        for w in (0.1, 1.0, 7.0):
            Pj, Kj = np.asarray(P(1j * w)), np.atleast_2d(np.asarray(K(1j * w)))
            np.testing.assert_allclose(np.asarray(cl(1j * w)), lft.lft_lower(Pj, Kj, 2, 2), atol=1e-10)


def member_of_extended_polytope(Y, X):
    """Independent membership test: Y = Σ c_i X_i, then ν_{l+1} = Σ c, ν = c/Σc (needs generic X)."""
    A = np.column_stack([x.ravel() for x in X])
    c, *_ = np.linalg.lstsq(A, Y.ravel(), rcond=None)
    resid = np.linalg.norm(A @ c - Y.ravel())
    s = c.sum()
    if abs(s) < 1e-12:
        return resid < 1e-10 and np.allclose(c, 0, atol=1e-10)
    nu = c / s
    return resid < 1e-10 and np.all(nu >= -1e-10) and abs(s) <= 1 + 1e-10


@pytest.mark.parametrize("l", [1, 2, 3, 4])
@pytest.mark.parametrize("n,m", [(2, 2), (2, 3), (3, 2)])
def test_theorem_4_4_identity_and_coverage(l, n, m):
    X = [rand(n, m) for _ in range(l)]
    S, dims = lft.polytope_lft(X)
    assert S.shape == (n * l + n, n * l + m)
    assert dims == (n * l, n * l)
    # random admissible ν -> δ -> point
    for _ in range(25):
        nu = RNG.dirichlet(np.ones(l))
        nu = np.append(nu, RNG.uniform(-1, 1))
        d = lft.xi_to_delta(lft.nu_to_xi(nu))
        assert np.all(np.abs(d) <= 1 + 1e-12)
        got = lft.lft_upper(S, lft.delta_block(d, n), *dims)
        np.testing.assert_allclose(got, lft.polytope_point(X, nu), atol=1e-12)
    # the two extreme cases of the proof: vertices (ν = e_k) with ν_{l+1} = ±1, and the origin ν_{l+1} = 0
    for k in range(l):
        for sgn in (-1.0, 1.0):
            nu = np.zeros(l + 1)
            nu[k], nu[l] = 1.0, sgn
            d = lft.xi_to_delta(lft.nu_to_xi(nu))
            np.testing.assert_allclose(lft.lft_upper(S, lft.delta_block(d, n), *dims), sgn * X[k], atol=1e-12)
    # degenerate cases of the reparametrisation [4.21]: the origin (ν_{l+1} = 0, any ν) and
    # leading ν's zero (0/0 in ξ_j = Σ_{k≤j} ν_k / Σ_{k≤j+1} ν_k)
    nu = np.append(RNG.dirichlet(np.ones(l)), 0.0)
    d = lft.xi_to_delta(lft.nu_to_xi(nu))
    np.testing.assert_allclose(lft.lft_upper(S, lft.delta_block(d, n), *dims), 0.0, atol=1e-14)
    if l >= 2:
        nu = np.zeros(l + 1)
        nu[l - 1], nu[l - 2], nu[l] = 0.3, 0.7, -0.6
        d = lft.xi_to_delta(lft.nu_to_xi(nu))
        np.testing.assert_allclose(lft.lft_upper(S, lft.delta_block(d, n), *dims),
                                   -0.6 * (0.3 * X[l - 1] + 0.7 * X[l - 2]), atol=1e-12)
    # every δ in the unit box (corners included) gives a point of the set
    corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * l)).reshape(l, -1).T
    for d in np.vstack([corners, RNG.uniform(-1, 1, size=(40, l))]):
        Y = lft.lft_upper(S, lft.delta_block(d, n), *dims)
        if n * m >= l:
            assert member_of_extended_polytope(Y, X)
        nu = lft.xi_to_nu(np.where(np.arange(l) < l - 1, (1 + d) / 2, d))
        np.testing.assert_allclose(Y, lft.polytope_point(X, nu), atol=1e-12)


@pytest.mark.parametrize("l", [1, 2, 3])
def test_corollary_4_1_conventional_polytope(l):
    n, m = 2, 3
    X = [rand(n, m) for _ in range(l)]
    S, dims = lft.polytope_lft(X, extended=False)
    for _ in range(25):
        lam = RNG.dirichlet(np.ones(l + 1))[:l]          # λ_i ≥ 0, Σ λ ≤ 1
        nu = np.append(lam / lam.sum(), lam.sum())
        d = lft.xi_to_delta(lft.nu_to_xi(nu), extended=False)
        got = lft.lft_upper(S, lft.delta_block(d, n), *dims)
        np.testing.assert_allclose(got, sum(a * x for a, x in zip(lam, X)), atol=1e-12)
    A = np.column_stack([x.ravel() for x in X])
    for d in RNG.uniform(-1, 1, size=(40, l)):
        Y = lft.lft_upper(S, lft.delta_block(d, n), *dims)
        c, *_ = np.linalg.lstsq(A, Y.ravel(), rcond=None)
        assert np.linalg.norm(A @ c - Y.ravel()) < 1e-10
        assert np.all(c >= -1e-12) and c.sum() <= 1 + 1e-12


def test_l2_matches_printed_4_54():
    X1, X2 = rand(2, 2), rand(2, 2)
    S, _ = lft.polytope_lft([X1, X2])
    Z, I = np.zeros((2, 2)), np.eye(2)
    printed = np.block([[Z, Z, X1 - X2], [0.5 * I, Z, 0.5 * (X1 + X2)], [Z, I, Z]])
    np.testing.assert_allclose(S, printed, atol=1e-14)


def test_xi_nu_maps_are_inverse():
    for l in (1, 2, 5):
        xi = RNG.uniform(0, 1, size=l)
        xi[-1] = RNG.uniform(-1, 1)
        nu = lft.xi_to_nu(xi)
        assert nu[:l].sum() == pytest.approx(1.0)
        assert np.all(nu[:l] >= 0)
        np.testing.assert_allclose(lft.nu_to_xi(nu), xi, atol=1e-12)
