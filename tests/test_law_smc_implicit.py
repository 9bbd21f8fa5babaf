"""The discrete-time SMC-RSSI (SMC-RSSI-implicit, docs/smc.md [D1]–[D11]) against closed forms on a double
integrator, its limit Ts → 0, the registry / node / scenario plumbing, and the torque-chatter measure."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from obm_control.laws import LawError, law_from_parameters, law_parameters, make_law
from obm_control.laws.smc import (IMPLICIT_NAMES, ImplicitSmcLaw, _implicit_joint, _rssi_joint, implicit_loop_matrix,
                                  implicit_spectral_radius, load_parameter_set, observer_gains, sampling_period_limit)

ROOT = Path(__file__).resolve().parents[1]
A, B, K = 20.0, 64.0, 6.0          # constant surface gains with real sliding eigenvalues −4, −16; switching gain


def _gains(Ts, *, layer=1.0, omega=math.inf, a=A, b=B, k=K, reaching=0.0):
    """One joint's row of the implicit kernel: constant a, b (σ unused), k, no torque limit, deadbeat observer."""
    L = observer_gains(Ts, omega)
    row = [a, a, 1.0, b, b, 1.0, k, math.inf, reaching, layer, *L, 3.0, math.inf]
    return np.array([row, row])


def _double_integrator(Ts, n, e0, d=0.0, *, law="implicit", **kw):
    """ë = u + d under ZOH (exact), regulation to r = 0 from e(0) = e0, ė(0) = 0, ∫e(0) = 0; the law sees e exactly.

    Returns (e, v, I, u, s_true, s_law, sigma) per sample; s_true = ė + a e + b ∫e of the *true* state."""
    g = _gains(Ts, **kw)
    st = np.zeros(20)
    st[2], st[10], st[14] = e0, 0.0, 0.0          # implicit: previous estimate (e0, 0, 0): zero innovation at k = 0
    st[0] = -e0 * Ts                              # ∫e becomes 0 at the first sample
    ex = np.array([-e0 * Ts, 0.0, e0, 0.0, 0.0, 0.0])   # explicit: ∫e, e_prev (ė(0) = 0)
    e, v, I = e0, 0.0, 0.0
    out = []
    for _ in range(n):
        if law == "implicit":
            u = _implicit_joint(g, 0, st, e, 0.0, Ts)
            st[6] = u                             # the applied acceleration (k_smc_rssi_implicit_step's [D9])
            s_law, sig = st[4], st[8]
            I = st[0]
        else:
            u = _rssi_joint(g[:, :7].copy(), 0, ex, e, Ts, 0.0)
            s_law, sig = ex[4], np.sign(ex[4])
            I = ex[0]
        out.append((e, v, I, u, v + A * e + B * I, s_law, sig))
        e, v = e + Ts * v + 0.5 * Ts * Ts * (u + d), v + Ts * (u + d)
    return np.array(out).T


@pytest.mark.parametrize("d", [0.0, 2.5])
def test_reaching_saturates_then_the_surface_is_hit_exactly(d):
    """Outside the reach of one step (|s_k| > k Ts) σ = ±1 and s falls by exactly k Ts per sample; the first
    sample within reach puts s_{k+1} = 0 exactly, and it stays 0 (a constant disturbance |d| < k included)."""
    Ts = 0.01
    e, v, I, u, s, s_law, sig = _double_integrator(Ts, 300, 0.2, d)
    k0 = 3                                        # the deadbeat observer has seen d after three samples
    np.testing.assert_allclose(s_law[k0:], s[k0:], atol=1e-9)          # the law's s is the true one
    far = np.flatnonzero(np.abs(s[k0:-1]) > K * Ts) + k0
    assert far.size > 5 and np.all(np.abs(sig[far]) == 1.0)
    np.testing.assert_allclose(np.diff(s)[far], -K * Ts * np.sign(s[far]), atol=1e-9)   # s_{k+1} = s_k − kTs sgn s_k
    hit = far[-1] + 1                             # the first sample within reach
    assert abs(s[hit]) <= K * Ts and abs(sig[hit]) < 1.0
    assert np.abs(s[hit + 1:]).max() < 1e-9      # on the surface from the next sample on, exactly
    # reaching time: |s| falls from s(k0) by kTs per sample
    n_reach = hit + 1 - k0
    assert n_reach == math.ceil(abs(s[k0]) / (K * Ts)) or n_reach == math.ceil(abs(s[k0]) / (K * Ts)) + 1


def test_sliding_phase_is_the_closed_form_and_the_control_does_not_chatter():
    """On s = 0 the trajectory is the linear recurrence e_{k+1} = e_k + Ts/2 (ė_k + ė_{k+1}), ė = −a e − b ∫e,
    ∫e_{k+1} = ∫e_k + Ts e_{k+1} (solved in closed form), the control converges to −d monotonically
    (no sign alternation); the explicit law on the same plant alternates its switching term every sample."""
    Ts, d = 0.01, 2.5
    e, v, I, u, s, _, _ = _double_integrator(Ts, 400, 0.2, d)
    k1 = int(np.flatnonzero(np.abs(s) < 1e-9)[3])
    # closed form: x_{k+1} = M x_k with x = (e, ∫e) from the implicit trapezoid/rectangle pair
    lhs = np.array([[1.0 + Ts / 2 * A, Ts / 2 * B], [-Ts, 1.0]])
    rhs = np.array([[1.0 - Ts / 2 * A, -Ts / 2 * B], [0.0, 1.0]])
    M = np.linalg.solve(lhs, rhs)
    x = np.array([e[k1], I[k1]])
    for k in range(k1, 400):
        assert abs(e[k] - x[0]) < 1e-9 and abs(I[k] - x[1]) < 1e-9, k
        x = M @ x
    assert np.all(np.abs(np.linalg.eigvals(M)) < 1.0)
    du = np.diff(u[k1:])
    assert np.count_nonzero(np.diff(np.sign(du[np.abs(du) > 1e-12])) != 0) <= 2        # monotone, at most 2 turns
    assert abs(u[-1] + d) < 1e-4 * d                   # → −d at the slow sliding pole (0.96 per sample)
    # the explicit law (same plant, same Ts) chatters: its switching term changes sign at most samples
    *_, sig_ex = _double_integrator(Ts, 400, 0.2, d, law="explicit")
    late = sig_ex[200:]
    assert np.mean(late[1:] != late[:-1]) > 0.3


def test_gao_reaching_law_chatters_where_the_implicit_sign_does_not():
    """[D10]: σ = sgn(s) (Gao, explicit) leaves a band |s| ≤ k Ts with s alternating in sign."""
    Ts = 0.01
    *_, s, _, sig = _double_integrator(Ts, 400, 0.2, 0.0, reaching=1.0)
    late = s[200:]
    assert np.abs(late).max() <= K * Ts * (1 + 1e-9) and np.abs(late).max() > 0.1 * K * Ts
    assert np.mean(np.sign(late[1:]) != np.sign(late[:-1])) > 0.8


def test_converges_to_the_explicit_law_as_Ts_goes_to_zero():
    """Same plant and start: the implicit and explicit trajectories of e(t) approach each other as Ts → 0
    (both discretise the same Filippov solution), roughly linearly in Ts."""
    T = 0.6
    gaps = []
    for Ts in (2e-3, 5e-4, 1.25e-4):
        n = int(round(T / Ts))
        ei = _double_integrator(Ts, n, 0.05)[0]
        ee = _double_integrator(Ts, n, 0.05, law="explicit")[0]
        gaps.append(np.abs(ei - ee).max() / 0.05)
    assert gaps[0] > gaps[1] > gaps[2] and gaps[2] < 0.25 * gaps[0], gaps
    assert gaps[2] < 0.02


def test_linearised_loop_is_stable_at_every_period_the_explicit_one_is_not():
    ps = load_parameter_set("nominal")
    assert sampling_period_limit(ps) < 0.01                            # the explicit law cannot run at 10 ms
    for Ts in (1e-3, 5e-3, 1e-2, 2e-2, 5e-2):
        assert implicit_spectral_radius(ps, Ts) < 1.0, Ts
    # the loop matrix is the law's: with the observer deadbeat, inside the layer (μ = 1) the surface is
    # deadbeat and the remaining poles are those of the closed form above (trapezoid/rectangle pair)
    Ts = 0.01
    ev = np.linalg.eigvals(implicit_loop_matrix(A, B, Ts, observer_gains(Ts, math.inf), 1.0))
    lhs = np.array([[1.0 + Ts / 2 * A, Ts / 2 * B], [-Ts, 1.0]])
    rhs = np.array([[1.0 - Ts / 2 * A, -Ts / 2 * B], [0.0, 1.0]])
    sl = np.linalg.eigvals(np.linalg.solve(lhs, rhs))
    nz = np.sort_complex(ev[np.abs(ev) > 1e-3])       # (the deadbeat zeros are a Jordan block: ~1e-5)
    np.testing.assert_allclose(np.sort_complex(sl), nz, atol=1e-8)


def test_observer_gains_place_the_poles():
    Ts = 0.01
    A3 = np.array([[1.0, Ts, Ts * Ts / 2], [0.0, 1.0, Ts], [0.0, 0.0, 1.0]])
    C = np.array([[1.0, 0.0, 0.0]])
    for omega in (40.0, 150.0):
        L = observer_gains(Ts, omega)
        ev = np.linalg.eigvals((np.eye(3) - np.outer(L, C)) @ A3)
        np.testing.assert_allclose(np.abs(ev), math.exp(-omega * Ts), rtol=1e-3)
    L2 = observer_gains(Ts, 150.0, disturbance=False)
    assert L2[2] == 0.0
    ev = np.linalg.eigvals((np.eye(2) - np.outer(L2[:2], C[:, :2])) @ A3[:2, :2])
    np.testing.assert_allclose(np.abs(ev), math.exp(-1.5), rtol=1e-3)


# ---------------------------------------------------------------- plumbing
def test_registered_everywhere_laws_are():
    from obm_plant import schema
    from obm_plant.params import load_rig_params
    from obm_plant.scenario import load_scenario
    nominal = load_rig_params()
    assert set(IMPLICIT_NAMES) <= set(schema.SMC_NAMES)
    sc = load_scenario("attitude_global_double", controller="SMC-RSSI-implicit")       # Ts = 10 ms
    law = make_law("SMC-RSSI-implicit", sc, nominal)
    assert isinstance(law, ImplicitSmcLaw) and law.parameters.set == "nominal"
    assert make_law("SMC-RSSI-implicit-robust", sc, nominal).parameters.set == "robust"
    # the controller node's mapping (controller.type smc, controller.design NAME)
    assert law_parameters("SMC-RSSI-implicit") == ("smc", "SMC-RSSI-implicit")
    law = law_from_parameters("smc", "SMC-RSSI-implicit-robust", sc, nominal)
    assert isinstance(law, ImplicitSmcLaw) and law.parameters.set == "robust"
    np.testing.assert_allclose(law.tau_max, nominal.tau_max)
    with pytest.raises(LawError, match="has no boundary layer"):
        law_from_parameters("smc", "SMC-RSSI-implicit", sc, nominal, 0.05)
    # the scenario's torque-limit scale reaches the law's memory of the applied torque [D9]
    sc5 = load_scenario("attitude_global_double", controller="SMC-RSSI-implicit", torque_limit_scale=5.0)
    np.testing.assert_allclose(make_law("SMC-RSSI-implicit", sc5, nominal).tau_max, 5 * np.asarray(nominal.tau_max))


def test_simulate_cli_runs_it_at_100hz_and_reports_the_chatter():
    out = subprocess.run([sys.executable, "-m", "obm_control.apps.simulate", "attitude_global_double",
                          "--controller", "SMC-RSSI-implicit", "--json"], capture_output=True, text=True, cwd=ROOT,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    m = json.loads(out.stdout)
    assert m["controller"] == "SMC-RSSI-implicit" and m["sampling_period"] == 0.01
    assert m["rmse"] < 0.3                                                           # 0.18° encoders: ~0.19°
    hf = m["torque_rms_above_20hz"]
    assert len(hf) == 2 and all(0.0 < x < 0.05 for x in hf)


# ---------------------------------------------------------------- the chatter measure
def test_torque_rms_above_20hz_of_a_sum_of_sinusoids():
    """On-bin sinusoids: exactly √(Σ A²/2) of those above the cutoff; off-bin: within 3 % (leakage)."""
    from obm_control.metrics import torque_rms_above
    Ts = 1e-3
    t = np.arange(0, 20000 + 1) * Ts                       # window: last 4 s, 4001 samples
    n, T = 4001, 4001 * Ts
    f = lambda m: m / T                                    # noqa: E731  bin frequencies of the window
    start = len(t) - n
    tw = t - t[start]
    x1 = 0.3 + 0.1 * np.sin(2 * np.pi * f(20) * tw) + 0.02 * np.sin(2 * np.pi * f(200) * tw + 0.3) \
        + 0.01 * np.cos(2 * np.pi * f(1200) * tw)
    x2 = 0.05 * np.sin(2 * np.pi * f(79) * tw) + 0.004 * np.sin(2 * np.pi * f(81) * tw)   # 19.75 Hz, 20.25 Hz
    hf = torque_rms_above(t, np.column_stack([x1, x2]), 20.0)
    assert hf[0] == pytest.approx(math.sqrt((0.02**2 + 0.01**2) / 2), rel=1e-9)
    assert hf[1] == pytest.approx(0.004 / math.sqrt(2), rel=1e-9)                    # 19.75 Hz is below
    # off-bin lines far from the cutoff
    x3 = 0.1 * np.sin(2 * np.pi * 3.3 * t) + 0.03 * np.sin(2 * np.pi * 137.7 * t)
    assert torque_rms_above(t, np.column_stack([x3, x3]), 20.0)[0] == pytest.approx(0.03 / math.sqrt(2), rel=0.03)


@pytest.mark.parametrize("tau0", [None, (0.05, -0.01)])
def test_reset_puts_the_surface_at_the_operating_point(tau0):
    """After reset (with or without the applied torque of a bumpless switch) the first sample has zero
    innovation (d̂ = 0) and s = 0; with τ0 the remembered acceleration is M_n⁻¹(τ0 − C_n q̇ − D q̇ − G_n)."""
    from obm_control.laws.base import Observation
    from obm_plant.params import load_rig_params
    from obm_plant.scenario import load_scenario
    nominal = load_rig_params()
    law = make_law("SMC-RSSI-implicit", load_scenario("attitude_global_double", controller="SMC-RSSI-implicit"),
                   nominal)
    q, dq, r, dr = np.array([0.4, 0.9]), np.array([0.2, -0.1]), np.array([0.41, 0.88]), np.array([0.05, 0.0])
    obs = Observation(0.0, q, dq, 0.1, 0.0, r, dr, np.zeros(2), r - q, 0.01, "attitude_global")
    law.reset(obs, None if tau0 is None else np.array(tau0))
    if tau0 is not None:
        from obm_plant.dynamics import k_coriolis, k_gravity, k_mass
        p = nominal.packed()
        M11, M12, M22 = k_mass(p, q[1])
        c = np.array(k_coriolis(p, q[1], dq[0], dq[1])) + np.array([p[8], p[9]]) * dq + np.array(k_gravity(p, q[0], q[1], 0.1))
        u0 = np.linalg.solve(np.array([[M11, M12], [M12, M22]]), np.array(tau0) - c)
        np.testing.assert_allclose(law._st[6:8], u0, rtol=1e-12)
    law.step(obs)
    assert np.abs(law.s).max() < 1e-9 and np.abs(law.disturbance_estimate).max() < 1e-9
