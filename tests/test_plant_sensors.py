"""Encoder quantiser, backward difference and rate-gyro statistics (§5)."""
import numpy as np
import pytest

from obm_plant.sensors import BackwardDifference, RateGyro, quantize


@pytest.mark.parametrize("res_deg", [0.18, 0.0018, 1.0])
def test_quantizer(res_deg):
    res = np.deg2rad(res_deg)
    q = np.random.default_rng(1).uniform(-3, 3, 10000)
    y = quantize(q, res)
    assert np.max(np.abs(y - q)) <= res / 2 * (1 + 1e-9)
    np.testing.assert_allclose(y / res, np.round(y / res), atol=1e-6)     # on the grid
    # the error is uniform on [-res/2, res/2]: std res/√12
    assert np.std(y - q) == pytest.approx(res / np.sqrt(12), rel=0.05)


def test_quantizer_ideal():
    assert quantize(0.123, 0.0) == 0.123


def test_backward_difference_of_ramp_and_sine():
    Ts = 0.01
    bd = BackwardDifference(1, Ts)
    t = np.arange(200) * Ts
    v = np.array([bd([np.sin(2 * np.pi * tk)])[0] for tk in t])
    assert v[0] == 0.0
    # backward difference of sin: exact value (sin(ωt) − sin(ω(t−Ts)))/Ts
    exact = (np.sin(2 * np.pi * t[1:]) - np.sin(2 * np.pi * (t[1:] - Ts))) / Ts
    np.testing.assert_allclose(v[1:], exact, atol=1e-12)
    bd.reset([5.0])
    assert bd([5.0])[0] == 0.0


def test_gyro_statistics():
    sigma = np.deg2rad(8.0)
    g = RateGyro(sigma, seed=7)
    y = np.array([g.sample(0.3, 0.01) for _ in range(40000)])
    assert np.mean(y) == pytest.approx(0.3, abs=4 * sigma / np.sqrt(len(y)))
    assert np.std(y) == pytest.approx(sigma, rel=0.02)
    g.reset()
    assert g.sample(0.3, 0.01) == y[0]                          # seeded and reproducible


def test_gyro_bias_and_drift():
    g = RateGyro(0.0, seed=1, bias=0.05)
    assert g.sample(0.0, 0.01) == pytest.approx(0.05)
    # random walk: variance of the bias grows as drift² t
    finals = []
    for seed in range(300):
        g = RateGyro(0.0, seed=seed, drift=0.1)
        for _ in range(100):
            y = g.sample(0.0, 0.01)
        finals.append(y)
    assert np.var(finals) == pytest.approx(0.1**2 * 1.0, rel=0.25)
