"""Fig. 5.31 in ensembles (obm_control.lab_width): why K22 is not flat over the payload width."""
import math

import numpy as np
import pytest
import scipy.linalg as la

from obm_control.lab_width import cell, noise_loop, quantisation_noise_rms, virtual_input_gain
from obm_plant.params import load_rig_params, payload_mass


def test_virtual_input_gain_against_the_payload_formulas():
    """(I + ΔI)⁻¹ = (M_n + Δm2 M′)⁻¹ M_n with M′ of OBM_SPEC §3 written out here ([3.3]–[3.6])."""
    nom = load_rig_params()
    q2 = math.radians(60.0)
    rho, l1, l2 = nom.rho, nom.l1, nom.l2
    Mp = np.array([[rho + l1**2 + l2**2 + 2 * l1 * l2 * math.cos(q2), rho + l2**2 + l1 * l2 * math.cos(q2)],
                   [rho + l2**2 + l1 * l2 * math.cos(q2), rho + l2**2]])
    from obm_plant.dynamics import mass_matrix
    Mn = mass_matrix(nom, [0.5, q2])
    for w in (0.0, 2.0, 8.0, 10.0):
        dm2 = payload_mass(w) - nom.m2
        X = la.solve(Mn + dm2 * Mp, Mn)
        assert virtual_input_gain(w, q=(0.5, q2)) == pytest.approx(X, rel=1e-9, abs=1e-12)
    assert virtual_input_gain(5.0) == pytest.approx(np.eye(2), abs=1e-12)
    assert virtual_input_gain(0.0)[1, 1] > 1.3 and virtual_input_gain(10.0)[1, 1] < 0.8   # link 2: ±30 %


def test_noise_prediction_against_a_monte_carlo_of_the_same_loop():
    """The Lyapunov variance of the linear loop against a direct simulation driven by uniform
    quantisation noise of the same variance (res²/12), 200 000 samples."""
    from obm_control.laws import make_law
    from obm_plant.scenario import load_scenario
    sc = load_scenario("attitude_global_double", controller="K22")
    d = make_law("K22", sc, load_rig_params()).design
    X = virtual_input_gain(0.0)
    pred = quantisation_noise_rms(d, X, sc.Ts, sc.encoder_res)
    A, B, Ce, _ = noise_loop(d, X, sc.Ts)
    rng = np.random.default_rng(7)
    n = rng.uniform(-0.5, 0.5, (200_000, 2)) * sc.encoder_res
    x = np.zeros(A.shape[0])
    acc = np.zeros(2)
    for k in range(n.shape[0]):
        x = A @ x + B @ n[k]
        if k >= 2000:
            acc += (Ce @ x) ** 2
    mc = np.rad2deg(np.sqrt(acc / (n.shape[0] - 2000)))
    assert mc == pytest.approx(pred["link_rms_deg"], rel=0.03)
    assert pred["rho"] < 1.0


def test_the_nominal_model_not_the_lab_makes_k22_depend_on_the_payload():
    """Ensemble medians (N = 16) on the ideal rig: with the law's nominal 5 mm model K22's ē at 0 mm
    is ~2x its ē at 10 mm (the docs/lab.md table: 2.12 over the widths); with the model built for
    the payload carried the two are within 15 %."""
    med = lambda w, m: cell(controller="K22", width=w, matched_model=m, n=16)["rmse_median"]
    assert med(0.0, False) / med(10.0, False) > 1.6
    assert abs(med(0.0, True) / med(10.0, True) - 1.0) < 0.15


def test_a_relaxed_gamma_k22_is_no_flatter():
    """K22 re-synthesised at the book's γ = 0.86 (the same weights; the central controller at that
    bound): the achieved norm lies between γ_opt and the bound, its fastest pole is slower than the
    committed design's (−212 rad/s at 1.1 γ_opt, docs/hinf.md) — less bandwidth — and yet its ē on
    the ideal rig still falls by more than 1.6x from 0 to 10 mm (ensemble medians, N = 8; measured
    2.33 with N = 16 over the five widths, docs/lab.md)."""
    from obm_control.lab_width import relaxed_gamma
    (row,) = relaxed_gamma(gammas=(0.86,), n=8)
    assert row["gamma_opt"] < row["gamma"] < row["gamma_bound"] == 0.86
    assert -150.0 < row["fastest_pole"] < 0.0
    med = row["ideal"]["medians"]
    assert med["0"] / med["10"] > 1.6, med
    with pytest.raises(ValueError, match="not above"):
        relaxed_gamma(gammas=(0.3,), n=1)
