"""Constant-scaling μc (obm_control.design.muc): μc ≥ frequency-wise μ, and μc < 1 ⇒ a stable
time-domain run with the inertia polytope's vertices switching in time."""
import control
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import minimize

from obm_control.design import dk, muc
from obm_control.design import mu as MU
from obm_control.design.compare import peak_gain
from obm_control.design.designfile import load_design
from obm_control.design.inertia import vertex_matrices
from obm_control.laws.hinf import design_path
from obm_plant.params import load_rig_params


@pytest.fixture(scope="module")
def rs_loop():
    dI1, dI2 = vertex_matrices(load_rig_params())
    K2 = muc.as_mimo(load_design(design_path("K11")))
    return muc.loop_for("robust_stability", K2, dI1, dI2, "single")


@pytest.fixture(scope="module")
def rs_result(rs_loop):
    G, st = rs_loop
    return muc.muc(G, st)


def test_muc_not_below_frequency_wise_mu(rs_loop, rs_result):
    G, st = rs_loop
    w = dk.analysis_grid(G)
    ub, _ = MU.mu_upper(MU.freqresp(G, w), st)
    assert rs_result["muc"] >= ub.max() * (1 - 1e-3)
    assert rs_result["muc_hinf_check"] >= ub.max() * (1 - 1e-6)    # exact norm with a constant scaling
    assert rs_result["muc_hinf_check"] <= rs_result["unscaled_hinf"] * (1 + 1e-9)


def _mu_lower_rs(G, w):
    """Independent μ lower bound for Δ_I = blockdiag(δ1 I2, δ2 I2), δ_i complex, |δ_i| ≤ 1:
    max over ω and the phases of ρ(G(jω) Δ) (a 24 × 24 phase grid per frequency, then BFGS at the best
    point). ρ(G Δ) = r means Δ/λ (σ̄ = 1/r, in the structure) makes I − G Δ/λ singular."""
    M = MU.freqresp(G, w)
    ph = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    P1, P2 = np.meshgrid(ph, ph, indexing="ij")
    d = np.stack([np.exp(1j * P1.ravel())] * 2 + [np.exp(1j * P2.ravel())] * 2, axis=1)        # (576, 4)
    rho = np.abs(np.linalg.eigvals(M[:, None] * d[None, :, None, :])).max(-1)                  # M diag(d)
    k, j = np.unravel_index(np.argmax(rho), rho.shape)

    def r(x, Mk=M[k]):
        return np.abs(np.linalg.eigvals(Mk * np.exp(1j * np.array([x[0], x[0], x[1], x[1]]))[None])).max()
    x = minimize(lambda x: -r(x), [P1.ravel()[j], P2.ravel()[j]], method="BFGS").x
    D = np.diag(np.exp(1j * np.array([x[0], x[0], x[1], x[1]])))
    lam = np.linalg.eigvals(M[k] @ D)
    lam = lam[np.argmax(np.abs(lam))]
    assert np.linalg.svd(np.eye(4) - M[k] @ D / lam, compute_uv=False)[-1] < 1e-9     # destabilising
    return float(abs(lam)), float(w[k])


def test_muc_is_the_norm_of_its_scaling_and_not_below_mu(rs_loop, rs_result):
    """μc is checked against the constant scaling it reports and against an independent μ lower bound:
    L is a real blockdiag(L1, L2) (it commutes with Δ_I); ‖L G L⁻¹‖∞ computed without slycot
    (compare.peak_gain: grid, scipy refinement, Hamiltonian certificate) is the reported
    muc_hinf_check; μc is not below it and at most 1 % above (the LMI bisection's conservatism); and
    μc ≥ μ ≥ the lower bound of a destabilising perturbation at the peak frequency (constant scalings
    are a subset of the frequency-wise ones)."""
    G, st = rs_loop
    L = np.asarray(rs_result["scaling_left"], float)
    assert L.shape == (4, 4) and np.all(L[:2, 2:] == 0) and np.all(L[2:, :2] == 0)
    assert abs(np.linalg.det(L[:2, :2])) > 0 and abs(np.linalg.det(L[2:, 2:])) > 0
    Li = np.linalg.inv(L)
    Gs = control.ss(G.A, G.B @ Li, L @ G.C, L @ G.D @ Li)
    g_ind, _ = peak_gain(Gs)
    assert g_ind == pytest.approx(rs_result["muc_hinf_check"], rel=1e-6)
    # μc is backed by its scaling (the LMI at γ = μc bounds ‖L G L⁻¹‖∞ by γ) and is that norm up to the
    # bisection's conservatism (Clarabel calls some feasible γ infeasible: measured 0.38 % here)
    assert g_ind <= rs_result["muc"] * (1 + 1e-6)
    assert rs_result["muc"] <= g_ind * (1 + 1e-2)
    if not rs_result["lmi_feasible"]:                                 # fallback: the fast value is the norm
        assert rs_result["muc"] == pytest.approx(g_ind, rel=1e-6)
    lower, w_pk = _mu_lower_rs(G, dk.analysis_grid(G))
    assert lower <= rs_result["muc"] * (1 + 1e-9) and lower <= g_ind * (1 + 1e-9)
    ub, _ = MU.mu_upper(MU.freqresp(G, [w_pk]), st)
    assert lower <= ub * (1 + 1e-6)                                   # the two μ bounds bracket μ
    assert lower > 0.5 * rs_result["muc"]                             # a bound worth the name


def _vertex_A(G, d1, d2):
    """A of F_u(G, Δ_I) for Δ_I = blockdiag(d1 I2, d2 I2) (the loop closed through the uncertainty)."""
    A, B, C, D = (np.asarray(X, float) for X in (G.A, G.B, G.C, G.D))
    Dl = np.diag([d1, d1, d2, d2])
    return A + B @ Dl @ np.linalg.solve(np.eye(4) - D @ Dl, C)


def test_muc_below_one_implies_stable_switching(rs_loop, rs_result):
    G, _ = rs_loop
    assert rs_result["muc_hinf_check"] < 1.0                # K11 is robustly stable for Δ_I(t)
    dt, T = 2e-3, 30.0
    for d2 in (-1.0, 1.0):
        Ph = {d1: expm(_vertex_A(G, d1, d2) * dt) for d1 in (-1.0, 1.0)}
        A = {d1: _vertex_A(G, d1, d2) for d1 in (-1.0, 1.0)}
        x = np.ones(G.nstates) / np.sqrt(G.nstates)
        for _ in range(int(T / dt)):                        # worst vertex at every step (greedy)
            d1 = max((-1.0, 1.0), key=lambda s: x @ A[s] @ x)
            x = Ph[d1] @ x
        assert np.linalg.norm(x) < 1e-2, d2
