"""Ensembles on the ROS graph (obm_control.graph.ensemble): each lockstep member equals its headless run."""
import os
import subprocess
import sys

from obm_control.ensemble import EnsembleSpec, member_scenarios, summarise
from obm_control.runner import simulate
from obm_plant.scenario import load_scenario

from conftest import ROOT
from rosdomain import reserve


def test_rig_ensemble_members_equal_their_headless_runs(tmp_path, monkeypatch):
    """The unperturbed graph and two members, each a lockstep graph (30 s command timeout: only a hang
    reaches it), equal their headless runs; one bag per member beside the run's."""
    from obm_control.graph import GraphOptions, RigGraph
    from obm_control.graph.ensemble import run_graph_ensemble
    did = reserve("test_ros_ensemble")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    opts = GraphOptions(controller="K22", duration=5.0, bag=str(tmp_path / "e.mcap"), domain_id=did,
                        command_timeout=30.0)
    graph = RigGraph(opts)
    m = graph.run()
    m.update(run_graph_ensemble(opts=opts, scenario=graph.scenario, spec=EnsembleSpec(n=2), bag=graph.bag_path))
    sc = load_scenario(None, controller="K22", duration=5.0)
    ref = [simulate(scenario=x).metrics["rmse"] for x in member_scenarios(sc, EnsembleSpec(n=2))]
    assert m["ensemble_rmse"] == ref and m["rmse"] == simulate(scenario=sc).metrics["rmse"]
    assert {k: m[k] for k in summarise(ref)} == summarise(ref)
    assert m["ensemble_bags"] == [str(tmp_path / "e-member00.mcap"), str(tmp_path / "e-member01.mcap")]
    assert all(os.path.getsize(b) > 0 for b in m["ensemble_bags"])


def test_rig_ensemble_needs_lockstep():
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_rig.py"), "--mode", "realtime", "--ensemble", "2"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode != 0 and "lockstep" in bad.stderr and bad.stderr.strip().count("\n") == 0
