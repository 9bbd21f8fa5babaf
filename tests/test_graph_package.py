"""obm_control.graph without a ROS graph: the run's temporary files, the child argument lists and
the attachments (issue 12 item 5)."""
import sys
import tempfile

import pytest
import yaml


@pytest.fixture
def private_tmp(monkeypatch, tmp_path):
    """tempfile writes under tmp_path only, so a leak is visible."""
    d = tmp_path / "tmp"
    d.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    return d


def test_failing_node_parameters_leave_no_scenario_file(private_tmp, tmp_path):
    from obm_control.graph import GraphOptions, RigGraph
    from obm_msgs_py.nodeutil import ParameterFileError
    with pytest.raises(ParameterFileError):
        RigGraph(GraphOptions(duration=0.1, bag=str(tmp_path / "x.mcap"), params_file=str(tmp_path / "missing.yaml")))
    assert list(private_tmp.iterdir()) == []


def test_raising_run_leaves_no_scenario_file(private_tmp, tmp_path, monkeypatch):
    from obm_control.graph import GraphOptions, RigGraph, run as run_mod

    def refuse(network):
        raise RuntimeError("refused")
    monkeypatch.setattr(run_mod, "closed_by_default", refuse)
    g = RigGraph(GraphOptions(duration=0.1, bag=str(tmp_path / "x.mcap")))
    assert g.scenario_file.is_file()
    with pytest.raises(RuntimeError, match="refused"):
        g.run()
    assert not g.scenario_file.exists() and list(private_tmp.iterdir()) == []


def test_child_parameters_round_trip_through_a_parameter_file(private_tmp, tmp_path):
    """The values reach the child as YAML in a parameter file: types and awkward strings survive."""
    from obm_control.graph import NODE_MODULES, GraphOptions, RigGraph, node_command
    from obm_msgs_py.nodeutil import load_parameter_file
    odd = {"name": "it's, [odd]: 1", "flag": False, "ratio": 0.1, "count": 3, "names": ["a", "b'c"],
           "gains": [1.5, 2.0], "numeric_text": "1e3"}
    g = RigGraph(GraphOptions(duration=0.1, bag=str(tmp_path / "x.mcap"), node_params={"controller_node": odd}))
    try:
        pfile = g.files.params_file("controller_node", g.node_params["controller_node"])
        back = load_parameter_file(pfile, "controller_node")
        assert back == g.node_params["controller_node"]
        assert {k: type(v) for k, v in back.items()} == {k: type(v) for k, v in g.node_params["controller_node"].items()}
        cmd = node_command("controller_node", pfile)
        assert cmd == [sys.executable, "-m", NODE_MODULES["controller_node"], "--ros-args", "--params-file", str(pfile)]
    finally:
        g.files.cleanup()
    assert list(private_tmp.iterdir()) == []


def test_smc_parameter_sets_are_attached(tmp_path):
    from obm_control.graph import attach_designs
    from obm_plant.scenario import load_scenario
    from obm_plant.paths import config_dir

    class Writer:
        def __init__(self):
            self.items = {}

        def add_attachment(self, name, data, media_type):
            self.items[name] = (data, media_type)

    w = Writer()
    attach_designs(w, load_scenario(None))
    controllers = config_dir() / "controllers"
    yamls = sorted(f.name for f in controllers.glob("*.yaml"))
    jsons = sorted(f.name for f in controllers.glob("*.json"))
    assert yamls and jsons
    for name in yamls:
        data, media = w.items[f"config/controllers/{name}"]
        assert media == "application/yaml" and yaml.safe_load(data) == yaml.safe_load((controllers / name).read_text())
    for name in jsons:
        assert w.items[f"config/controllers/{name}"][1] == "application/json"


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_the_live_start_conditions_hold_back_every_writer_the_view_reads(mode, tmp_path):
    """With a live view attached (``obm rig --live``) the plant's writers of every topic the view reads,
    /diagnostics included, wait at sample 0 for one more matched reader than the rig's own (the recorder
    and the controller/estimator on the samples, the recorder and the run's health reader on
    /diagnostics); in lockstep the controller's writers too. /diagnostics is VOLATILE, so a view that
    paired after the start had none of it (a busy clone: 501 samples per topic, 0 diagnostics)."""
    from obm_control.graph import GraphOptions
    from obm_control.graph.options import node_parameters
    from obm_control.live import channels
    from obm_control.live.server import start_conditions
    from obm_msgs_py import topics
    subs, params = start_conditions(1, mode)
    node = node_parameters(GraphOptions(mode=mode, require_subscribers=subs, node_params=params), tmp_path / "s.yaml")
    matched = {name: dict((i.rpartition(":")[0], int(i.rpartition(":")[2])) for i in node[name]["require_matched"])
               for name in ("plant_node", "controller_node")}
    rig_own = {topics.JOINT_STATES: 2, topics.GYRO: 2, topics.GROUND_TRUTH: 1, topics.DIAGNOSTICS: 2,
               topics.JOINT_COMMAND: 2, topics.REFERENCE: 1, topics.CONTROLLER_STATE: 1}
    plant = (topics.JOINT_STATES, topics.GYRO, topics.GROUND_TRUTH, topics.DIAGNOSTICS)
    controller = (topics.JOINT_COMMAND, topics.REFERENCE, topics.CONTROLLER_STATE, topics.DIAGNOSTICS)
    assert set(plant) | set(controller) <= set(channels.RAW_TOPICS)
    assert {t: matched["plant_node"].get(t) for t in plant} == {t: rig_own[t] + 1 for t in plant}
    want_controller = {t: rig_own[t] + 1 for t in controller} if mode == "lockstep" else \
        {t: rig_own[t] for t in controller if t != topics.DIAGNOSTICS}     # realtime: never waits for a view
    assert {t: matched["controller_node"][t] for t in matched["controller_node"]} == want_controller
