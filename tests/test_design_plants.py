"""Virtual plant [4.62] and generalized plants Paug1/2 [4.69]–[4.73], Paug1b/2b [4.75]–[4.80]."""
import numpy as np
import pytest

from obm_control.design import plants, weights as W
from obm_control.design.inertia import delta_I_block, vertex_matrices
from obm_control.design.lft import lft_lower, lft_upper
from obm_control.design.synthesis import design_siso
from obm_plant.params import load_rig_params

W_GRID = np.logspace(-2, 3, 41)


def resp(sys, w):
    return np.asarray(sys(1j * w))


def test_virtual_plant_tf():
    P = plants.virtual_plant()
    for w in W_GRID:
        s = 1j * w
        assert complex(resp(P, w)) == pytest.approx(1 / (s**2 + 24 * s + 66), rel=1e-12)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(P.A).real), np.sort(np.roots([1, 24, 66]).real))


@pytest.fixture(scope="module", params=["K11", "K22"])
def design(request):
    return design_siso(request.param)


def test_closed_loops_are_weighted_sensitivities(design):
    """F_l(Paug, K_h) = [ws S; −wu K S] (config 1) and with the wn column (config 2), pointwise."""
    model = design.model
    Paug = plants.paug1(model) if design.config == "1" else plants.paug2(model)
    Kh = -design.K                                   # synthesis convention u = K_h y
    P, ws, wu, wn = plants.virtual_plant(), W.ws_for_model(model), W.wu(), W.wn()
    for w in W_GRID:
        Pj, Kj = complex(resp(P, w)), complex(resp(design.K, w))
        S = 1 / (1 + Pj * Kj)
        col = np.array([[complex(resp(ws, w)) * S], [-complex(resp(wu, w)) * Kj * S]])
        expect = col if design.config == "1" else np.hstack([col, col * complex(resp(wn, w))])
        got = lft_lower(resp(Paug, w), np.atleast_2d(resp(Kh, w)), 2, Paug.ninputs - 1)
        np.testing.assert_allclose(got, expect, rtol=1e-8, atol=1e-12 * np.abs(expect).max())


@pytest.fixture(scope="module")
def vertices():
    return vertex_matrices(load_rig_params())


def test_uncertain_plant_is_inverse_inertia_loop(vertices):
    dI1, dI2 = vertices
    Pp = plants.uncertain_plant(dI1, dI2)
    rng = np.random.default_rng(3)
    for _ in range(5):
        d1, d2 = rng.uniform(-1, 1, size=2)
        dI = d2 * (0.5 * (1 + d1) * dI1 + 0.5 * (1 - d1) * dI2)
        for w in (0.3, 3.0, 30.0):
            s = 1j * w
            got = lft_upper(resp(Pp, w), delta_I_block(d1, d2), 4, 4)
            expect = np.linalg.inv(s**2 * (np.eye(2) + dI) + (24 * s + 66) * np.eye(2))
            np.testing.assert_allclose(got, expect, rtol=1e-9)


@pytest.mark.parametrize("which", ["1b", "2b"])
def test_mimo_generalized_plants_reduce_to_siso(vertices, which):
    """With Δ_I = 0, Paug1b/2b is two copies of Paug1/2 (channels interleaved per joint)."""
    dI1, dI2 = vertices
    model = "double"
    if which == "1b":
        Pb, Ps, nin = plants.paug1b(model, dI1, dI2), plants.paug1(model), 2
    else:
        Pb, Ps, nin = plants.paug2b(model, dI1, dI2), plants.paug2(model), 3
    assert Pb.ninputs == 4 + 2 * nin and Pb.noutputs == 4 + 6
    for w in (0.1, 3.1, 40.0):
        G = lft_upper(resp(Pb, w), np.zeros((4, 4)), 4, 4)          # close w = Δ_I z with Δ_I = 0
        Gs = resp(Ps, w)
        for j in range(2):                                         # joint j: inputs j, 2+j, ...; outputs j, 2+j, 4+j
            rows, cols = [j, 2 + j, 4 + j], [2 * k + j for k in range(nin)]
            np.testing.assert_allclose(G[np.ix_(rows, cols)], Gs, rtol=1e-9, atol=1e-14)
            other = [2 * k + (1 - j) for k in range(nin)]
            assert np.abs(G[np.ix_(rows, other)]).max() < 1e-12 * np.abs(Gs).max()
