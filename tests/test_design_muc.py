"""Constant-scaling μc (obm_control.design.muc): μc ≥ frequency-wise μ, and μc < 1 ⇒ a stable
time-domain run with the inertia polytope's vertices switching in time."""
import numpy as np
import pytest
from scipy.linalg import expm

from obm_control.design import dk, muc
from obm_control.design import mu as MU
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
    assert rs_result["lmi_feasible"] is True or rs_result["muc"] == rs_result["muc_fast"]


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
