"""Weights ws, wu, wn [4.63]–[4.68] against the printed formulas evaluated independently."""
import numpy as np
import pytest

from obm_control.design import weights as W


def formula_ws(s, freqs):
    val = 0.4 * np.pi / (s + 1e-5)
    for w in freqs:
        val = val * (s**2 + 2 * w * s + w**2) / (s**2 + 0.02 * w * s + w**2)
    return val


@pytest.mark.parametrize("model", ["single", "double", "bretschneider"])
def test_ws_matches_formula_and_poles(model):
    freqs = W.oscillation_frequencies(model)
    sys = W.ws_for_model(model)
    w = np.logspace(-3, 3, 97)
    got = np.asarray(sys(1j * w)).reshape(-1)
    np.testing.assert_allclose(got, formula_ws(1j * w, freqs), rtol=1e-9)
    assert sys.nstates == 1 + 2 * len(freqs)
    poles = np.sort_complex(np.linalg.eigvals(sys.A))
    np.testing.assert_allclose(poles, np.sort_complex(W.ws_poles(freqs)), rtol=1e-9, atol=1e-12)


def test_ws_values_quoted_in_spec():
    # quasi-integrator DC gain 0.4π/1e-5; resonance gain ×100 (2ω/0.02ω) at each base frequency
    sys = W.ws_for_model("single")
    assert abs(sys(0.0)) == pytest.approx(0.4 * np.pi / 1e-5, rel=1e-9)
    w0 = 2 * np.pi
    base = 0.4 * np.pi / abs(1j * w0 + 1e-5)
    assert abs(sys(1j * w0)) == pytest.approx(100.0 * base, rel=1e-9)
    assert W.oscillation_frequencies("double") == (np.pi, 2 * np.pi)
    assert W.oscillation_frequencies("Bretschneider") == pytest.approx((1.1 * np.pi, 1.7 * np.pi))
    # the spec Note: ws has no pole at -6.283 ± 6.283j (monograph table typo); damping is 0.01
    assert np.min(np.abs(W.ws_poles([w0]) - (-w0 + 1j * w0))) > 6.0


def test_wu_wn_formulas():
    w = np.logspace(-2, 4, 61)
    s = 1j * w
    np.testing.assert_allclose(np.asarray(W.wu()(s)).reshape(-1), (1e-4 * s + 1e-2) / (s + 1e3), rtol=1e-10)
    np.testing.assert_allclose(np.asarray(W.wn()(s)).reshape(-1), 20 * (s + 10 * np.pi) / (s + 37 * np.pi),
                               rtol=1e-10)
    assert W.wu().poles() == pytest.approx([-1e3])
    assert W.wu().zeros() == pytest.approx([-1e2])   # the monograph table's "-10" is a typo
    assert W.wn().poles() == pytest.approx([-37 * np.pi])


def test_diag2_and_unknown_model():
    D = W.diag2(W.wu())
    G = np.asarray(D(1j * 3.0))
    assert G.shape == (2, 2)
    assert G[0, 1] == 0 and G[0, 0] == pytest.approx(G[1, 1])
    with pytest.raises(ValueError, match="unknown oscillation model"):
        W.oscillation_frequencies("triple")
