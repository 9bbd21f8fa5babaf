"""Runtime H∞ law: [4.32] + F [4.62] + discrete diag(K, K), registry, bumpless reset, closed loop."""
import numpy as np
import pytest

from obm_control.design.designfile import load_design
from obm_control.laws import LawError, Observation, make_law
from obm_control.laws.hinf import HinfLaw, design_path
from obm_plant.dynamics import coriolis, damping, gravity, mass_matrix
from obm_plant.params import load_rig_params

RNG = np.random.default_rng(11)


@pytest.fixture(scope="module")
def params():
    return load_rig_params()


def obs(q, dq, qb, e, problem="attitude_global", t=0.0):
    q, dq, e = (np.asarray(x, float) for x in (q, dq, e))
    return Observation(t=t, q=q, dq=dq, qb=qb, dqb=0.0, r=q + e, dr=np.zeros(2), ddr=np.zeros(2), e=e,
                       Ts=0.01, problem=problem)


@pytest.mark.parametrize("local", [False, True])
def test_step_matches_independent_computation(params, local):
    d = load_design(design_path("K22"))
    law = HinfLaw(d, params, local=local, Ts=0.01)
    law.reset(obs([0, 0], [0, 0], 0.0, [0, 0]))
    x = np.zeros((d.order, 2))                       # controller state per joint (columns)
    F1, F2 = 66.0, 24.0
    for k in range(30):
        q, dq = RNG.uniform(-1, 1, 2), RNG.uniform(-3, 3, 2)
        qb, e = RNG.uniform(-0.2, 0.2), RNG.uniform(-0.05, 0.05, 2)
        ub = (d.Cd @ x + d.Dd * e).ravel()
        x = d.Ad @ x + d.Bd @ e[None, :]
        u = -F1 * q - F2 * dq + ub
        tau_ref = (coriolis(params, q, dq) + gravity(params, q, 0.0 if local else qb)
                   + damping(params) @ dq + mass_matrix(params, q) @ u)
        tau = law.step(obs(q, dq, qb, e, "attitude_local" if local else "attitude_global"))
        np.testing.assert_allclose(tau, tau_ref, rtol=1e-10, atol=1e-12)


def test_gravity_compensation_at_rest(params):
    """With zero error and zero controller state the law is the pure compensator G_n (or G_l)."""
    law = HinfLaw(design_path("K11"), params)
    q = np.array([0.3, -0.4])
    o = obs(q, [0, 0], 0.1, [0, 0])
    law.reset(o)
    tau = law.step(o)
    u = -66.0 * q
    np.testing.assert_allclose(tau, gravity(params, q, 0.1) + mass_matrix(params, q) @ u, rtol=1e-12)


def test_bumpless_reset(params):
    law = HinfLaw(design_path("K23"), params)
    o = obs([0.2, 0.5], [0.1, -0.2], 0.05, [0.01, -0.02])
    tau0 = np.array([0.05, -0.004])
    law.reset(o, tau0)
    np.testing.assert_allclose(law.step(o), tau0, rtol=1e-9, atol=1e-12)
    law.reset(o)
    assert not np.allclose(law.step(o), tau0)


def test_registry_and_errors(params, tmp_path):
    class Sc:
        problem = "attitude_local"
        Ts = 0.01
        controller = {"name": "K21"}
    law = make_law("K21", Sc(), params)
    assert law.name == "K21" and law.local
    Sc.controller = {"name": "K21", "design": str(tmp_path / "missing.json")}
    with pytest.raises(LawError, match="not found"):
        make_law("K21", Sc(), params)
    Sc.controller = {"name": "K21", "design": "controllers/K22.json"}     # relative to config/
    assert make_law("K21", Sc(), params).design.name == "K22"
    Sc.controller = {"name": "K21", "gains": {}}
    with pytest.raises(LawError, match="allowed: name, design"):
        make_law("K21", Sc(), params)
    Sc.controller, Sc.Ts = {"name": "K21"}, 0.001
    with pytest.raises(LawError, match="designed for Ts"):
        make_law("K21", Sc(), params)
    with pytest.raises(LawError, match="K11"):
        make_law("K24", Sc(), params)


def test_closed_loop_k22_against_pid_on_the_same_problem():
    """Both laws on attitude-global double (the problem K22 is designed for), as ensembles of 32 (one
    quantised run is one draw, docs/findings.md): with the 0.18° encoders of the rig the H∞ loop is
    quantisation-limited and PID wins (medians 0.082° vs 0.104°, intervals apart); with 0.0018°
    encoders K22 wins (0.032° vs 0.044°; spread 0.1 %)."""
    from obm_control.ensemble import EnsembleSpec, run
    from obm_plant.scenario import load_scenario

    def ens(law, res=None):
        return run(scenario=load_scenario("attitude_global_double", controller=law, resolution_deg=res),
                   spec=EnsembleSpec(n=32))
    coarse = {law: ens(law) for law in ("K22", "PID")}
    fine = {law: ens(law, 0.0018) for law in ("K22", "PID")}
    assert coarse["K22"]["rmse_median"] > 1.1 * coarse["PID"]["rmse_median"]
    assert 0.08 < coarse["K22"]["rmse_median"] < 0.13      # ±30 % of the 0.104° above (spread ±15 %)
    assert fine["K22"]["rmse_max"] < 0.85 * fine["PID"]["rmse_min"]
    assert fine["K22"]["rmse_median"] < 0.5 * coarse["K22"]["rmse_median"]   # the H∞ loop gains most from a finer encoder
