"""Base-oscillation profiles (§4)."""
import numpy as np
import pytest

from obm_plant.base_motion import make_base_motion
from obm_plant.oscillation import bretschneider_components


def test_bretschneider_amplitudes_match_note():
    A, w, _ = bretschneider_components(0)
    Ad = np.rad2deg(A)
    assert Ad.min() == pytest.approx(0.75, abs=0.005)
    assert Ad.max() == pytest.approx(1.81, abs=0.005)
    assert Ad.sum() == pytest.approx(15.5, abs=0.05)
    assert np.sqrt(np.sum(Ad**2) / 2) == pytest.approx(3.6, abs=0.05)
    np.testing.assert_allclose(w[[0, -1]], [0.2 * np.pi, 0.4 * np.pi])


def test_bretschneider_phases_seeded():
    assert np.array_equal(bretschneider_components(3)[2], bretschneider_components(3)[2])
    assert not np.array_equal(bretschneider_components(3)[2], bretschneider_components(4)[2])


@pytest.mark.parametrize("model", ["single", "double", "bretschneider"])
def test_derivatives_consistent(model):
    m = make_base_motion(model, onset=4.0, seed=2)
    t = np.linspace(4.5, 19.5, 200)
    h = 1e-5
    qb, dqb, ddqb = m.profile(t)
    np.testing.assert_allclose((m.profile(t + h)[0] - m.profile(t - h)[0]) / (2 * h), dqb, atol=1e-6)
    np.testing.assert_allclose((m.profile(t + h)[1] - m.profile(t - h)[1]) / (2 * h), ddqb, atol=1e-4)


def test_onset_and_amplitudes():
    m = make_base_motion("single", onset=4.0)
    assert m.profile(3.99) == (0.0, 0.0, 0.0)
    t = np.linspace(4, 20, 4001)
    assert np.max(np.abs(m.profile(t)[0])) == pytest.approx(np.deg2rad(10), rel=1e-4)
    d = make_base_motion("double", onset=0.0)
    assert np.max(np.abs(d.profile(np.linspace(0, 2, 20001))[0])) <= np.deg2rad(10)


def test_unknown_model():
    with pytest.raises(ValueError, match="allowed"):
        make_base_motion("tsunami")
