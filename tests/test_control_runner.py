"""Headless runner with the PID baseline on the nine nominal scenarios (§6, §8)."""
import numpy as np
import pytest

from obm_control.laws import PID
from obm_control.references import Reference, filtered_steps
from obm_control.runner import simulate
from obm_plant.scenario import load_scenario

PROBLEMS = ("attitude_local", "attitude_global", "position_global")
OSCS = ("single", "double", "bretschneider")


def linear_rmse_estimate(problem: str, osc: str, res_deg: float = 0.18) -> float:
    """Steady-state RMSE of the PID loop [5.1]–[5.2] from a linear frequency-domain analysis,
    independent of the time-domain simulation (no RK4, no quantiser, no runner):

    * plant [2.1] linearised at the final pose with the base at rest, M δq̈ + D δq̇ + G_q δq =
      δτ − (G_qb + H_qb̈ ∂²/∂t²) qb, discretised exactly for the zero-order-held torque (Ts = 10 ms);
    * the discrete PID C(z) = FP + FD (1 − z⁻¹)/Ts + FI Ts/(1 − z⁻¹) per joint on e = r − y, with the
      joint reference's dependence on the measured base (and q1) linearised per problem (§6);
    * base motion: the sum of sinusoids of the scenario (§4) through the closed loop at each
      frequency, evaluated on the metric's samples 16.00…20.00 s (a finite window: the 10
      Bretschneider components beat over ~18 s);
    * encoder quantisation as independent white noise of variance res²/12 on qb, q1, q2, its
      variance through the closed loop by integrating |T(e^{jθ})|² over θ.
    Agreement with the simulation: simulated/estimated 0.90–1.15 on the nine nominal scenarios.
    """
    import control
    from obm_control.laws.pid import DEFAULT_GAINS
    from obm_plant.dynamics import base_coupling, gravity, mass_matrix
    from obm_plant.kinematics import inverse_kinematics, payload_position
    from obm_plant.oscillation import BRET_TIME_SCALE, bretschneider_components
    from obm_plant.params import load_rig_params, with_payload

    Ts, h, I2 = 0.01, 1e-6, np.eye(2)
    p = with_payload(load_rig_params(), 5.0)
    goal_xy = (0.06, 0.13)
    qs = np.array(inverse_kinematics(p, *goal_xy, 0.0)) if problem == "position_global" \
        else np.deg2rad([30.0, 60.0])

    def d(f, x):                                       # central difference, column per component
        x = np.atleast_1d(np.asarray(x, float))
        return np.column_stack([(np.asarray(f(x + h * e)) - np.asarray(f(x - h * e))) / (2 * h)
                                for e in np.eye(len(x))]).squeeze()

    M, D = mass_matrix(p, qs), np.diag([p.D1, p.D2])
    Gq, gb = d(lambda q: gravity(p, q, 0.0), qs), d(lambda b: gravity(p, qs, b[0]), [0.0])
    hb = base_coupling(p, qs, [0.0, 0.0], 0.0, 1.0)     # coefficient of q̈b at rest
    A = np.block([[np.zeros((2, 2)), I2], [-np.linalg.solve(M, Gq), -np.linalg.solve(M, D)]])
    B = np.vstack([np.zeros((2, 2)), np.linalg.inv(M)])
    Pd = control.c2d(control.ss(A, B, np.hstack([I2, np.zeros((2, 2))]), np.zeros((2, 2))), Ts, "zoh")
    if problem == "attitude_local":                  # r fixed; metric e = goal − q
        Rb, Rq, Eq, Eb = np.zeros(2), np.zeros((2, 2)), -I2, np.zeros(2)
    elif problem == "attitude_global":               # r = (g1 − qb, g2 − qb − q1); e = goal − global angles
        Rb, Rq, Eq, Eb = -np.ones(2), np.array([[0.0, 0.0], [-1.0, 0.0]]), -np.array([[1.0, 0.0], [1.0, 1.0]]), \
            -np.ones(2)
    else:                                            # r = IK(goal, qb); metric = payload position error
        Rb, Rq = d(lambda b: inverse_kinematics(p, *goal_xy, b[0]), [0.0]), np.zeros((2, 2))
        Eq, Eb = d(lambda q: payload_position(p, q, 0.0), qs), d(lambda b: payload_position(p, qs, b[0]), [0.0])
    FP, FD, FI = (np.array(DEFAULT_GAINS[k]) for k in ("FP", "FD", "FI"))

    def loop(z):
        P = Pd.C @ np.linalg.solve(z * np.eye(4) - Pd.A, Pd.B)          # torque -> q
        K = np.diag(FP + FD * (1 - 1 / z) / Ts + FI * Ts / (1 - 1 / z))
        return P, K, np.linalg.inv(I2 - P @ K @ (Rq - I2))             # δq = S (P K (...) + P d)

    if osc == "bretschneider":
        Ai, wi, phi = bretschneider_components(0)
        wi = BRET_TIME_SCALE * wi
    else:
        Ai, wi = (np.deg2rad([10.0]), [2 * np.pi]) if osc == "single" else (np.deg2rad([5.0, 5.0]), [np.pi, 2 * np.pi])
        phi = np.zeros(len(Ai))
    tau = np.arange(1600, 2001) * Ts - (10.0 if problem == "position_global" else 4.0)   # time since onset
    m = np.zeros((len(tau), 2))
    for a, w, ph in zip(Ai, wi, phi):
        P, K, S = loop(np.exp(1j * w * Ts))
        T = Eq @ S @ (P @ K @ Rb - P @ (gb - w**2 * hb)) + Eb
        m += a * np.imag(np.outer(np.exp(1j * (w * tau + ph)), T))
    var_base = np.sum(m**2) / len(tau)
    var_quant = 0.0
    thetas = (np.arange(2048) + 0.5) / 2048 * 2 * np.pi
    for th in thetas:
        P, K, S = loop(np.exp(1j * th))
        var_quant += np.sum(np.abs(Eq @ S @ np.column_stack([P @ K @ Rb, P @ K @ (Rq - I2)])) ** 2)
    var_quant *= np.deg2rad(res_deg) ** 2 / 12 / len(thetas)
    n = 1 if problem == "position_global" else 2       # ē over both links, or over the distance
    return float(np.sqrt((var_base + var_quant) / n) * (1e3 if problem == "position_global" else np.rad2deg(1.0)))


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
    assert m["rmse_unit"] == ("mm" if problem == "position_global" else "deg")
    est = linear_rmse_estimate(problem, osc)
    from obm_control.ensemble import EnsembleSpec, run
    med = run(scenario=res.scenario, spec=EnsembleSpec(n=8))["rmse_median"]   # one run is one draw
    assert est / 1.3 < med < est * 1.3, (med, est)       # ±30 % of the independent estimate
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
