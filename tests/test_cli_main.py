"""The `obm` command without a running graph: dispatch by module name, error style, message fields."""
from __future__ import annotations

import array
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


def obm(*args, env=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "obm_control.cli", *args], capture_output=True, text=True,
                          env=dict(os.environ, **(env or {})), timeout=timeout)


def one_line_error(p, code=None):
    """The project's error style: non-zero exit, exactly one line on stderr, no traceback."""
    assert p.returncode != 0 if code is None else p.returncode == code, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    return lines[0]


def test_help_lists_every_verb_and_each_names_an_importable_main():
    import importlib

    from obm_control.cli.registry import VERBS
    p = obm("--help")
    assert p.returncode == 0
    for v in VERBS:
        assert f"  {v.name} " in p.stdout, v.name
        assert (v.module is None) != (v.handler is None), v.name           # exactly one of the two kinds
        if v.module:
            assert callable(importlib.import_module(v.module).main), v.name
    assert len({v.name for v in VERBS}) == len(VERBS)


def test_version_is_the_package_version():
    from importlib.metadata import version
    p = obm("--version")
    assert p.returncode == 0 and p.stdout == f"obm {version('obm_control')}\n"


def test_script_help_is_the_scripts_own_plus_examples():
    p = obm("simulate", "--help")
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("usage: obm simulate")
    assert "--base-source" in p.stdout and "--payload-width" in p.stdout     # the script's own options
    assert "examples:\n  obm simulate" in p.stdout


def test_script_output_equals_running_the_script():
    args = ["--duration", "3", "--controller", "K22", "--json"]
    direct = subprocess.run([sys.executable, str(ROOT / "scripts/simulate.py"), *args], capture_output=True,
                            text=True)
    via = obm("simulate", *args)
    assert via.returncode == direct.returncode == 0, via.stderr
    a, b = yaml.safe_load(direct.stdout), yaml.safe_load(via.stdout)
    for k in ("rmse", "peak_torque", "saturated_fraction", "controller"):
        assert a[k] == b[k], k


@pytest.mark.parametrize("args, needle", [
    (["simulate", "--no-such-flag"], "unrecognized arguments: --no-such-flag"),
    (["simulate", "no_such_scenario"], "no_such_scenario"),
    (["frobnicate"], "unknown command 'frobnicate'"),
    (["bag", "frobnicate"], "allowed: info, analyze, play, export, recover, reindex"),
    (["bag", "info", "/no/such/bag.mcap"], "does not exist"),
    (["bag", "export", "/no/such/bag.mcap", "--to", "xlsx", "out"], "invalid choice: 'xlsx'"),
    (["topic", "echo"], "the following arguments are required: topic"),
])
def test_errors_are_one_line(args, needle):
    assert needle in one_line_error(obm(*args))


def test_module_verbs_get_argv_unchanged_and_their_status(monkeypatch, capsys, tmp_path):
    """A verb row names a module; obm imports it and calls its main with the remaining arguments."""
    from obm_control.cli import main as cli
    from obm_control.cli.registry import Verb
    (tmp_path / "obm_fake_campaign.py").write_text(
        "import json\n"
        "from obm_control.cli.args import ArgumentParser\n"
        "def main(argv=None):\n"
        "    ap = ArgumentParser(prog='obm campaign', description='fake campaign')\n"
        "    ap.add_argument('--grid', nargs='+')\n"
        "    ap.add_argument('--boom', action='store_true')\n"
        "    a = ap.parse_args(argv)\n"
        "    if a.boom:\n"
        "        raise RuntimeError('kaboom\\nsecond line')\n"
        "    print(json.dumps({'argv': argv, 'grid': a.grid}))\n"
        "    return 3\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(cli, "VERBS", (Verb(("campaign",), "fake", "obm_fake_campaign"),
                                       Verb(("smc", "study"), "missing", "obm_no_such_module")))
    assert "  campaign " in (cli.top_help())
    assert cli.main(["campaign", "--grid", "a b", "--", "x"]) == 2     # an unknown '--' flows to the module too
    assert capsys.readouterr().err == "obm campaign: error: unrecognized arguments: -- x\n"
    assert cli.main(["campaign", "--grid", "a b", "c"]) == 3           # the module's exit status
    assert yaml.safe_load(capsys.readouterr().out) == {"argv": ["--grid", "a b", "c"], "grid": ["a b", "c"]}
    assert cli.main(["campaign", "--boom"]) == 1
    assert capsys.readouterr().err == "obm campaign: error: RuntimeError: kaboom\n"
    assert cli.main(["smc", "study"]) == 1
    assert capsys.readouterr().err == "obm smc study: error: ModuleNotFoundError: No module named 'obm_no_such_module'\n"


def test_message_to_yaml_and_flat_columns():
    from sensor_msgs.msg import Imu, JointState

    from obm_control.cli.fields import flatten, select, to_plain, to_yaml
    js = JointState()
    js.header.stamp.sec, js.header.stamp.nanosec = 12, 340000000
    js.name = ["qb", "q1", "q2"]
    js.position = [0.1, -2.5e-7, float("nan")]
    plain = yaml.safe_load(to_yaml(to_plain(js)))
    assert list(plain) == ["header", "name", "position", "velocity", "effort"]     # JointState field order
    assert plain["header"] == {"stamp": {"sec": 12, "nanosec": 340000000}, "frame_id": ""}
    assert plain["position"][:2] == [0.1, -2.5e-7] and math.isnan(plain["position"][2])
    assert plain["velocity"] == [] and plain["name"] == ["qb", "q1", "q2"]
    assert select(to_plain(js), "position.1") == -2.5e-7 and select(to_plain(js), "header.stamp.sec") == 12
    imu = Imu()
    imu.angular_velocity.z = 0.25
    imu.orientation_covariance[0] = -1.0                         # fixed-size float64[9]: a NumPy array
    cols = dict(flatten(to_plain(imu)))
    assert cols["angular_velocity.z"] == 0.25 and cols["orientation_covariance[0]"] == -1.0
    assert sum(k.startswith("orientation_covariance[") for k in cols) == 9
    assert all(isinstance(v, (int, float, str)) for v in cols.values())
    assert isinstance(to_plain(array.array("d", [1.5]))[0], float)


def test_rate_statistics_match_numpy():
    from obm_control.cli.topic import RateStats
    rng = np.random.default_rng(3)
    t = np.cumsum(0.01 + 0.001 * rng.standard_normal(500))
    st = RateStats(window=200)
    for x in t:
        st.add(float(x))
    s = st.summary()
    d = np.diff(t[-200:])
    assert s["window"] == 200
    assert s["rate"] == pytest.approx(1 / d.mean(), rel=1e-12)
    assert s["min"] == pytest.approx(d.min()) and s["max"] == pytest.approx(d.max())
    assert s["std"] == pytest.approx(d.std(), rel=1e-9)


def test_param_value_parsing_follows_the_parameter_type():
    from obm_control.cli.param import parse_value
    assert parse_value("5", 3) == 5.0 and isinstance(parse_value("5", 3), float)   # double parameter
    assert parse_value("0012", 4) == "0012"                                          # string: text as given
    assert parse_value("K22", 4) == "K22" and parse_value("true", 1) is True
    assert parse_value("[1, 2]", 8) == [1.0, 2.0]


def test_expected_errors_are_one_line_with_their_status(capsys):
    from obm_msgs_py.errors import RunFailed, UsageError
    from obm_msgs_py.jsonable import dumps
    from obm_control.cli.args import run_main
    assert dumps({"a": np.float64(1.5), "b": np.arange(2), "c": 1 + 2j}) == '{"a": 1.5, "b": [0, 1], "c": [1.0, 2.0]}'

    def bad(_argv):
        raise UsageError("--payload-width -3: must be between 0 and 10 mm\nsecond line")

    def failed(_argv):
        raise RunFailed("the plant diverged at t = 1.2 s")

    assert run_main(bad, prog="obm simulate") == 2
    assert capsys.readouterr().err == "obm simulate: error: --payload-width -3: must be between 0 and 10 mm\n"
    assert run_main(failed, prog="obm simulate") == 1
    assert capsys.readouterr().err == "obm simulate: error: the plant diverged at t = 1.2 s\n"


def test_every_project_error_is_a_user_error():
    """Each error class a user can meet subclasses UserError, so the CLI reports it in one line."""
    from obm_msgs_py.errors import RunFailed, UserError
    from obm_msgs_py.bag.reader import BagFileError
    from obm_msgs_py.nodeutil import ParameterFileError
    from obm_msgs_py.validation import FileFormatError
    from obm_plant.params import ParamError
    from obm_plant.plant import NonFiniteStateError
    from obm_plant.scenario import ScenarioError
    from obm_control.baglog import BagError
    from obm_control.campaign.spec import CampaignError
    from obm_control.design.designfile import DesignFileError
    from obm_control.design.dk import DesignError
    from obm_control.ensemble import EnsembleError
    from obm_control.laws import LawError
    from obm_control.runner import SimulationError
    for cls in (BagFileError, ParameterFileError, FileFormatError, ParamError, ScenarioError, BagError,
                CampaignError, DesignFileError, EnsembleError, LawError, SimulationError):
        assert issubclass(cls, UserError) and cls.status == 2, cls
    for cls in (NonFiniteStateError, DesignError):
        assert issubclass(cls, RunFailed) and cls.status == 1, cls


def test_native_verbs_document_every_option_and_have_real_examples():
    """Each ros2cli-style verb: help text on every option, at least one example that is not --help,
    and every example parses with the verb's own parser."""
    import importlib
    import shlex

    from obm_control.cli.args import ArgumentParser
    from obm_control.cli.registry import VERBS
    native = [v for v in VERBS if v.handler]
    assert {v.name for v in native} >= {"topic info", "node info", "param dump", "bag play", "bag export",
                                         "bag recover", "bag reindex"}
    for v in native:
        module, func = v.handler.split(":")
        parser = ArgumentParser(prog=f"obm {v.name}")
        getattr(importlib.import_module(f"obm_control.cli.{module}"), f"{func}_arguments")(parser)
        for action in parser._actions:
            assert action.help and action.help.strip(), (v.name, action.dest)
        real = [e for e in v.examples if "--help" not in e.split()]
        assert real and real == list(v.examples), v.name
        for e in real:
            words = shlex.split(e.split(">")[0])
            assert words[:1 + len(v.words)] == ["obm", *v.words], e
            parser.parse_args(words[1 + len(v.words):])
