"""Balanced truncation (obm_control.design.reduction): Glover's bounds."""
import control
import numpy as np
import pytest

from obm_control.design.reduction import balanced_truncation
from obm_control.design.synthesis import hinf_norm


def _stable_system(n=10, m=2, p=2, seed=0):
    rng = np.random.default_rng(seed)
    poles = -np.geomspace(0.1, 100.0, n)
    V = rng.standard_normal((n, n))
    A = V @ np.diag(poles) @ np.linalg.inv(V)
    return control.ss(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m)))


@pytest.mark.parametrize("r", [2, 4, 7])
def test_error_between_hankel_bounds(r):
    G = _stable_system()
    red = balanced_truncation(G, r)
    err = hinf_norm(G - red.Kr)[0]
    assert red.Kr.nstates == r
    assert np.all(np.diff(red.hsv) <= 0)
    assert err <= red.bound * (1 + 1e-8)                   # a-priori bound 2 Σ discarded σ_i
    assert err >= red.hsv[r] * (1 - 1e-6)                  # no order-r system does better than σ_{r+1}
    assert red.error == pytest.approx(err, rel=1e-9)
    assert np.max(np.linalg.eigvals(red.Kr.A).real) < 0


def test_unstable_rejected():
    with pytest.raises(ValueError, match="stable"):
        balanced_truncation(control.ss([[1.0]], [[1.0]], [[1.0]], [[0.0]]), 1)
