"""Lemma 6.1 definiteness test and the Theorem 6.1–6.2 procedure (obm_control.smc_stability)."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from obm_control.laws.smc import load_parameter_set
from obm_control.smc_stability import analyse_joint, fail_bands, reference_transform, v_invariant_level

ROOT = Path(__file__).resolve().parents[1]


def brute_force_fails(g, n=100_000):
    """λ_max(P_eᵀ + P_e) ≥ 0 at n points by numpy's symmetric eigensolver, P_e built matrix by matrix."""
    e = np.linspace(0.0, math.pi, n)
    S = reference_transform(g)[0]
    Si = np.linalg.inv(S)
    A = np.zeros((n, 2, 2))
    A[:, 0, 1] = 1.0
    A[:, 1, 0], A[:, 1, 1] = -g.b(e), -g.a(e)
    P = Si @ A @ S
    lam = np.linalg.eigvalsh(P + np.swapaxes(P, 1, 2))[:, -1]
    return e, lam >= 0.0


@pytest.mark.parametrize("setname", ["nominal", "example"])
def test_fail_bands_agree_with_brute_force_eigen_scan(setname):
    ps = load_parameter_set(setname)
    for g in ps.joints:
        bands = fail_bands(g, n_grid=2001)                 # coarse grid: the roots do the work
        e, bad = brute_force_fails(g)
        inside = np.zeros_like(bad)
        for lo, hi in bands:
            inside |= (e >= lo) & (e <= hi)
        near = np.zeros_like(bad)
        for lo, hi in bands:
            near |= (np.abs(e - lo) < 1e-9) | (np.abs(e - hi) < 1e-9)
        assert np.array_equal(inside[~near], bad[~near])


def test_reference_transform_diagonalises_at_pi():
    ps = load_parameter_set("example")
    g = ps.joints[0]
    S, alpha, beta, cplx = reference_transform(g)
    A0 = np.array([[0.0, 1.0], [-float(g.b(math.pi)), -float(g.a(math.pi))]])
    P0 = np.linalg.inv(S) @ A0 @ S
    assert cplx
    np.testing.assert_allclose(P0, [[-alpha, -beta], [beta, -alpha]], atol=1e-12)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A0).imag), [-beta, beta], rtol=1e-12)


def test_boundary_moves_with_a_max_and_sigma_a():
    """More damping near e = 0 (larger a_max) or a wider gain profile (larger σa) shrinks the band."""
    ps = load_parameter_set("example")
    his = [fail_bands(ps.with_joint(1, a_max=a).joints[1], 4001)[0][1] for a in (60.0, 70.0, 75.0, 80.0)]
    assert all(x > y for x, y in zip(his, his[1:])), his
    his = [fail_bands(ps.with_joint(1, sigma_a=s).joints[1], 4001)[0][1] for s in (0.5, 0.6, 0.65, 0.7)]
    assert all(x > y for x, y in zip(his, his[1:])), his
    # each moved boundary is a root of λ_max: the brute-force scan flips there
    g = ps.with_joint(1, a_max=70.0).joints[1]
    hi = fail_bands(g, 4001)[0][1]
    e, bad = brute_force_fails(g)
    assert bad[e < hi - 1e-6].all() and not bad[e > hi + 1e-6].any()


def test_invariant_ellipse_touches_the_first_failure():
    ps = load_parameter_set("example")
    g = ps.joints[0]
    inv = v_invariant_level(g, [[2.0, 2.5]])                # a band away from 0 (synthetic)
    S = reference_transform(g)[0]
    # the largest |e| on {xᵀ S⁻ᵀ S⁻¹ x = c} is √(c (S Sᵀ)₂₂): brute force on the ellipse
    th = np.linspace(0, 2 * np.pi, 200001)
    x = (S @ np.vstack([np.cos(th), np.sin(th)])) * math.sqrt(inv["level"])
    assert np.abs(x[1]).max() == pytest.approx(2.0, rel=1e-9)
    assert np.abs(x[0]).max() == pytest.approx(inv["z_bound"], rel=1e-9)
    assert v_invariant_level(g, [[0.0, 0.3]])["level"] is None


def test_energy_function_decreases_everywhere():
    ps = load_parameter_set("nominal")
    r = analyse_joint(ps.joints[0], n_grid=2001, energy_grid=21)
    en = r["energy"]
    assert en["wdot_max"] <= 0.0 and en["wdot_fd_max_abs_error"] < 1e-4
    assert en["trajectory_W_monotone"] and en["trajectory_final_norm"] < 1e-6
    assert r["fail_bands"][0][0] == 0.0 and r["v_invariant_set"]["level"] is None


def test_cli_json_and_bad_set(tmp_path):
    script = str(ROOT / "scripts" / "smc_stability.py")
    ok = subprocess.run([sys.executable, script, "--set", "example", "--json"], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    res = json.loads(ok.stdout)
    assert res["fail_bands"][0] == [] and len(res["fail_bands"][1]) == 1
    bad = subprocess.run([sys.executable, script, "--set", "nope"], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "allowed: nominal, robust, example" in bad.stderr


# ---------------------------------------------------------------- the discrete-time law (docs/smc.md [D12]–[D14])
def test_discrete_bands_tend_to_lemma_6_1_as_Ts_goes_to_zero():
    from obm_control.smc_stability import discrete_fail_bands, fail_bands
    for setname in ("nominal", "example"):
        for g in load_parameter_set(setname).joints:
            cont = np.array(fail_bands(g, 4001))
            d3, d4 = (np.array(discrete_fail_bands(g, Ts, 801)) for Ts in (1e-3, 1e-4))
            assert cont.shape == d3.shape == d4.shape, (setname, cont, d3, d4)
            gap3, gap4 = np.abs(d3 - cont).max(initial=0.0), np.abs(d4 - cont).max(initial=0.0)
            assert gap4 <= max(1e-4, 0.2 * gap3), (setname, gap3, gap4)          # the edges converge, O(Ts)


def test_discrete_surface_map_is_the_implicit_law_on_a_double_integrator():
    """The analysis' map [D12] (gains a(e), b(e) at both samples) against the law's own kernel on ë = u
    (deadbeat observer, μ = 1, exact readings), started on the surface far out where b(e) varies."""
    import math
    from obm_control.laws.smc import _implicit_joint, observer_gains
    from obm_control.smc_stability import discrete_surface_step
    g = load_parameter_set("nominal").joints[0]
    Ts = 0.01
    row = g.row() + [math.inf, 0.0, 1.0, *observer_gains(Ts, math.inf), 8.0, math.inf]
    G = np.array([row, row])
    e, z = 0.6, -0.2                                  # s = 0: ė = −a e − b z
    v = -float(g.a(e)) * e - float(g.b(e)) * z
    st = np.zeros(20)
    st[2], st[10] = e - Ts * v, v                     # previous estimate: zero innovation at the first sample
    st[0] = z - e * Ts
    zs, es = [], []
    for _ in range(120):
        u = _implicit_joint(G, 0, st, e, 0.0, Ts)
        st[6] = u
        zs.append(st[0]), es.append(e)
        e, v = e + Ts * v + 0.5 * Ts * Ts * u, v + Ts * u
    zz, ee = np.array([zs[0]]), np.array([es[0]])
    for k in range(1, 120):
        zz, ee = discrete_surface_step(g, Ts, zz, ee)
        assert abs(ee[0] - es[k]) < 1e-8 and abs(zz[0] - zs[k]) < 1e-8, k


def test_discrete_energy_function_holds_for_smooth_gains_not_for_the_nominal_joint_1():
    from obm_control.smc_stability import analyse_discrete
    ex = analyse_discrete(load_parameter_set("example"), 0.01, n_grid=201)
    assert all(j["energy"]["dW_max"] <= 1e-12 and j["energy"]["start_level_invariant"] for j in ex["joints"])
    nom = analyse_discrete(load_parameter_set("nominal"), 0.01, n_grid=201)
    j1 = nom["joints"][0]["energy"]
    assert j1["dW_max_in_start_level"] > 1.0 and not j1["trajectory_W_monotone"]    # σb = 0.3: b 1 → 4000
    assert j1["trajectory_final_norm"] < 1e-6                                        # yet it converges
    for j in nom["joints"]:
        assert max(abs(v) for v in j["sliding_eigenvalues_at_0"]) < 1.0
    assert all(r < 1.0 for r in nom["loop_spectral_radius"].values())
