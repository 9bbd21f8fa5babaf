"""Closed network by default (issue 14.2): every entry point runs with LOCALHOST discovery unless the
environment sets the range explicitly or the user asks for the subnet."""
from __future__ import annotations

import importlib

import pytest

from obm_msgs_py.network import ENV, closed_by_default
from rosdomain import reserve


def test_unset_becomes_localhost_explicit_wins_and_subnet_opt_in(monkeypatch):
    monkeypatch.delenv(ENV, raising=False)
    assert closed_by_default() == "LOCALHOST"
    monkeypatch.setenv(ENV, "SUBNET")
    assert closed_by_default() == "SUBNET"                    # set explicitly: the environment wins
    assert closed_by_default("localhost") == "LOCALHOST"      # the command line wins over both
    assert closed_by_default("subnet") == "SUBNET"
    monkeypatch.setenv(ENV, "")
    assert closed_by_default() == "LOCALHOST"                 # empty counts as unset
    with pytest.raises(ValueError, match="network 'lan' is unknown; allowed: localhost, subnet"):
        closed_by_default("lan")


@pytest.mark.parametrize("module", ["obm_plant.plant_node", "obm_control.controller_node",
                                    "obm_estimation.estimator_node"])
def test_node_mains_run_with_localhost(monkeypatch, module):
    """The environment a node's main hands to rclpy (run_node replaced by a probe)."""
    import os
    mod = importlib.import_module(module)
    seen = {}
    monkeypatch.delenv(ENV, raising=False)
    monkeypatch.setattr(mod, "run_node", lambda *a, **k: seen.setdefault("range", os.environ.get(ENV)) and 0)
    mod.main([])
    assert seen["range"] == "LOCALHOST"


def _domain() -> int:
    return reserve("test_msgs_network")


def test_graph_and_its_processes_run_with_localhost(monkeypatch, tmp_path):
    import os

    from obm_control.graph import GraphOptions, RigGraph
    monkeypatch.delenv(ENV, raising=False)
    g = RigGraph(GraphOptions(duration=0.3, bag=str(tmp_path / "n.mcap"), layout="multi-process",
                              domain_id=_domain()))
    m = g.run()
    assert os.environ[ENV] == "LOCALHOST" and g._child_env[ENV] == "LOCALHOST"
    assert m["completeness"]["/obm/ground_truth"]["recorded"] == m["samples_expected"]
