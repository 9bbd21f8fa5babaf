"""μ bounds (obm_control.design.mu) on cases with known answers, and against the LMI."""
import numpy as np
import pytest

from obm_control.design import mu as MU


def _crandn(rng, *shape):
    return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)


def test_full_block_is_max_singular_value():
    rng = np.random.default_rng(0)
    M = _crandn(rng, 4, 3)
    st = [("f", 3, 4)]
    lb, ub, _ = MU.mu_bounds(M, st)
    s = np.linalg.norm(M, 2)
    assert ub == pytest.approx(s, rel=1e-10)
    assert lb == pytest.approx(s, rel=1e-8)


def test_scalar_blocks_of_triangular_matrix_give_max_diagonal():
    # det(I − M Δ) = Π (1 − m_ii δ_i) for upper-triangular M: μ = max |m_ii|
    rng = np.random.default_rng(1)
    M = np.triu(_crandn(rng, 3, 3))
    st = [("s", 1)] * 3
    lb, ub, _ = MU.mu_bounds(M, st)
    ref = np.max(np.abs(np.diag(M)))
    assert lb == pytest.approx(ref, rel=1e-8)
    assert ub == pytest.approx(ref, rel=2e-3)
    assert ub >= lb * (1 - 1e-12)


def test_repeated_scalar_on_rank_one_is_spectral_radius():
    rng = np.random.default_rng(2)
    u, v = _crandn(rng, 2), _crandn(rng, 2)
    M = np.outer(u, v.conj())
    st = [("s", 2)]
    lb, ub, _ = MU.mu_bounds(M, st)
    rho = np.max(np.abs(np.linalg.eigvals(M)))
    assert lb == pytest.approx(rho, rel=1e-8)
    assert ub == pytest.approx(rho, rel=1e-4)
    assert rho < np.linalg.norm(M, 2) * 0.99          # the case is not trivial (σ̄ > ρ)


def test_random_bracket_1b_structure():
    rng = np.random.default_rng(3)
    Ms = _crandn(rng, 20, 8, 6)
    st = MU.structure_1b()
    lb, ub, _ = MU.mu_bounds(Ms, st)
    sig = np.linalg.svd(Ms, compute_uv=False)[:, 0]
    assert np.all(lb <= ub * (1 + 1e-9))
    assert np.all(ub <= sig * (1 + 1e-12))
    assert np.mean(lb / ub) > 0.9                     # bracket is informative


def test_upper_bound_is_the_infimum_brute_force():
    # structure (δ, Δ_f) with scalar blocks: one free scaling d; brute force over log d
    rng = np.random.default_rng(4)
    M = _crandn(rng, 2, 2)
    st = [("s", 1), ("f", 1, 1)]
    ub, _ = MU.mu_upper(M, st)
    d = np.logspace(-4, 4, 200001)
    s = [np.linalg.norm(np.diag([x, 1.0]) @ M @ np.diag([1 / x, 1.0]), 2) for x in d[::50]]
    k = int(np.argmin(s)) * 50
    fine = d[max(k - 100, 0):k + 100]
    brute = min(np.linalg.norm(np.diag([x, 1.0]) @ M @ np.diag([1 / x, 1.0]), 2) for x in fine)
    assert ub == pytest.approx(brute, rel=1e-6)


def test_full_hermitian_scaling_brute_force_and_lmi():
    # repeated scalar 2×2 with a 1×1 full block: fast method vs random search and vs the LMI optimum
    rng = np.random.default_rng(5)
    M = _crandn(rng, 3, 3)
    st = [("s", 2), ("f", 1, 1)]
    ub, th = MU.mu_upper(M, st)
    best = np.inf
    for _ in range(3000):
        t = th[0] + 0.3 * rng.standard_normal(th.shape[1])
        Tl, Tr = MU.scaling_matrices(t, st)
        best = min(best, np.linalg.norm(Tl @ M @ np.linalg.inv(Tr), 2))
    assert ub <= best * (1 + 1e-7)
    lmi = MU.lmi_upper(M, st, lo=0.9 * ub, hi=1.001 * ub)
    assert lmi["beta"] == pytest.approx(ub, rel=3e-3)
    assert lmi["sigma_check"] <= lmi["beta"] * (1 + 1e-3)


def test_grid_and_resonance_points():
    w = MU.default_grid()
    assert w.size == 100 and w[0] == pytest.approx(0.1) and w[-1] == pytest.approx(1000.0)
    pts = MU.resonance_points([-0.01 * 2 * np.pi + 1j * 2 * np.pi * np.sqrt(1 - 1e-4), -5.0])
    assert pts.size == 9 and np.all(np.abs(pts / (2 * np.pi) - 1) <= 0.05)


def test_bad_structure_kind():
    with pytest.raises(ValueError, match="block kind"):
        MU.mu_upper(np.eye(2), [("x", 2)])
