"""Sensitivity functions S, SP, Ta, T of design/sensitivity.py against the loop transfer functions."""
import numpy as np
import pytest

from obm_control.design import plants, sensitivity, synthesis as syn, weights as W


@pytest.fixture(scope="module")
def designs():
    return {n: syn.design_siso(n) for n in ("K21", "K22")}


def test_sensitivity_functions_pointwise(designs):
    d = designs["K22"]
    P = plants.virtual_plant()
    funcs = sensitivity.loop_functions(d.K)
    w = np.logspace(-2, 3, 30)
    fr = sensitivity.frequency_responses(d.K, w)
    for x, k in zip(w, range(w.size)):
        Pj, Kj = complex(P(1j * x)), complex(d.K(1j * x))
        S = 1 / (1 + Pj * Kj)
        for name, val in (("S", S), ("SP", S * Pj), ("Ta", Kj * S), ("T", 1 - S)):
            assert complex(funcs[name](1j * x)) == pytest.approx(val, rel=1e-7, abs=1e-12)
            assert fr[name][k] == pytest.approx(val, rel=1e-12, abs=1e-15)
    # S + T = 1 and S vanishes at the base frequencies (internal model)
    for wb in W.oscillation_frequencies("double"):
        assert abs(complex(funcs["S"](1j * wb))) < 1e-2


def test_peak_gains_per_joint(designs):
    d = designs["K21"]
    pk = sensitivity.peak_gains(d.K)
    pj = sensitivity.peak_gains_per_joint(d.K)
    w = np.logspace(-2, 3, 3000)
    fr = sensitivity.frequency_responses(d.K, w)
    for name in sensitivity.NAMES:
        grid = np.abs(fr[name]).max()
        assert grid <= pk[name]["peak"] * (1 + 1e-9)
        assert pk[name]["peak"] == pytest.approx(grid, rel=1e-2)
        for j in ("joint1", "joint2"):
            assert pj[j][name]["peak"] == pytest.approx(pk[name]["peak"], rel=1e-6)
    assert 1.0 < pk["S"]["peak"] < 2.0                  # modest sensitivity peak (Ms)
