"""Scenario validation and the command-line error path (one clear message, no traceback)."""
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from obm_plant.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parents[1]
BASE = yaml.safe_load((ROOT / "config/scenarios/default.yaml").read_text())


def test_default_is_attitude_global_double():
    sc = load_scenario(None)
    assert sc.problem == "attitude_global" and sc.oscillation["model"] == "double"
    assert sc.onset == 4.0 and sc.n_steps == 2000


LAWS = ("PID, K11, K12, K13, K21, K22, K23, K1b1, K1b2, K1b3, K2b1, K2b2, K2b3, K1b1red, K1b2red, K1b3red, "
        "K2b1red, K2b2red, K2b3red, SMC-RSSI, SMC-RSSI-robust, SMC-RSSI-example, SMC-I, SMC-RSSI-implicit, "
        "SMC-RSSI-implicit-robust, SMC-RSSI-implicit-example")
TOP = ("name, description, problem, duration, Ts, payload_width_mm, oscillation, sensors, controller, "
       "base_source, estimator, integrator, perturbation, torque_limit_scale, rmse_window, rig, reference, base_filter")

# (change to the default scenario, the whole one-line message)
BAD = [
    ({"problem": "hover"},
     "scenario key 'problem' = 'hover' is unknown; allowed: attitude_local, attitude_global, position_global"),
    ({"problem": None}, "scenario key 'problem' is missing; allowed: attitude_local, attitude_global, position_global"),
    ({"oscillation": {"model": "tsunami"}},
     "scenario key 'oscillation.model' = 'tsunami' is unknown; allowed: none, single, double, bretschneider, ship_roll"),
    ({"oscillation": {"seed": 3}},
     "scenario key 'oscillation.model' is missing; allowed: none, single, double, bretschneider, ship_roll"),
    ({"oscillation": {"model": "single", "amplitude_deg": 3}},
     "scenario key 'oscillation.amplitude_deg' is unknown; allowed: model, seed, onset"),
    ({"oscillation": {"model": "ship_roll", "amplitude_deg": 3}},
     "scenario key 'oscillation.amplitude_deg' is unknown; allowed: model, seed, onset, case, freq_profile, grid_dt"),
    ({"oscillation": {"model": "ship_roll", "case": "D1"}},
     "scenario key 'oscillation.case' = 'D1' is unknown; allowed: A1, A2, B1, B2, C1, C2"),
    ({"oscillation": {"model": "ship_roll", "freq_profile": [[0, 1], [0, 2]]}},
     "scenario key 'oscillation.freq_profile': the times of the [t, multiplier] pairs must be strictly increasing"),
    ({"oscillation": {"model": "double", "onset": -1}},
     "scenario key 'oscillation.onset' = -1 is not allowed (input should be greater than or equal to 0); "
     "allowed: a number ≥ 0 and ≤ 1e+06 (or null)"),
    ({"payload_width_mm": 12}, "scenario key 'payload_width_mm' = 12 is not allowed "
     "(input should be less than or equal to 10); allowed: a number ≥ 0 and ≤ 10"),
    ({"Ts": 0.0}, "scenario key 'Ts' = 0.0 is not allowed (input should be greater than or equal to 0.001); "
     "allowed: a number ≥ 0.001 and ≤ 1"),
    ({"Ts": 0.5, "duration": 0.2}, "scenario: 'Ts' = 0.5 s must not exceed 'duration' = 0.2 s"),
    ({"duration": "long"}, "scenario key 'duration' = 'long' is not allowed (input should be a valid number); "
     "allowed: a number > 0 and ≤ 1e+06"),
    ({"duration": float("nan")}, "scenario key 'duration' = nan is not allowed (input should be a finite number); "
     "allowed: a number > 0 and ≤ 1e+06"),
    ({"torque_limit_scale": True}, "scenario key 'torque_limit_scale' = True is not allowed "
     "(input should be a valid number); allowed: a number > 0 and ≤ 1000"),
    ({"integrator": {"substeps": 1.5}}, "scenario key 'integrator.substeps' = 1.5 is not allowed "
     "(input should be a valid integer); allowed: an integer ≥ 1 and ≤ 10000"),
    ({"base_source": "magic"}, "scenario key 'base_source' = 'magic' is unknown; allowed: encoder, estimator"),
    ({"colour": "red"}, f"scenario key 'colour' is unknown; allowed: {TOP}"),
    ({"sensors": {"encoder_resolution_deg": 0.18, "lidar": 1}},
     "scenario key 'sensors.lidar' is unknown; allowed: encoder_resolution_deg, base_encoder_resolution_deg, gyro"),
    ({"sensors": {"gyro": {"sigma": 1}}},
     "scenario key 'sensors.gyro.sigma' is unknown; allowed: sigma_deg_s, bias_deg_s, drift_deg_s_sqrt_s, seed"),
    ({"estimator": {"nmodes": 3}}, "scenario key 'estimator.nmodes' is unknown; "
     "allowed: method, t_fft, dt_fft, n_modes, n_hinf, detect_pfa, comp_fade_s, omega_lo, omega_hi, n_res, zeta, "
     "t_psd, t_avg, t_update, t_lik, bias_bw_ratio, t_first, sigma_tau1, sigma_tau2, base_model, omega_c, zeta_c, "
     "omega_track_s, sigma_ddqb, sigma_jerk, omega_0, zeta_0, omega_f, zeta_f, sigma_f, sigma_f_track_s, cubic, bank_sigma_jerk, payload, sigma_m2, "
     "sigma_m2_rate, m2_bias, gyro_sigma, noise_inflation, sigma_qb0, friction, sigma_friction0, "
     "sigma_friction_rate, friction_v, guard_nis, guard_window_s, guard_recover_s, output_tau_s"),
    ({"estimator": {"n_modes": 0}}, "scenario key 'estimator.n_modes' = 0 is not allowed "
     "(input should be greater than or equal to 1); allowed: an integer ≥ 1 and ≤ 1000"),
    ({"estimator": {"detect_pfa": 1.0}}, "scenario key 'estimator.detect_pfa' = 1.0 is not allowed "
     "(input should be less than 1); allowed: a number > 0 and < 1"),
    ({"controller": {"name": "PID", "gains": {"FX": [1, 2]}}}, "scenario key 'controller.gains.FX' is unknown; "
     "allowed: FP, FD, FI"),
    ({"controller": {"name": "SMC-RSSI", "boundary_layer": -1}}, "scenario key 'controller.boundary_layer' = -1 is "
     "not allowed (input should be greater than or equal to 0); allowed: a number ≥ 0 and ≤ 1e+06"),
    ({"controller": {"name": "PID", "boundary_layer": 0.01}},
     "scenario key 'controller.boundary_layer' is unknown; allowed: name, gains"),
    ({"controller": {"name": "K22", "gains": {"FP": [1, 2]}}},
     "scenario key 'controller.gains' is unknown; allowed: name, design"),
    ({"controller": {"name": "SMC-I", "parameters": "strong"}}, "scenario key 'controller.parameters': 'strong' is "
     "unknown; allowed: nominal, robust, example or the path of an obm-smc-parameters YAML file (.yaml, .yml)"),
    ({"controller": {"name": "LQG"}}, f"scenario key 'controller.name' = 'LQG' is unknown; allowed: {LAWS}"),
    ({"controller": "LQG"}, f"scenario key 'controller.name' = 'LQG' is unknown; allowed: {LAWS}"),
    ({"controller": {}}, f"scenario key 'controller.name' is missing; allowed: {LAWS}"),
    ({"estimator": {"method": "kalman"}}, "scenario key 'estimator.method' = 'kalman' is unknown; "
     "allowed: proposed, resonant, gravity_aided"),
    ({"estimator": {"n_res": 8}}, "scenario key 'estimator.n_res': not used by method proposed; allowed with it: "
     "method, t_fft, dt_fft, n_modes, n_hinf, detect_pfa, comp_fade_s"),
    ({"estimator": {"method": "resonant", "t_fft": 5.0}}, "scenario key 'estimator.t_fft': not used by method "
     "resonant; allowed with it: method, omega_lo, omega_hi, n_res, zeta, t_psd, t_avg, t_update, t_lik, "
     "bias_bw_ratio, t_first"),
    ({"estimator": {"method": "resonant", "omega_lo": 4.0, "omega_hi": 3.0}},
     "scenario key 'estimator': estimator.omega_hi = 3 rad/s must be > omega_lo = 4 rad/s"),
    ({"Ts": 0.1, "estimator": {"method": "resonant", "omega_lo": 20.0, "omega_hi": 30.0}},
     "scenario key 'estimator': estimator.omega_lo = 20 rad/s is above 0.45 π/Ts = 14.1 rad/s"),
    ({"estimator": {"t_fft": 0.05}}, "scenario key 'estimator': estimator.t_fft = 0.05 s gives 5 samples at "
     "Ts = 0.01 s; 11 are needed for n_modes = 5"),
    ({"rmse_window": [5, 2]}, "scenario key 'rmse_window': must be [t0, t1] with 0 ≤ t0 < t1 s, got [5.0, 2.0]"),
    ({"rmse_window": [1]}, "scenario key 'rmse_window' = [1] is not allowed (list should have at least 2 items "
     "after validation, not 1); allowed: a list of 2 × (a number) (or null)"),
]


@pytest.mark.parametrize("change,message", BAD)
def test_bad_keys(change, message):
    data = {**BASE, **change}
    data = {k: v for k, v in data.items() if v is not None}
    with pytest.raises(ScenarioError) as err:
        load_scenario(data)
    assert str(err.value) == message


def test_new_keys_keep_todays_behaviour():
    """Optional keys added for other work (rmse_window, estimator.method, controller.boundary_layer,
    Ts down to 1 ms) are accepted; absent, the scenario is what it was."""
    sc = load_scenario({**BASE, "rmse_window": [16, 20], "Ts": 0.001,
                        "controller": {"name": "SMC-RSSI", "boundary_layer": 0.01},
                        "estimator": {"method": "proposed"}})
    assert sc.rmse_window == (16.0, 20.0) and sc.Ts == 0.001
    assert sc.controller == {"name": "SMC-RSSI", "boundary_layer": 0.01} and sc.estimator == {"method": "proposed"}
    plain = load_scenario(BASE)
    assert plain.rmse_window is None and plain.controller == {"name": "PID"} and plain.estimator == {}


def test_estimator_cross_check_is_a_scenario_error(tmp_path):
    """t_fft too short for n_modes at this Ts: obm_estimation's check, reported as a ScenarioError."""
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({**BASE, "base_source": "estimator", "estimator": {"t_fft": 0.05, "n_modes": 5}}))
    with pytest.raises(ScenarioError, match=r"^scenario key 'estimator': estimator.t_fft = 0.05 s gives 5 samples"):
        load_scenario(f)


def test_not_a_mapping():
    with pytest.raises(ScenarioError, match="mapping"):
        load_scenario([1, 2])


def test_unknown_controller():
    with pytest.raises(ScenarioError, match="controller 'LQG' is unknown; allowed: .*PID"):
        load_scenario(None, controller="LQG")


def test_overrides():
    sc = load_scenario("position_global_single", payload_width_mm=0, resolution_deg=0.0018, duration=5,
                       base_source="estimator")
    assert (sc.payload_width_mm, sc.encoder_resolution_deg, sc.duration, sc.problem, sc.base_source) == \
        (0, 0.0018, 5, "position_global", "estimator")
    with pytest.raises(ScenarioError, match="base_source"):
        load_scenario(None, base_source="lidar")


@pytest.mark.parametrize("args,match", [
    (["--controller", "FOO"], "obm simulate: error: --controller FOO: unknown; allowed: K11, "),
    (["--payload-width", "11"], "obm simulate: error: --payload-width 11: must be between 0 and 10 mm\n"),
    (["--payload-width", "-3"], "obm simulate: error: --payload-width -3: must be between 0 and 10 mm\n"),
    (["--resolution", "-1"], "obm simulate: error: --resolution -1: must be between 0 and 90 deg\n"),
    (["--sampling-period", "0"], "obm simulate: error: --sampling-period 0: must be between 0.001 and 1 s\n"),
    (["no_such_scenario"], "not found"),
])
def test_cli_errors_are_one_line(args, match):
    p = subprocess.run([sys.executable, str(ROOT / "scripts/simulate.py"), *args], capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and match in p.stderr and p.stderr.count("\n") == 1


def test_cli_malformed_yaml(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("problem: [unclosed\n")
    p = subprocess.run([sys.executable, str(ROOT / "scripts/simulate.py"), str(f)], capture_output=True, text=True)
    assert p.returncode == 2 and "not valid YAML" in p.stderr and "Traceback" not in p.stderr


def test_cli_json(tmp_path):
    import json
    p = subprocess.run([sys.executable, str(ROOT / "scripts/simulate.py"), "attitude_local_double", "--json",
                        "--duration", "12", "--plot", str(tmp_path)], capture_output=True, text=True, check=True)
    m = json.loads(p.stdout)
    for k in ("rmse", "rmse_unit", "peak_torque", "saturated_fraction", "sim_time_s", "wall_time_s"):
        assert k in m
    assert m["sim_time_s"] == pytest.approx(12.0)
    assert all((tmp_path / f).stat().st_size > 1000 for f in ("angles.png", "errors.png", "torques.png"))


@pytest.mark.parametrize("change,message", [
    ({"oscillation": {"model": "ship_roll", "amplitude_deg": 3}},
     "scenario key 'oscillation.amplitude_deg' is unknown; allowed: model, seed, onset, case, freq_profile, grid_dt"),
    ({"estimator": {"n_hinf": 99}}, "scenario key 'estimator.n_hinf' = 99 is not allowed (input should be less "
     "than or equal to 61); allowed: an integer ≥ 1 and ≤ 61"),
    ({"base_source": "estimator", "estimator": {"t_fft": 0.05}}, "scenario key 'estimator': estimator.t_fft = 0.05 s"),
])
def test_cli_reports_bad_blocks_in_one_line(tmp_path, change, message):
    """The issue's cases through scripts/simulate.py: one line on stderr, status 2, no traceback."""
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({**BASE, **change}))
    p = subprocess.run([sys.executable, str(ROOT / "scripts/simulate.py"), str(f)], capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.startswith(f"obm simulate: error: {message}") and p.stderr.count("\n") == 1
