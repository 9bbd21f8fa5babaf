"""Inertia-uncertainty model §7.2: ΔI from the plant parameters, vertex matrices, ε1/ε2, Φ and Φ′."""
import numpy as np
import pytest

from obm_control.design import inertia as I
from obm_control.design.lft import lft_upper
from obm_plant.params import payload_mass

RNG = np.random.default_rng(7)


def closed_form_dI(p, width, q2):
    """ΔI = Δm2 M_n⁻¹ M′ with M′ of §3 (ρ + l1² + l2² + 2 l1 l2 cos q2, ...), independent of with_payload."""
    dm2 = payload_mass(width) - p.m2
    c = np.cos(q2)
    rho, l1, l2 = p.rho, p.l1, p.l2
    Mp = np.array([[rho + l1**2 + l2**2 + 2 * l1 * l2 * c, rho + l2**2 + l1 * l2 * c],
                   [rho + l2**2 + l1 * l2 * c, rho + l2**2]])
    Mn = np.array([[p.M1 + 2 * p.R * c, p.M2 + p.R * c], [p.M2 + p.R * c, p.M2]])
    return dm2 * np.linalg.solve(Mn, Mp)


def test_delta_inertia_matches_linear_payload_model(nominal):
    for w in (0.0, 2.5, 7.0, 10.0):
        for q2 in (0.0, 0.7, np.pi / 2, 2.9, np.pi):
            np.testing.assert_allclose(I.delta_inertia(nominal, w, q2), closed_form_dI(nominal, w, q2),
                                       rtol=1e-9, atol=1e-12)
    assert np.allclose(I.delta_inertia(nominal, 5.0, 1.0), 0.0)


def test_vertex_matrices_and_set_statistics(nominal):
    res = I.inertia_uncertainty(nominal)
    np.testing.assert_allclose(res.dI1, closed_form_dI(nominal, 10.0, 0.0), rtol=1e-9)
    np.testing.assert_allclose(res.dI2, closed_form_dI(nominal, 10.0, np.pi), rtol=1e-9)
    # the polytope is a good but not exact fit (ΔI nearly linear in cos q2)
    assert 1e-3 < res.eps1 < 0.05
    assert 1e-3 < res.eps2 < 0.05
    # widths 0 and 10 mm change m2 by -1.049e-2 and +1.049e-2 kg: ranges nearly symmetric
    for k, (lo, hi) in res.ranges.items():
        assert lo < 0 < hi
        assert abs(lo + hi) < 0.02 * (hi - lo), k
    # extremes include the vertex entries (ΔI21 is extreme at q2 = 0, 10 mm)
    assert res.ranges["dI21"][1] == pytest.approx(res.dI1[1, 0], rel=1e-12)
    d = res.as_dict()
    assert set(d) == {"dI1", "dI2", "eps1", "eps2", "dI_range"}
    assert set(d["dI_range"]) == {"dI11", "dI12", "dI21", "dI22"}


def test_eps_is_projection_residual(nominal):
    """ε2 recomputed by an independent normal-equation projection on a coarse grid."""
    res = I.inertia_uncertainty(nominal, widths_mm=(0.0, 10.0), n_q2=7)
    V = np.column_stack([res.dI1.ravel(), res.dI2.ravel()])
    worst = 0.0
    for w in (0.0, 10.0):
        for q2 in np.linspace(0, np.pi, 7):
            d = closed_form_dI(nominal, w, q2).ravel()
            c = np.linalg.solve(V.T @ V, V.T @ d)
            worst = max(worst, np.linalg.norm((d - V @ c).reshape(2, 2), 2))
    assert res.eps2 == pytest.approx(worst, rel=1e-6)


def test_phi_gives_polytope_and_phi_prime_the_inverse(nominal):
    dI1, dI2 = I.vertex_matrices(nominal)
    Phi, Phip = I.phi(dI1, dI2), I.phi_prime(dI1, dI2)
    Z, E = np.zeros((2, 2)), np.eye(2)
    printed = np.block([[Z, -(dI1 - dI2), -(dI1 - dI2)],
                        [0.5 * E, -0.5 * (dI1 + dI2), -0.5 * (dI1 + dI2)],
                        [Z, E, E]])
    np.testing.assert_allclose(Phip, printed, atol=1e-15)       # [4.74]
    for _ in range(50):
        d1, d2 = RNG.uniform(-1, 1, size=2)
        D = I.delta_I_block(d1, d2)
        dI = d2 * (0.5 * (1 + d1) * dI1 + 0.5 * (1 - d1) * dI2)   # ν1 = (1+δ1)/2, ν3 = δ2
        np.testing.assert_allclose(lft_upper(Phi, D, 4, 4), E + dI, atol=1e-13)
        np.testing.assert_allclose(lft_upper(Phip, D, 4, 4), np.linalg.inv(E + dI), atol=1e-12)


def test_robustness_report_json(capsys):
    import json

    from obm_control.apps import robustness as mod
    assert mod.main(["--json", "--only", "K12,K22"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert np.array(res["dI1"]).shape == (2, 2) and np.array(res["dI2"]).shape == (2, 2)
    assert 0 < res["eps1"] < 0.05 and 0 < res["eps2"] < 0.05
    assert set(res["dI_range"]) == {"dI11", "dI12", "dI21", "dI22"}
    assert set(res["sensitivity"]) == {"K12", "K22"}
    for joints in res["sensitivity"].values():
        for v in joints.values():
            assert set(v) == {"S", "SP", "Ta", "T"}
            assert 1.0 < v["S"] < 2.5 and v["T"] > 1.0      # Ms, Mt of a mixed-sensitivity design
            assert v["Ta"] > 66.0                           # |Ta(0)| = 1/P(0) = F1
