"""Design check by input–output quantities (obm_control.design.compare): the committed K22 passes
against a fresh γ-iteration synthesis, the same design perturbed by 1e-3 on its matrices fails,
and a change of state coordinates (or a non-minimal realisation) passes — matrices are never compared.

A re-synthesis differs from the committed file by up to ~1e-9 relative between CPUs/BLAS kernels
(this machine: 0, the file was written here); the check's bar is 1e-6."""
import copy
import json

import numpy as np
import pytest

from obm_control.design import compare
from obm_control.design.designfile import design_from_dict
from obm_control.design.synthesis import design_siso
from obm_control.laws.hinf import design_path

TOL = 1e-6


@pytest.fixture(scope="module")
def committed():
    return json.loads(design_path("K22").read_text())


@pytest.fixture(scope="module")
def fresh():
    return design_siso("K22")


def _map_matrices(data, f, blocks=("continuous", "discrete"), keys="ABCD"):
    d = copy.deepcopy(data)
    for blk in blocks:
        for k in keys:
            d[blk][k] = f(blk, k, np.asarray(d[blk][k], float)).tolist()
    return d


def _perturbed(data, rel=1e-3, seed=0, **kw):
    """Every entry x of the chosen matrices → x (1 + rel ξ), ξ ~ N(0, 1) (seeded)."""
    rng = np.random.default_rng(seed)
    return _map_matrices(data, lambda blk, k, X: X * (1.0 + rel * rng.standard_normal(X.shape)), **kw)


def test_committed_design_passes_against_a_fresh_synthesis(committed, fresh):
    m = compare.design_mismatch(committed, fresh)
    assert m["continuous"] <= TOL and m["discrete"] <= TOL and m["gamma"] <= TOL, m
    assert compare.design_response_mismatch(committed, fresh) <= TOL
    # the claimed γ is the norm of the file's own loop, recomputed from its controller
    assert compare.loop_gamma(committed) == pytest.approx(committed["gamma"], rel=TOL)
    assert compare.design_mismatch(committed, fresh, gamma="loop")["gamma"] <= TOL
    # the default grid reaches 0.99 Nyquist, where the FOH controller differs most from K(jω)
    w = compare.default_grid(committed["Ts"])
    assert w[0] == pytest.approx(1e-2) and w[-1] == pytest.approx(0.99 * np.pi / committed["Ts"])


@pytest.mark.parametrize("blocks", [("continuous", "discrete"), ("continuous",), ("discrete",)])
def test_perturbed_design_fails(committed, fresh, blocks):
    bad = _perturbed(committed, blocks=blocks)
    m = compare.design_mismatch(bad, fresh)
    assert compare.design_response_mismatch(bad, fresh) > 100 * TOL, m
    for blk in blocks:                                   # each perturbed representation is caught
        assert m[blk] > 100 * TOL, (blk, m)
    for blk in {"continuous", "discrete"} - set(blocks):
        assert m[blk] <= TOL, (blk, m)


def test_each_perturbed_matrix_fails(committed, fresh):
    """No matrix of either representation escapes the check (zero matrices excepted: K22's D = 0)."""
    for blk in ("continuous", "discrete"):
        for k in "ABCD":
            if not np.any(np.asarray(committed[blk][k])):
                continue
            bad = _perturbed(committed, blocks=(blk,), keys=k, seed=1)
            assert compare.design_response_mismatch(bad, fresh) > 10 * TOL, (blk, k)


def test_perturbed_gamma_fails(committed, fresh):
    bad = dict(committed, gamma=committed["gamma"] * (1 + 1e-5))
    assert compare.design_mismatch(bad, fresh)["gamma"] > TOL
    assert compare.design_mismatch(bad, fresh, gamma=None)["gamma"] == 0.0     # response still the same
    assert compare.design_response_mismatch(bad, fresh, gamma=None) <= TOL


def test_other_state_coordinates_pass(committed, fresh):
    """x → Q x (random orthogonal Q), x → S x (random powers of two, exact in floating point), and one
    extra uncontrollable state: the same controller, so the same verdict."""
    n = len(committed["continuous"]["A"])
    rng = np.random.default_rng(3)
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    sim = {"A": lambda X: Q.T @ X @ Q, "B": lambda X: Q.T @ X, "C": lambda X: X @ Q, "D": lambda X: X}
    moved = _map_matrices(committed, lambda blk, k, X: sim[k](X))
    assert not np.allclose(moved["continuous"]["A"], committed["continuous"]["A"])
    assert compare.design_response_mismatch(moved, fresh) <= TOL
    assert compare.design_response_mismatch(moved, committed) <= TOL

    sc = 2.0 ** rng.integers(-8, 9, n)
    diag = {"A": lambda X: X * sc[None, :] / sc[:, None], "B": lambda X: X / sc[:, None],
            "C": lambda X: X * sc[None, :], "D": lambda X: X}
    scaled = _map_matrices(committed, lambda blk, k, X: diag[k](X))
    assert not np.allclose(scaled["continuous"]["B"], committed["continuous"]["B"])
    assert compare.design_response_mismatch(scaled, committed) <= 1e-12

    def extra_state(blk, k, X):
        pole = -3.0 if blk == "continuous" else 0.5
        return {"A": lambda: np.block([[X, np.zeros((n, 1))], [np.zeros((1, n)), np.array([[pole]])]]),
                "B": lambda: np.vstack([X, np.zeros((1, X.shape[1]))]),
                "C": lambda: np.hstack([X, np.ones((X.shape[0], 1))]), "D": lambda: X}[k]()
    bigger = _map_matrices(committed, extra_state)
    assert compare.design_response_mismatch(bigger, fresh) <= TOL


def test_design_kinds_and_mimo(committed, fresh):
    """File path, dictionary, loaded design and a law give the same answer; a 2×2 μ design is compared
    by its spectral norm; SISO against MIMO or another Ts is a mismatch, not an error."""
    from obm_control.laws.hinf import HinfLaw
    from obm_plant.params import load_rig_params
    loaded = design_from_dict(committed)
    law = HinfLaw(loaded, load_rig_params())
    for a in (design_path("K22"), committed, loaded, law):
        assert compare.design_response_mismatch(a, fresh) <= TOL
    mu = json.loads(design_path("K2b2red").read_text())
    assert compare.design_response_mismatch(mu, design_path("K2b2red")) == 0.0
    assert compare.design_response_mismatch(_perturbed(mu), mu, gamma=None) > 100 * TOL
    assert compare.design_response_mismatch(mu, committed, gamma=None) == np.inf
    other_ts = dict(committed, Ts=0.02, discrete=dict(committed["discrete"], dt=0.02))
    m = compare.design_mismatch(other_ts, committed)
    assert m["discrete"] == np.inf
    with pytest.raises(ValueError, match="SISO"):
        compare.loop_gamma(mu)


@pytest.mark.parametrize("zeta", [0.3, 1e-2, 1e-4])
def test_peak_gain_of_a_resonance(zeta):
    """compare.peak_gain (no slycot) against the closed form ‖1/(s² + 2ζ s + 1)‖∞ = 1/(2ζ√(1 − ζ²)) at
    ω = √(1 − 2ζ²), also from a two-point starting grid, and with a feedthrough: ‖G + 3‖∞ for
    G = 1/(s + 1) is 4 at ω = 0."""
    import control
    G = control.ss(control.tf([1.0], [1.0, 2 * zeta, 1.0]))
    exact, w_exact = 1 / (2 * zeta * np.sqrt(1 - zeta ** 2)), np.sqrt(1 - 2 * zeta ** 2)
    for w in (None, np.array([1e-2, 1e2])):
        g, wp = compare.peak_gain(G, w=w)
        assert g == pytest.approx(exact, rel=1e-9) and wp == pytest.approx(w_exact, rel=1e-4)
    g, wp = compare.peak_gain(control.ss(-1.0, 1.0, 1.0, 3.0))
    assert g == pytest.approx(4.0, rel=1e-12) and wp == 0.0
    with pytest.raises(ValueError, match="stable"):
        compare.peak_gain(control.ss(1.0, 1.0, 1.0, 0.0))


def test_peak_gain_agrees_with_ab13dd_on_random_systems():
    """Seeded random stable 3×2 systems with feedthrough: the two independent norms agree."""
    import control
    from obm_control.design.synthesis import hinf_norm
    rng = np.random.default_rng(7)
    for n in (2, 6, 12):
        A = rng.standard_normal((n, n))
        A -= (np.max(np.linalg.eigvals(A).real) + 0.05) * np.eye(n)           # stable, lightly damped
        G = control.ss(A, rng.standard_normal((n, 2)), rng.standard_normal((3, n)), 0.3 * rng.standard_normal((3, 2)))
        assert compare.peak_gain(G, w=np.array([1.0]))[0] == pytest.approx(hinf_norm(G)[0], rel=1e-8)
