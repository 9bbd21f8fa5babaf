"""Scenario validation and the command-line error path (one clear message, no traceback)."""
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from obm_control.scenario import ScenarioError, load_scenario
from obm_plant.scenario import parse_scenario

ROOT = Path(__file__).resolve().parents[1]
BASE = yaml.safe_load((ROOT / "config/scenarios/default.yaml").read_text())


def test_default_is_attitude_global_double():
    sc = load_scenario(None)
    assert sc.problem == "attitude_global" and sc.oscillation["model"] == "double"
    assert sc.onset == 4.0 and sc.n_steps == 2000


@pytest.mark.parametrize("change,match", [
    ({"problem": "hover"}, "'problem'.*allowed: attitude_local, attitude_global, position_global"),
    ({"problem": None}, "'problem'"),
    ({"oscillation": {"model": "tsunami"}}, "'oscillation.model'.*allowed: none, single"),
    ({"payload_width_mm": 12}, "'payload_width_mm'.*0–10"),
    ({"Ts": 0.0}, "'Ts'.*positive"),
    ({"Ts": -0.01}, "'Ts'.*positive"),
    ({"duration": "long"}, "'duration'.*number"),
    ({"base_source": "magic"}, "'base_source'.*allowed: encoder, estimator"),
    ({"colour": "red"}, "'colour' is unknown"),
    ({"sensors": {"encoder_resolution_deg": 0.18, "lidar": 1}}, "'sensors.lidar' is unknown"),
])
def test_bad_keys(change, match):
    data = {**BASE, **change}
    data = {k: v for k, v in data.items() if v is not None}
    with pytest.raises(ScenarioError, match=match):
        parse_scenario(data)


def test_not_a_mapping():
    with pytest.raises(ScenarioError, match="mapping"):
        parse_scenario([1, 2])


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
    (["--controller", "FOO"], "controller 'FOO' is unknown"),
    (["--payload-width", "11"], "payload_width_mm"),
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
