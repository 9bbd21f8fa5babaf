"""The lab rig's effect models against closed forms (issue 20, obm_plant.effects, obm_plant.lab).

Each effect is checked through the lab plant's own kernel where the closed form allows it (arm with
g = 0, D = 0, base at rest), otherwise on the textbook system the closed form is about:

* friction: breakaway torque of joint 2 under a slow torque ramp = F_s; stick–slip period of a mass on a
  spring dragged at constant speed (exact Coulomb/static solution, a scalar root);
* motor: the current loop's time constant 1/(2π f_bw) from the velocity asymptote of a free joint;
* delay: with d = 1 the lab plant is the ideal plant fed τ_{k−1}; d = 1/2 the ideal plant switching
  mid-interval; all effects off, the ideal plant bit for bit;
* I²t: the foldback time t_peak (τp² − τc²)/(τ² − τc²) of a constant overload;
* compliance: the two-mass mode of the arm against the generalised eigenvalue problem K v = ω² M v;
* edge noise: the flicker probability Φ(−d/σ) at a distance d from a count boundary.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.stats import norm

from obm_plant.base_motion import make_base_motion
from obm_plant.dynamics import mass_matrix
from obm_plant.effects.compliance import two_mass_frequency
from obm_plant.effects.delay import delay_substeps
from obm_plant.effects.friction import k_lugre_update, steady_friction
from obm_plant.integrator import base_stages
from obm_plant.lab import STH, LabConfig, LabPlant, resolve_lab
from obm_plant.params import load_rig_params
from obm_plant.plant import Plant

OFF = {"friction": False, "motor": False, "delay": False, "encoder_noise": False, "compliance": False}
TS = 0.01


def _cfg(**effects) -> LabConfig:
    return resolve_lab({"profile": "lab", "effects": {**OFF, **effects}})


def _params(**kw):
    return load_rig_params().replace(**{"g": 0.0, "D1": 0.0, "D2": 0.0, **kw})


def _lab(cfg, params=None, **kw) -> LabPlant:
    return LabPlant(params or _params(), make_base_motion("none"), cfg, substeps=cfg.substeps, **kw)


def _step(plant, tau, k):
    st = base_stages(plant.base_motion, k * TS, TS, plant.nsub)
    plant.advance(np.asarray(tau, float), TS, st)


# ----------------------------------------------------------------------------- friction
def test_breakaway_torque_of_joint2_is_the_static_friction():
    """A slow torque ramp on joint 2 (0.2 mN m/s) moves it only once the torque reaches F_s."""
    cfg = _cfg(friction={"coulomb_Nm": [2e-3, 0.4e-3], "breakaway_Nm": [3e-3, 0.6e-3], "stribeck_rad_s": [0.01, 0.01]})
    plant = _lab(cfg)
    rate, k = 0.2e-3, 0
    while True:
        tau2 = rate * (k + 1) * TS
        _step(plant, (0.0, tau2), k)
        k += 1
        if abs(plant.x[3]) > 0.02:               # sliding (bristle creep stays far below 0.02 rad/s)
            break
        assert tau2 < 1e-3, "joint 2 never broke away"
    assert tau2 == pytest.approx(0.6e-3, rel=0.03)
    assert abs(plant.x[2]) < 1e-3                # joint 1 held by its own (larger) friction


def _stick_slip_closed_form(m, k, V, Fs, Fc):
    """Period of the stick–slip cycle of mass m on a spring k whose end moves at V, Coulomb Fc, static Fs."""
    w = math.sqrt(k / m)
    g = lambda t: V * (1.0 - math.cos(w * t)) + (Fs - Fc) * (w / k) * math.sin(w * t)   # mass velocity
    t_slip = brentq(g, math.pi / w, 2.0 * math.pi / w - 1e-9)
    y_end = Fc / k + (Fs - Fc) / k * math.cos(w * t_slip) + V / w * math.sin(w * t_slip)
    return t_slip + (Fs - k * y_end) / (k * V)


@nb.njit(cache=False)
def _drag(m, kspring, V, Fs, Fc, vs, s0, s1, h, n):
    """Mass m on a spring whose end moves at V, LuGre friction, symplectic Euler: the slip onsets
    (mass velocity rising through 3 V) and the spring force at each."""
    x = v = z = 0.0
    starts, forces = [], []
    sliding = False
    for i in range(n):
        t = i * h
        z, F = k_lugre_update(z, v, h, Fc, Fs, vs, s0, s1, 0.0)
        v += h * (kspring * (V * t - x) - F) / m
        x += h * v
        if not sliding and v > 3.0 * V:
            sliding = True
            starts.append(t)
            forces.append(kspring * (V * t - x))
        elif sliding and v < 0.1 * V:
            sliding = False
    return np.array(starts), np.array(forces)


def test_stick_slip_period_of_a_dragged_mass():
    """Period of the stick–slip cycle against the exact static/Coulomb solution (Stribeck velocity
    below the slip speeds, drive speed V slow enough that the bristles' creep does not lower the
    breakaway), and the spring force at slip onset against F_s."""
    m, kspring, V, Fs, Fc, vs, s0 = 1.0, 100.0, 0.002, 1.5, 1.0, 1e-3, 1e6
    s1 = 2.0 * 0.5 * math.sqrt(s0 * m)
    h, T = 2e-5, 30.0
    starts, forces = _drag(m, kspring, V, Fs, Fc, vs, s0, s1, h, int(T / h))
    periods = np.diff(starts[1:])                    # the first cycle starts from rest at zero force
    assert len(periods) >= 3
    assert np.allclose(forces[1:], Fs, rtol=0.01)
    expected = _stick_slip_closed_form(m, kspring, V, Fs, Fc)
    assert np.allclose(periods, expected, rtol=0.02), (periods, expected)


def test_friction_is_bounded_at_zero_velocity_and_sliding_is_stribeck():
    """At v = 0 the torque is the bristle spring (no sign(v)); in steady sliding g(v)sign(v)."""
    z, F = k_lugre_update(0.0, 0.0, 1e-3, 1.0, 1.5, 0.01, 1e4, 10.0, 0.0)
    assert (z, F) == (0.0, 0.0)
    for v in (0.003, 0.01, 0.1, -0.05):
        z = 0.0
        for _ in range(2000):
            z, F = k_lugre_update(z, v, 1e-3, 1.0, 1.5, 0.01, 1e4, 10.0, 0.0)
        assert F == pytest.approx(math.copysign(1.0 + 0.5 * math.exp(-(v / 0.01) ** 2), v), rel=1e-9)
        assert F == pytest.approx(steady_friction(v, 1.0, 1.5, 0.01), rel=1e-9)


def test_lugre_update_is_stable_at_any_step():
    """|z| never exceeds max(|z0|, g/σ0) whatever σ0|v|h/g (the explicit update would blow up)."""
    for h in (1e-4, 1e-2, 1.0):
        z = 0.0
        for v in np.sin(np.linspace(0, 50, 500)) * 10.0:
            z, F = k_lugre_update(z, float(v), h, 1.0, 1.5, 0.01, 1e6, 0.0, 0.0)
            assert abs(z) <= 1.5 / 1e6 * (1 + 1e-12)


# ----------------------------------------------------------------------------- motor
def test_current_loop_time_constant_from_the_velocity_asymptote():
    """Torque step τ0 on joint 2 of the free arm (g = 0, D = 0): q̇(t) = M⁻¹[0, τ0] (t − T(1 − e^{−t/T})),
    so t − q̇2/c → T = 1/(2π f_bw) (c the initial-acceleration coefficient)."""
    bw = 20.0
    cfg = _cfg(motor={"bandwidth_hz": [bw, bw], "i2t": False})
    p = _params()
    plant = _lab(cfg, p)
    tau0 = 1e-3
    c = np.linalg.solve(mass_matrix(p, (0.0, 0.0)), [0.0, tau0])[1]
    n = 12
    for k in range(n):
        _step(plant, (0.0, tau0), k)
    t = n * TS
    T_est = t - plant.x[3] / c
    T = 1.0 / (2 * math.pi * bw)
    assert T_est == pytest.approx(T * (1 - math.exp(-t / T)), rel=5e-3)


@pytest.mark.parametrize("tau", [0.2, 0.15])
def test_i2t_foldback_time_of_a_constant_overload(tau):
    tc, tp, tpk = 0.113, 0.2625, 0.1
    cfg = _cfg(motor={"bandwidth_hz": [0.0, 0.0], "i2t": True, "continuous_Nm": [tc, 0.017],
                      "peak_Nm": [tp, 0.0269], "t_peak_s": tpk})
    plant = _lab(cfg)
    k = 0
    while not plant.status()["foldback"][0]:
        _step(plant, (tau, 0.0), k)
        k += 1
        assert k < 200
    expected = tpk * (tp**2 - tc**2) / (tau**2 - tc**2)
    assert abs(k * TS - expected) <= TS                   # folded back within the interval it is due
    _step(plant, (tau, 0.0), k)
    assert plant.status()["motor_torque_Nm"][0] == pytest.approx(tc, rel=1e-12)   # limited to continuous


# ----------------------------------------------------------------------------- delay
def test_all_effects_off_is_the_ideal_plant_bit_for_bit():
    cfg = _cfg()
    p = load_rig_params()
    lab, ideal = _lab(cfg, p), Plant(p, make_base_motion("none"), substeps=cfg.substeps)
    rng = np.random.default_rng(3)
    for k in range(50):
        u = rng.uniform(-0.05, 0.05, 2) * [1, 0.1]
        _step(lab, u, k)
        _step(ideal, u, k)
        assert np.array_equal(lab.x, ideal.x)


def test_one_sample_delay_applies_command_k_at_k_plus_1():
    cfg = _cfg(delay={"fraction": 1.0})
    p = load_rig_params()
    lab, ideal = _lab(cfg, p), Plant(p, make_base_motion("none"), substeps=cfg.substeps)
    u = [np.array([0.01 * (k == 3), -0.002 * (k in (3, 4))]) for k in range(20)]
    for k in range(20):
        _step(lab, u[k], k)
        _step(ideal, u[k - 1] if k else np.zeros(2), k)
        assert np.array_equal(lab.x, ideal.x)
    assert lab.x[0] != 0.0


def test_half_sample_delay_switches_mid_interval():
    cfg = _cfg(delay={"fraction": 0.5})
    p = load_rig_params()
    lab, ideal = _lab(cfg, p), Plant(p, make_base_motion("none"), substeps=cfg.substeps)
    nsub, half = cfg.substeps, delay_substeps(0.5, cfg.substeps)
    prev = np.zeros(2)
    for k in range(10):
        u = np.array([0.01 * math.sin(k), 0.001 * math.cos(k)])
        _step(lab, u, k)
        qb, dqb, ddqb = base_stages(ideal.base_motion, k * TS, TS, nsub)
        a, b = slice(0, 2 * half + 1), slice(2 * half, 2 * nsub + 1)
        ideal.advance(prev, TS * half / nsub, (qb[a], dqb[a], ddqb[a]), nsub=half)
        ideal.advance(u, TS * (nsub - half) / nsub, (qb[b], dqb[b], ddqb[b]), nsub=nsub - half)
        assert np.allclose(lab.x, ideal.x, rtol=0, atol=1e-15)
        prev = u


# ----------------------------------------------------------------------------- compliance
def test_two_mass_frequency_of_the_arm():
    """Free vibration of the arm with the link-2 spring (g = 0, c = 0, no commands) against the
    generalised eigenvalue problem of blockdiag(M(0), J_m) and the spring's stiffness matrix."""
    k, Jm = 2.0, 2e-5
    cfg = _cfg(compliance={"stiffness_Nm_rad": k, "damping_Nms_rad": 0.0, "motor_inertia_kgm2": Jm, "encoder": "link"})
    p = _params()
    plant = _lab(cfg, p)
    plant.S[STH] = 1e-4                        # motor 0.1 mrad ahead of the link, all at rest
    sig = []
    for kk in range(30):
        _step(plant, (0.0, 0.0), kk)
        sig.append(plant.S[STH] - plant.x[1])
    Mfull = np.zeros((3, 3))
    Mfull[:2, :2] = mass_matrix(p, (0.0, 0.0))
    Mfull[2, 2] = Jm
    K = k * np.array([[0, 0, 0], [0, 1, -1], [0, -1, 1]])
    w = math.sqrt(max(np.linalg.eigvals(np.linalg.solve(Mfull, K)).real))
    s = np.array(sig)
    # the deflection θm − q2 of the single non-zero mode is A cos(w t): compare samples
    t = (np.arange(len(s)) + 1) * TS
    assert np.allclose(s, 1e-4 * np.cos(w * t), atol=2e-6), (w, s[:5])
    # the textbook two-mass value with link 2's inertia about its joint (link 1 free changes it)
    assert two_mass_frequency(k, Jm, p.m2 * p.a2**2 + p.J2) == pytest.approx(
        math.sqrt(k * (1 / Jm + 1 / (p.m2 * p.a2**2 + p.J2))), rel=1e-12)


# ----------------------------------------------------------------------------- encoder edge noise
@pytest.mark.parametrize("d_quanta", [0.0, 0.05, 0.1, 0.3])
def test_edge_flicker_probability(d_quanta):
    sigma = 0.05
    cfg = _cfg(encoder_noise={"sigma_quanta": sigma})
    p = load_rig_params()
    res = p.encoder_res
    plant = _lab(cfg, p, noise_seed=7)
    q = (10 + 0.5 - d_quanta) * res                 # d quanta below the boundary between counts 10 and 11
    plant.x[:] = (q, q, 0.0, 0.0)
    n = 4000
    reads = np.array([plant.measure(0.0)[1:] for _ in range(n)]).ravel()
    frac = np.mean(np.isclose(reads, 11 * res))
    assert set(np.round(reads / res).astype(int)) <= {10, 11}
    expected = norm.sf(d_quanta / sigma)
    assert abs(frac - expected) <= 4 * math.sqrt(max(expected * (1 - expected), 1e-4) / (2 * n)) + 1e-3
