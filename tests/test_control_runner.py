"""Headless runner with the PID baseline on the nine nominal scenarios (§6, §8)."""
import numpy as np
import pytest

from obm_control.laws import PID
from obm_control.references import Reference, filtered_steps
from obm_control.runner import simulate
from obm_control.scenario import load_scenario

PROBLEMS = ("attitude_local", "attitude_global", "position_global")
OSCS = ("single", "double", "bretschneider")


@pytest.fixture(scope="module")
def nominal_runs():
    return {(p, o): simulate(scenario=load_scenario(f"{p}_{o}")) for p in PROBLEMS for o in OSCS}


@pytest.mark.parametrize("problem", PROBLEMS)
@pytest.mark.parametrize("osc", OSCS)
def test_pid_nominal_scenarios(nominal_runs, problem, osc):
    res = nominal_runs[(problem, osc)]
    m = res.metrics
    for k, v in res.log.items():
        assert np.all(np.isfinite(v)), k
    assert len(res.log["t"]) == 2001 and m["steady_state_samples"] == 401
    if problem == "position_global":
        assert m["rmse_unit"] == "mm" and 0.02 < m["rmse"] < 2.0      # sub-millimetre
    else:
        # a fraction of a degree, but above the encoder's quantisation floor (0.18°/√12 ≈ 0.05°)
        assert m["rmse_unit"] == "deg" and 0.02 < m["rmse"] < 1.0
    assert np.all(np.abs(res.log["tau"]) <= np.array([0.2625, 0.0269]) + 1e-15)


def test_steady_state_error_is_computed_from_true_state(nominal_runs):
    """ē recomputed from the log: global angles against the filtered goals, samples 16.00…20.00 s."""
    log = nominal_runs[("attitude_global", "double")].log
    sl = slice(1600, 2001)
    t = log["t"][sl]
    qg = np.column_stack([log["qb"] + log["q"][:, 0], log["qb"] + log["q"][:, 0] + log["q"][:, 1]])[sl]
    goal = np.deg2rad([30.0, 90.0])[None, :] * (1 - np.exp(-(t[:, None] - 10.0) / 0.8))
    rmse = nominal_runs[("attitude_global", "double")].metrics["rmse"]
    assert np.rad2deg(np.linalg.norm(goal - qg) / np.sqrt(802)) == pytest.approx(rmse, rel=1e-9)
    # against the raw step the figure differs by ~2 %: the filter still lacks 90°·e^-7.5 = 0.05° at 16 s
    raw = np.rad2deg(np.linalg.norm(np.deg2rad([30.0, 90.0]) - qg) / np.sqrt(802))
    assert abs(raw - rmse) / rmse > 0.005


def test_pid_tracks_reference_and_controller_sees_only_quantised(nominal_runs):
    log = nominal_runs[("attitude_local", "double")].log
    res = np.deg2rad(0.18)
    np.testing.assert_allclose(log["enc"] / res, np.round(log["enc"] / res), atol=1e-6)
    np.testing.assert_allclose(log["q"][-1], np.deg2rad([30, 60]), atol=np.deg2rad(1.5))


def test_identical_seeds_identical_logs():
    sc = load_scenario("attitude_global_bretschneider")
    a, b = simulate(scenario=sc).log, simulate(scenario=sc).log
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    c = simulate(scenario=sc.replace(oscillation={**sc.oscillation, "seed": 5})).log
    assert not np.array_equal(a["qb"], c["qb"])


def test_finer_encoder_reduces_error():
    coarse = simulate(scenario=load_scenario("attitude_local_double")).metrics["rmse"]
    fine = simulate(scenario=load_scenario("attitude_local_double", resolution_deg=0.0018)).metrics["rmse"]
    assert fine < coarse


def test_reference_filter_closed_form():
    """1/(0.8 s + 1) step response and its derivatives against numerical integration."""
    steps = ((1.0, 2.0), (3.0, -1.0))
    dt = 1e-4
    y = 0.0
    for k in range(int(5.0 / dt)):
        t = k * dt
        target = 0.0 if t < 1.0 else (2.0 if t < 3.0 else -1.0)
        y += dt * (target - y) / 0.8
    assert filtered_steps(5.0, 0.0, steps)[0] == pytest.approx(y, abs=1e-3)
    h = 1e-6
    v, dv, ddv = filtered_steps(4.0, 0.0, steps)
    assert dv == pytest.approx((filtered_steps(4.0 + h, 0.0, steps)[0] - filtered_steps(4.0 - h, 0.0, steps)[0]) / (2 * h), rel=1e-5)
    assert ddv == pytest.approx((filtered_steps(4.0 + h, 0.0, steps)[1] - filtered_steps(4.0 - h, 0.0, steps)[1]) / (2 * h), rel=1e-5)


def test_global_reference_subtracts_base(nominal):
    ref = Reference("attitude_global", nominal)
    (r1, r2), _, _ = ref.joint(30.0, 0.1, 0.0, 0.2, 0.0)
    assert r1 == pytest.approx(np.deg2rad(30) - 0.1, abs=1e-9)
    assert r2 == pytest.approx(np.deg2rad(90) - 0.1 - 0.2, abs=1e-9)


def test_pid_bumpless_reset():
    from obm_control.laws import Observation
    pid = PID()
    e = np.array([0.01, -0.02])
    obs = Observation(t=0, q=np.zeros(2), dq=np.zeros(2), qb=0, dqb=0, r=e, dr=np.zeros(2), ddr=np.zeros(2),
                      e=e, Ts=0.01, problem="attitude_local")
    pid.reset(obs, tau0=[0.1, -0.005])
    np.testing.assert_allclose(pid.step(obs), [0.1, -0.005], atol=1e-15)
