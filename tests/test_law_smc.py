"""SMC-RSSI and SMC-I laws (OBM_SPEC §9, [6.3]–[6.22]): gains, the sliding condition, two code paths,
parameter sets and bad input, 1 kHz closed loops."""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from obm_control.laws import LawError, law_from_parameters, law_parameters, make_law
from obm_control.laws.base import Observation
from obm_control.laws.smc import (SET_NAMES, SmcLaw, check_sampling_period, dgain, gain, linear_loop_matrix,
                                  load_parameter_set, max_sampling_period, sampling_period_limit)


@pytest.fixture(scope="module")
def example():
    return load_parameter_set("example")


@pytest.fixture(scope="module")
def nominal_set():
    return load_parameter_set("nominal")


def test_parameter_sets_are_tables_6_1_and_6_2():
    table = {"example": [(5, 40, 0.7, 80, 350, 0.7, 6), (5, 80, 0.7, 100, 700, 0.7, 4)],
             "nominal": [(25, 25, None, 1, 4000, 0.3, 6), (30, 30, None, 1, 1500, 0.7, 4)],
             "robust": [(25, 25, None, 1, 4000, 0.3, 12), (30, 30, None, 1, 1500, 0.7, 45)]}
    for name in SET_NAMES:
        ps = load_parameter_set(name)
        got = [(g.a_min, g.a_max, g.sigma_a, g.b_min, g.b_max, g.sigma_b, g.k) for g in ps.joints]
        assert got == table[name], name


def test_gain_derivatives_against_finite_differences(example):
    e = np.linspace(-3.0, 3.0, 601)
    h = 1e-6
    for g in example.joints:
        for f, df in ((g.a, g.da), (g.b, g.db)):
            fd = (f(e + h) - f(e - h)) / (2 * h)
            np.testing.assert_allclose(df(e), fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
        # closed form at the extremes: a(0) = a_max, a(±∞) → a_min
        assert float(g.a(0.0)) == g.a_max and float(g.b(40.0)) == pytest.approx(g.b_min, abs=1e-12)
    # large arguments stay finite (cosh overflow guarded)
    assert np.isfinite(dgain(1e6, 1.0, 2.0, 1e-3)) and gain(-1e6, 1.0, 2.0, 1e-3) == pytest.approx(1.0)


def _spec_model_sympy():
    """M_n, C_n q̇, D, G_n(q, qb) of [2.2]–[2.5] in sympy, typed in from the spec (independent of obm_plant)."""
    from obm_plant.params import load_rig_params
    p = load_rig_params()
    q1, q2, dq1, dq2, qb = sp.symbols("q1 q2 dq1 dq2 qb", real=True)
    J1, J2, m1, m2, a1, a2, l1, D1, D2, g = (sp.nsimplify(v) for v in
                                              (p.J1, p.J2, p.m1, p.m2, p.a1, p.a2, p.l1, p.D1, p.D2, p.g))
    M = sp.Matrix([[m1 * a1**2 + m2 * (a2**2 + l1**2 + 2 * a2 * l1 * sp.cos(q2)) + J1 + J2,
                    m2 * (a2**2 + a2 * l1 * sp.cos(q2)) + J2],
                   [m2 * (a2**2 + a2 * l1 * sp.cos(q2)) + J2, m2 * a2**2 + J2]])
    Cdq = sp.Matrix([-m2 * a2 * l1 * sp.sin(q2) * dq2 * (2 * dq1 + dq2), m2 * a2 * l1 * sp.sin(q2) * dq1**2])
    G = sp.Matrix([-(m1 * a1 * sp.sin(qb + q1) + m2 * (l1 * sp.sin(qb + q1) + a2 * sp.sin(qb + q1 + q2))) * g,
                   -m2 * a2 * sp.sin(qb + q1 + q2) * g])
    Ddq = sp.Matrix([D1 * dq1, D2 * dq2])
    return (q1, q2, dq1, dq2, qb), M, Cdq + Ddq + G


def _sdot_sympy(gains, e_val, de_val, I_val, dde_val):
    """ṡ of s = ė + a(e) e + b(e) ∫e, differentiated symbolically, at given e, ė, ∫e, ë."""
    t = sp.Symbol("t", real=True)
    e, I = sp.Function("e")(t), sp.Function("I")(t)

    def g(lo, hi, sig):
        return lo + (hi - lo) / sp.cosh(e / sig)
    s = e.diff(t) + g(gains.a_min, gains.a_max, gains.sigma_a or 1) * e + g(gains.b_min, gains.b_max, gains.sigma_b or 1) * I
    sdot = s.diff(t).subs(I.diff(t), e)
    vals = {e.diff(t, 2): dde_val}
    sdot = sdot.subs(vals).subs(e.diff(t), de_val).subs({e: e_val, I: I_val})
    sval = s.subs(e.diff(t), de_val).subs({e: e_val, I: I_val})
    return float(sdot), float(sval)


def _obs(q, dq, qb, r, dr, Ts=1e-3):
    q, dq, r, dr = (np.asarray(x, float) for x in (q, dq, r, dr))
    return Observation(0.0, q, dq, qb, 0.0, r, dr, np.zeros(2), r - q, Ts, "attitude_local")


@pytest.mark.parametrize("setname,phi", [("example", 0.0), ("nominal", 0.0), ("example", 0.5)])
def test_sliding_condition_on_the_exact_nominal_plant(nominal, setname, phi):
    """With q̈ = M_n⁻¹(τ − C_n q̇ − D q̇ − G_n) (sympy model), ṡ = −k sgn(s) − r̈ (or −k sat(s/φ) − r̈)."""
    ps = load_parameter_set(setname)
    syms, M, rest = _spec_model_sympy()
    rng = np.random.default_rng(3)
    for _ in range(6):
        q, dq = rng.uniform(-1.5, 1.5, 2), rng.uniform(-3, 3, 2)
        r, dr, ddr = rng.uniform(-1.5, 1.5, 2), rng.uniform(-2, 2, 2), rng.uniform(-5, 5, 2)
        qb, I, Ts = float(rng.uniform(-0.3, 0.3)), rng.uniform(-0.05, 0.05, 2), 1e-3
        law = SmcLaw(ps, nominal, boundary_layer=phi, Ts=Ts)
        e, de = q - r, dq - dr
        # state such that the sample's backward difference is ė and its running sum is ∫e exactly
        law._st[:] = [I[0] - e[0] * Ts, I[1] - e[1] * Ts, e[0] - de[0] * Ts, e[1] - de[1] * Ts, 0, 0]
        tau = law.step(_obs(q, dq, qb, r, dr, Ts))
        sub = dict(zip(syms, (*q, *dq, qb)))
        ddq = np.array((M.subs(sub).inv() * (sp.Matrix(tau) - rest.subs(sub))).evalf(), dtype=float).ravel()
        for j in range(2):
            sdot, s = _sdot_sympy(ps.joints[j], e[j], de[j], I[j], ddq[j] - ddr[j])
            assert law.s[j] == pytest.approx(s, rel=1e-9, abs=1e-12)
            sw = np.sign(s) if phi == 0 else np.clip(s / phi, -1, 1)
            assert sdot == pytest.approx(-ps.joints[j].k * sw - ddr[j], rel=1e-7, abs=1e-7)


def test_a_switch_enters_the_surface_with_the_equivalent_control(nominal, nominal_set):
    """A switch into SMC-RSSI (``reset(obs, tau0)``: another law held the plant) puts s at 0 and its first
    torque is the equivalent control: on the exact nominal plant (sympy) ṡ = −r̈, no k·sgn(s) term
    (s is zero up to rounding; sgn(0) ∈ [−1, 1] contains 0). A run's start (``tau0`` None) keeps the
    printed law: ṡ + r̈ = −k sgn(s) with the rounding-level s. The sample after the entry has the full
    switching term again."""
    ps = nominal_set
    syms, M, rest = _spec_model_sympy()
    rng = np.random.default_rng(11)
    for _ in range(4):
        q, dq = rng.uniform(-1.5, 1.5, 2), rng.uniform(-3, 3, 2)
        r, dr = rng.uniform(-1.5, 1.5, 2), rng.uniform(-2, 2, 2)
        qb, Ts = float(rng.uniform(-0.3, 0.3)), 1e-3
        obs = _obs(q, dq, qb, r, dr, Ts)

        def sdots(law, o):
            tau = law.step(o)
            sub = dict(zip(syms, (*o.q, *o.dq, o.qb)))
            ddq = np.array((M.subs(sub).inv() * (sp.Matrix(tau) - rest.subs(sub))).evalf(), dtype=float).ravel()
            e, I = o.q - o.r, law.integral
            return [_sdot_sympy(ps.joints[j], e[j], (o.dq - o.dr)[j], I[j], ddq[j]) for j in range(2)]
        entry = SmcLaw(ps, nominal, Ts=Ts)
        entry.reset(obs, np.zeros(2))
        for j, (sdot, s) in enumerate(sdots(entry, obs)):
            assert abs(s) < 1e-9
            assert sdot == pytest.approx(0.0, abs=1e-6), (j, sdot)          # ṡ = −r̈ with r̈ = 0
        start = SmcLaw(ps, nominal, Ts=Ts)
        start.reset(obs, None)
        for j, (sdot, s) in enumerate(sdots(start, obs)):
            assert abs(s) < 1e-9
            assert abs(sdot) == pytest.approx(ps.joints[j].k, rel=1e-6) or abs(sdot) < 1e-6
        nxt = _obs(q + dq * Ts, dq, qb, r + dr * Ts, dr, Ts)             # the following sample
        for j, (sdot, s) in enumerate(sdots(entry, nxt)):
            assert sdot == pytest.approx(-ps.joints[j].k * np.sign(s), rel=1e-5, abs=1e-5), (j, sdot, s)


def test_smci_equals_rssi_with_constant_gains(nominal, nominal_set):
    """SMC-I (constant-gain kernel) == SMC-RSSI (cosh kernel) with a_min = a_max, b_min = b_max, closed loop."""
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    sc = load_scenario("attitude_local_single", Ts=1e-3, duration=12.0, resolution_deg=0.0018)
    const = nominal_set.constant()
    assert all(g.a_min == g.a_max and g.b_min == g.b_max for g in const.joints)
    a = simulate(scenario=sc, law=SmcLaw(nominal_set, nominal, constant=True, Ts=sc.Ts))
    b = simulate(scenario=sc, law=SmcLaw(const, nominal, constant=False, Ts=sc.Ts))
    for k in ("q", "tau", "tau_raw"):
        np.testing.assert_allclose(a.log[k], b.log[k], rtol=0, atol=1e-12, err_msg=k)
    # and the variable-gain law is a different law on the same loop
    c = simulate(scenario=sc, law=SmcLaw(nominal_set, nominal, Ts=sc.Ts))
    assert np.abs(c.log["tau_raw"] - a.log["tau_raw"]).max() > 1e-3


# ---------------------------------------------------------------- reaching on the continuous plant
def _reach_run(nominal, ps, Ts, d, T=1.2, nsub=10):
    """Nominal plant (no base motion, no quantisation, RK4 with nsub steps per sample) plus a constant
    acceleration disturbance d; the law from an off-surface start. Returns (t, s)."""
    from obm_plant.dynamics import k_forward, k_mass
    p = nominal.packed()
    law = SmcLaw(ps, nominal, Ts=Ts)
    r = np.array([0.05, 0.05])
    x = np.zeros(4)
    law._st[:] = [0.0, 0.0, -r[0], -r[1], 0.0, 0.0]       # ∫e = 0, ė = 0: s0 = a e0 off the surface
    q_prev = x[:2].copy()
    n = int(round(T / Ts))
    S = np.zeros((n, 2))

    def rhs(x, tau):
        M11, M12, M22 = k_mass(p, x[1])
        td = np.array([[M11, M12], [M12, M22]]) @ d            # τ_d = M_n d: q̈ gets + d exactly
        a1, a2 = k_forward(p, x[0], x[1], x[2], x[3], 0.0, 0.0, 0.0, tau[0] + td[0], tau[1] + td[1])
        return np.array([x[2], x[3], a1, a2])
    for k in range(n):
        q = x[:2].copy()
        dq = (q - q_prev) / Ts if k else np.zeros(2)
        q_prev = q
        tau = law.step(Observation(k * Ts, q, dq, 0.0, 0.0, r, np.zeros(2), np.zeros(2), r - q, Ts, "attitude_local"))
        S[k] = law.s
        h = Ts / nsub
        for _ in range(nsub):
            k1 = rhs(x, tau)
            k2 = rhs(x + h / 2 * k1, tau)
            k3 = rhs(x + h / 2 * k2, tau)
            k4 = rhs(x + h * k3, tau)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.arange(n) * Ts, S


def test_finite_time_reaching_and_band_shrinks_with_Ts(nominal, nominal_set):
    d = np.array([-3.0, -2.0])                             # |d| below k = (6, 4), opposing the reaching (s0 < 0)
    bands = []
    for Ts in (1e-3, 5e-4):
        t, S = _reach_run(nominal, nominal_set, Ts, d, T=1.5)
        for j, g in enumerate(nominal_set.joints):
            s0 = abs(S[0, j])
            t_reach = s0 / (g.k - abs(d[j]))               # bound from s ṡ ≤ −(k − |d|)|s| [6.21]–[6.22]
            hit = np.flatnonzero(np.abs(S[:, j]) < 0.02 * s0)
            assert hit.size and 0.8 * t_reach <= t[hit[0]] <= 1.05 * t_reach + 5 * Ts, (Ts, j, t_reach)
        late = t > 1.1
        bands.append(np.abs(S[late]).max(axis=0))
    assert np.all(bands[1] < 0.75 * bands[0]), bands        # O(Ts) band
    assert np.all(bands[0] < 0.05), bands


@pytest.mark.parametrize("margin", [1.2, 0.8])
def test_sliding_condition_is_the_boundary(nominal, nominal_set, margin):
    """k = 1.2 |d| reaches the surface within s0/(k − |d|); k = 0.8 |d| never does, s runs away."""
    d = np.array([-3.0, -2.0])
    ps = nominal_set.with_joint(0, k=margin * 3.0).with_joint(1, k=margin * 2.0)
    t, S = _reach_run(nominal, ps, 1e-3, d, T=4.5)
    for j in range(2):
        s0, k = abs(S[0, j]), margin * abs(d[j])
        if margin > 1:
            hit = np.flatnonzero(np.abs(S[:, j]) < 0.02 * s0)
            assert hit.size and t[hit[0]] <= 1.05 * s0 / (k - abs(d[j])) + 5e-3, j
            assert np.abs(S[t > 4.0, j]).max() < 0.02
        else:
            assert np.all(S[:, j] < 0) and abs(S[-1, j]) > s0 + 0.5 * (abs(d[j]) - k) * t[-1], j


# ---------------------------------------------------------------- sampling period, bad input
def test_sampling_period_limit_is_where_the_linear_loop_loses_stability(nominal_set):
    a, b = nominal_set.joints[0].a_max, nominal_set.joints[0].b_max
    h = max_sampling_period(a, b)
    rho = lambda T: np.abs(np.linalg.eigvals(linear_loop_matrix(a, b, T))).max()   # noqa: E731
    assert rho(0.999 * h) < 1.0 < rho(1.001 * h)
    assert 0.009 < sampling_period_limit(nominal_set) < 0.01        # the nominal set cannot run at 10 ms
    check_sampling_period(nominal_set, 0.005, "SMC-RSSI")
    with pytest.raises(LawError, match="'Ts'.*allowed: 0 < Ts <"):
        check_sampling_period(nominal_set, 0.01, "SMC-RSSI")


@pytest.mark.parametrize("changes,match", [
    ({"a_min": 50.0}, "'a_min' = 50 exceeds 'a_max' = 40"),
    ({"sigma_b": 0.0}, "'sigma_b' = 0 must be positive"),
    ({"sigma_a": -1.0}, "'sigma_a' = -1 must be positive"),
    ({"k": 0.0}, "'k' = 0 must be positive"),
    ({"b_min": -1.0}, "'b_min' = -1 must be positive"),
])
def test_bad_gains_fail_with_the_key(example, changes, match):
    with pytest.raises(LawError, match=match):
        example.with_joint(0, **changes)


def test_bad_set_file_and_controller_block(tmp_path, nominal):
    from obm_plant.scenario import load_scenario
    with pytest.raises(LawError, match="'nope' is unknown; allowed: nominal, robust, example"):
        load_parameter_set("nope")
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: obm-smc-parameters\njoints:\n  - {a_min: 5, a_max: 4, sigma_a: 1, b_min: 1, b_max: 2, "
                   "sigma_b: 1, k: 1}\n  - {a_min: 5, a_max: 5, b_min: 1, b_max: 2, sigma_b: 1, k: 1}\n")
    with pytest.raises(LawError, match="joint 1: key 'a_min' = 5 exceeds 'a_max' = 4"):
        load_parameter_set(str(bad))
    sc = load_scenario(None, Ts=1e-3)
    with pytest.raises(LawError, match=r"^scenario key 'controller.gains' is unknown; allowed: name, boundary_layer, "
                                       r"parameters$"):
        make_law("SMC-RSSI", sc.replace(controller={"name": "SMC-RSSI", "gains": {}}), nominal)
    with pytest.raises(LawError, match=r"^scenario key 'controller.boundary_layer' = -0.1 is not allowed \(input "
                                       r"should be greater than or equal to 0\)"):
        make_law("SMC-RSSI", sc.replace(controller={"name": "SMC-RSSI", "boundary_layer": -0.1}), nominal)
    law = make_law("SMC-RSSI", sc.replace(controller={"name": "SMC-RSSI", "parameters": "robust"}), nominal)
    assert law.parameters.set == "robust"


def test_node_parameter_mapping(nominal):
    from obm_plant.scenario import load_scenario
    sc = load_scenario(None, Ts=1e-3)
    assert law_parameters("SMC-RSSI-robust") == ("smc", "SMC-RSSI-robust")
    law = law_from_parameters("smc", "", sc, nominal, 0.01)
    assert law.name == "SMC-RSSI" and law.phi == 0.01 and not law.constant
    assert law_from_parameters("smc", "SMC-I", sc, nominal).constant
    path = load_parameter_set("example").path
    assert law_from_parameters("smc", path, sc, nominal).parameters.set == "example"
    with pytest.raises(LawError, match="allowed: nominal, robust, example"):
        law_from_parameters("smc", "K22", sc, nominal)
    with pytest.raises(LawError, match="cannot run at it"):
        law_from_parameters("smc", "SMC-RSSI", load_scenario(None), nominal)       # 10 ms


def test_reset_puts_the_surface_at_the_operating_point(nominal, nominal_set):
    law = SmcLaw(nominal_set, nominal, Ts=1e-3)
    obs = _obs([0.4, 0.9], [0.2, -0.1], 0.1, [0.41, 0.88], [0.0, 0.0])
    law.reset(obs)
    law.step(obs)
    assert np.abs(law.s).max() < 1e-12


# ---------------------------------------------------------------- 1 kHz closed loops
SCENARIOS = [f"{p}_{o}" for p in ("attitude_local", "attitude_global", "position_global")
             for o in ("single", "double", "bretschneider")]


#: SMC-RSSI, 0.0018° encoders, Ts = 1 ms: ē [p05, p95] of 16 perturbed copies (deg; mm for position)
SMC_FINE_ENSEMBLE = {
    "attitude_local_single": (0.05434, 0.05456), "attitude_local_double": (0.002881, 0.003637),
    "attitude_local_bretschneider": (0.002300, 0.002415), "attitude_global_single": (0.06018, 0.06082),
    "attitude_global_double": (0.007126, 0.008293), "attitude_global_bretschneider": (0.004915, 0.005543),
    "position_global_single": (0.08217, 0.08345), "position_global_double": (0.01370, 0.01500),
    "position_global_bretschneider": (0.01828, 0.02116)}


def test_1khz_closed_loops_fine_encoders_all_nominal_scenarios():
    from obm_control.batch import run_batch
    from obm_plant.scenario import load_scenario
    scs = [load_scenario(n, controller="SMC-RSSI", Ts=1e-3, resolution_deg=0.0018) for n in SCENARIOS]
    for sc, m in zip(scs, run_batch(scs)):
        assert math.isfinite(m["rmse"]), sc.name
        # the ensemble's [p05, p95] (16 members, docs/results Table 6.3) widened by ±30 %: thousandths of a
        # degree, except the single motion (10° at 2π rad/s: q̈b ≈ 6.9 rad/s² exceeds k1 = 6, ~0.06°)
        p05, p95 = SMC_FINE_ENSEMBLE[sc.name]
        assert 0.7 * p05 < m["rmse"] < 1.3 * p95, (sc.name, m["rmse"])
        assert m["saturated_fraction_any"] < 0.03, sc.name               # the reference steps only


def test_set_controller_request_for_smc():
    from obm_control.apps.controller_set import request_for
    assert request_for("SMC-RSSI-robust", None, None) == {"controller.type": "smc", "controller.design": "SMC-RSSI-robust"}
    assert request_for("smc", "SMC-I", None, 0.02) == {"controller.type": "smc", "controller.design": "SMC-I",
                                                       "controller.boundary_layer": 0.02}
