"""Shared test fixtures."""
from __future__ import annotations

import os
from pathlib import Path

import pytest
from rosdomain import destroy_nodes, held, release_from, reserve

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("OBM_CONFIG_DIR", str(ROOT / "config"))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def nominal():
    from obm_plant.params import load_rig_params
    return load_rig_params()


@pytest.fixture(autouse=True, scope="module")
def _release_module_ros_domains():
    """The ROS domains a module's fixtures reserved (tests/rosdomain.py) are free again after the
    module (module fixtures are set up after this one, so they lie beyond the mark)."""
    mark = held()
    yield
    release_from(mark)


@pytest.fixture(autouse=True)
def _release_ros_domains(_release_module_ros_domains):
    """The ROS domains a test reserved are free again after it; a module fixture's stay held."""
    mark = held()
    yield
    release_from(mark)


@pytest.fixture
def node_ctx(monkeypatch, request):
    """One rclpy Context on a test-own ROS domain (OBM_TEST_DOMAIN_BASE/SPAN), LOCALHOST discovery;
    shut down after the test. For tests that drive a node's callbacks directly."""
    import rclpy
    did = reserve(request.node.nodeid)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    c = rclpy.Context()
    rclpy.init(context=c, domain_id=did)
    yield c
    destroy_nodes(c)
    c.try_shutdown()



# ------------------------------------------------------------------ markers (make test-fast)
#: test files that start ROS graphs (nodes in processes or threads, DDS discovery): not in test-fast
ROS_GRAPH_FILES = {"test_ros_graph.py", "test_ros_smc.py", "test_replay_bag.py", "test_rig_intruder.py",
                   "test_fault_study.py", "test_cli_graph.py", "test_msgs_network.py", "test_msgs_bag_rosbags.py",
                   "test_ros_ensemble.py", "test_cli_graph_info.py", "test_live_protocol.py", "test_live_browser.py"}
#: make test's xdist groups of the ROS-graph files (seconds on a loaded 2-core machine, `--durations`):
#: the fault study 165, the intruder 100, replay 32, rosbags 19, network 15 | the CLI on a graph 156,
#: the graph 60, graph info 21, SMC graph 21, ensemble 9
ROS_GROUP = {**dict.fromkeys(("test_fault_study.py", "test_rig_intruder.py", "test_replay_bag.py",
                              "test_msgs_bag_rosbags.py", "test_msgs_network.py"), "ros_graph_a"),
             **dict.fromkeys(("test_cli_graph.py", "test_ros_graph.py", "test_cli_graph_info.py",
                              "test_ros_smc.py", "test_ros_ensemble.py", "test_live_protocol.py",
                              "test_live_browser.py"), "ros_graph_b")}
assert set(ROS_GROUP) == ROS_GRAPH_FILES
#: single tests of more than ~10 s on an idle 2-core machine (in `make test`, not in `make test-fast`)
SLOW_TESTS = ("test_msgs_bag_metadata.py::test_metadata_yaml_round_trips_any_string",
              "test_law_smc.py::test_1khz_closed_loops_fine_encoders_all_nominal_scenarios",
              "test_smc_study.py::", "test_smc_stability.py::test_cli_json_and_bad_set",
              "test_cli_errors.py::", "test_bench.py::", "test_design_files.py::test_F_search",
              "test_design_mu_files.py::", "test_design_check.py::test_committed_design_is_current",
              "test_design_muc.py::test_muc_certified_and_realisation_independent", "test_campaign.py::", "test_campaign_tune.py::",
              "test_estimation_study.py::", "test_fuzz_readers.py::", "test_control_scenario.py::test_cli")


#: the longest xdist groups first (worker seconds in an idle `make test`: the two ROS-graph groups
#: ~240 and ~300, identify 99, the quick bench 86, the μ files 70), so that no long file starts
#: last and leaves the other workers idle at the end (xdist hands out groups in collection order)
LONG_FIRST = ("ros_graph_b", "ros_graph_a", "test_identify.py", "test_bench.py", "test_design_mu_files.py")


def pytest_collection_modifyitems(config, items):
    def rank(item):
        name = Path(str(item.fspath)).name
        group = ROS_GROUP.get(name, name)
        return LONG_FIRST.index(group) if group in LONG_FIRST else len(LONG_FIRST)
    items.sort(key=rank)                # stable: the order within a group is kept
    for item in items:
        name = Path(str(item.fspath)).name
        if name in ROS_GRAPH_FILES:
            item.add_marker(pytest.mark.ros_graph)
        # make test (pytest-xdist, --dist loadgroup): a file's tests together (their module fixtures run
        # once); the ROS-graph files in two groups of about equal time, so at most two graphs run at once
        item.add_marker(pytest.mark.xdist_group(ROS_GROUP.get(name, name)))
        if any(f"{name}::{item.name}".startswith(s) for s in SLOW_TESTS):
            item.add_marker(pytest.mark.slow)
