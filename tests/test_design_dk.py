"""D–K building blocks (obm_control.design.dk): scaling fits, absorption, verified synthesis."""
import control
import numpy as np
import pytest

from obm_control.design import dk
from obm_control.design.compare import peak_gain
from obm_control.design import mu as MU


def test_minphase_fit_recovers_known_magnitude():
    w = MU.default_grid()
    t = control.tf([3.0, 3.0], [1.0, 10.0]) * control.tf([1.0, 50.0], [1.0, 0.5])
    mag = np.abs(np.asarray(t(1j * w)).ravel())
    fit, rms, mx = dk.fit_minphase(w, mag, np.ones_like(w), 2)
    assert mx < 1e-3
    assert np.all(np.linalg.eigvals(fit.A).real < 0)
    assert np.all(np.real(control.zeros(fit)) < 0)


def test_bad_name():
    with pytest.raises(ValueError, match="K1b1"):
        dk.parse_mu_name("K1b4")


@pytest.fixture(scope="module")
def first_iteration():
    P, st = dk.generalized_plant("1b", "single")
    Kh, g, gmin = dk.hinf_synthesis(P)
    res = dk.loop_mu(P, Kh, st)
    fit = dk.fit_scalings(res["w"], res["theta"], st, res["upper"], 3)
    return P, st, Kh, g, gmin, res, fit


def test_verified_synthesis(first_iteration):
    """The achieved norm that hinf_synthesis reports (slycot ab13dd) is the H∞ norm of the loop, computed
    independently (compare.peak_gain: dense grid + scipy refinement, certified by Hamiltonian
    eigenvalues, no slycot); the loop is stable and the controller meets its γ = 1.05 γ_min."""
    P, st, Kh, g, gmin, res, fit = first_iteration
    cl = dk.closed_loop(P, Kh)
    assert np.max(np.linalg.eigvals(cl.A).real) < 0
    g_ind, w_pk = peak_gain(cl)
    assert g == pytest.approx(g_ind, rel=1e-6)
    # the value is attained: σ̄ at the peak frequency, from the transfer function of the loop
    assert np.linalg.svd(MU.freqresp(cl, [w_pk])[0], compute_uv=False)[0] == pytest.approx(g_ind, rel=1e-12)
    # …and nowhere exceeded on an independent grid
    w = np.logspace(-3, 4, 3000)
    assert np.linalg.svd(MU.freqresp(cl, w), compute_uv=False)[:, 0].max() <= g_ind * (1 + 1e-9)
    assert gmin <= g_ind <= 1.05 * gmin * (1 + 1e-6)


def test_absorbed_plant_norm_matches_scaled_mu(first_iteration):
    P, st, Kh, g, gmin, res, fit = first_iteration
    # loop of the absorbed plant with the same controller = D_fit F_l(P, K) D_fit⁻¹
    cl_s = dk.closed_loop(dk.absorb(P, fit), Kh)
    sig = np.linalg.svd(MU.freqresp(cl_s, res["w"]), compute_uv=False)[:, 0]
    assert np.all(sig >= res["upper"] * (1 - 1e-6))          # a fitted D is one admissible scaling
    near = res["upper"] > 0.5 * res["peak_upper"]            # where the fit is weighted (μ large)
    assert np.max(sig[near] / res["upper"][near]) < 1.05     # fit error explains the difference
    assert dk.hinf_norm(cl_s)[0] >= sig.max() * (1 - 1e-9)
    assert dk.hinf_norm(cl_s)[0] <= 1.05 * res["peak_upper"]
