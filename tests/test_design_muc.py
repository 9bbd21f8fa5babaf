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
    (compare.peak_gain: grid, scipy refinement, Hamiltonian certificate) is the reported μc (the value
    is the exact norm of the best scaling found); the LMI certificate brackets it (feasible at most
    1 % above, infeasible 0.5 % below); and μc ≥ μ ≥ the lower bound of a destabilising perturbation
    at the peak frequency (constant scalings are a subset of the frequency-wise ones)."""
    G, st = rs_loop
    L = np.asarray(rs_result["scaling_left"], float)
    assert L.shape == (4, 4) and np.all(L[:2, 2:] == 0) and np.all(L[2:, :2] == 0)
    assert abs(np.linalg.det(L[:2, :2])) > 0 and abs(np.linalg.det(L[2:, 2:])) > 0
    Li = np.linalg.inv(L)
    Gs = control.ss(G.A, G.B @ Li, L @ G.C, L @ G.D @ Li)
    g_ind, _ = peak_gain(Gs)
    assert g_ind == pytest.approx(rs_result["muc"], rel=1e-6)
    assert rs_result["muc"] <= rs_result["muc_fast"] * (1 + 1e-9)
    assert rs_result["certified"]                                     # the LMI is well posed here
    assert rs_result["lmi_lower"] <= rs_result["muc"] <= rs_result["muc_certified"] * (1 + 1e-9)
    assert rs_result["muc_certified"] <= rs_result["muc"] * 1.01
    assert rs_result["lmi_lower"] >= rs_result["muc"] * (1 - 5e-3) * (1 - 1e-9)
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


@pytest.fixture(scope="module")
def rp_loop():
    """(b) robust performance without Wn of K22: the loop holds the ws quasi-integrators at −1e-5 and the
    weight copies inside the central controller (the case where the LMI used to fail)."""
    dI1, dI2 = vertex_matrices(load_rig_params())
    K2 = muc.as_mimo(load_design(design_path("K22")))
    return muc.loop_for("rp_no_wn", K2, dI1, dI2, "double")


def test_muc_certified_and_realisation_independent(rp_loop):
    """μc is a property of the transfer function: the same loop in another state basis (a random,
    well-conditioned similarity T: A ← T⁻¹AT) gives the same value within the 0.5 % the certificate
    claims; both runs are certified (LMI feasible just above, infeasible 0.5 % below), the truncated
    Hankel values stay within their budget (Glover's bound ≤ 2e-4 × the value), and the value is the
    exact norm of its own scaling (independent norm: compare.peak_gain, no slycot)."""
    G, st = rp_loop
    assert np.min(np.abs(np.linalg.eigvals(G.A))) < 1e-4              # the quasi-integrator is there
    r1 = muc.muc(G, st)
    rng = np.random.default_rng(7)
    n = G.nstates
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    T = Q @ np.diag(np.geomspace(0.3, 3.0, n)) @ Q.T
    Ti = np.linalg.inv(T)
    G2 = control.ss(Ti @ G.A @ T, Ti @ G.B, G.C @ T, G.D)
    r2 = muc.muc(G2, st)
    for r in (r1, r2):
        assert r["certified"], r
        assert r["truncation_bound"] <= muc.TRUNC_BUDGET * r["muc_fast"] * (1 + 1e-9)
        assert r["lmi_lower"] <= r["muc"] <= r["muc_certified"] * (1 + 1e-9)
    assert r2["muc"] == pytest.approx(r1["muc"], rel=5e-3)
    assert max(r1["lmi_lower"], r2["lmi_lower"]) <= min(r1["muc"], r2["muc"]) * (1 + 1e-9)
    L = np.asarray(r1["scaling_left"], float)
    Tri = np.linalg.inv(_right_scaling(L, st))
    g_ind, _ = peak_gain(control.ss(G.A, G.B @ Tri, L @ G.C, L @ G.D @ Tri))
    # 1e-4: the loop's quasi-integrator at -1e-5 makes the norm's last digits kernel-dependent (under
    # OPENBLAS_CORETYPE=Sandybridge the two norms differ by 1.03e-5 relative, 6.5e-6 on Haswell)
    assert g_ind == pytest.approx(r1["muc"], rel=1e-4)


def _right_scaling(Ll, structure):
    """T_r from T_l for the structure [δ1 I2, δ2 I2, Δ_P (m×p)]: the same 2×2 blocks, the performance
    block's scalar d on its m inputs."""
    rows = [b[1] if b[0] == "s" else b[2] for b in structure]
    cols = [b[1] for b in structure]
    out = np.zeros((sum(cols), sum(cols)))
    r0 = c0 = 0
    for b, r, c in zip(structure, rows, cols):
        if b[0] == "s":
            out[c0:c0 + c, c0:c0 + c] = Ll[r0:r0 + r, r0:r0 + r]
        else:
            out[c0:c0 + c, c0:c0 + c] = Ll[r0, r0] * np.eye(c)
        r0, c0 = r0 + r, c0 + c
    return out
