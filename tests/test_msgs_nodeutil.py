"""Node parameter files and tables (obm_msgs_py.nodeutil): schema from the Param tables, one-line
errors with the full key path, unknown overrides rejected, read-only start-up parameters."""
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter

from obm_control.node_params import check_parameter_file, node_tables
from obm_msgs_py.nodeutil import Param, ParameterFileError, declare, read_only
from rosdomain import reserve

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "config/nodes/rig.yaml"
PLANT_KEYS = ("scenario, mode, duration, command_timeout, watchdog_periods, diagnostics_period, "
              "require_subscribers, require_matched, autostart, start, start_timeout, settle_time, gc_freeze, switch_interval, "
              "lateness_trace, latency_trace, fault, realtime_priority, use_sim_time, start_type_description_service")


def test_committed_parameter_files_validate():
    for f in sorted((ROOT / "config/nodes").glob("*.yaml")):
        assert set(check_parameter_file(f)) <= set(node_tables()) | {"/**"}


@pytest.mark.parametrize("mutate,message", [
    (lambda d: d["plant_node"]["ros__parameters"].update(comand_timeout=1.0),
     f"key 'plant_node.ros__parameters.comand_timeout' is unknown; allowed: {PLANT_KEYS}"),
    (lambda d: d["plant_node"]["ros__parameters"].update(command_timeout=-1.0),
     "key 'plant_node.ros__parameters.command_timeout' = -1.0 is not allowed (input should be greater than or "
     "equal to 0.0001); allowed: a number ≥ 0.0001 and ≤ 60"),
    (lambda d: d["plant_node"]["ros__parameters"].update(command_timeout=1),
     "key 'plant_node.ros__parameters.command_timeout': 1 is an integer; write 1.0 (ROS parameters are typed: "
     "this one is a double)"),
    (lambda d: d["plant_node"]["ros__parameters"].update(mode="turbo"),
     "key 'plant_node.ros__parameters.mode' = 'turbo' is unknown; allowed: lockstep, realtime"),
    (lambda d: d["plant_node"]["ros__parameters"].update(watchdog_periods=5.5),
     "key 'plant_node.ros__parameters.watchdog_periods' = 5.5 is not allowed (input should be a valid integer); "
     "allowed: an integer ≥ 1 and ≤ 100000"),
    (lambda d: d.update(lidar_node={"ros__parameters": {}}),
     "key 'lidar_node' is unknown; allowed: /**, plant_node, estimator_node, controller_node"),
    (lambda d: d["plant_node"].update(params={}), "key 'plant_node.params' is unknown; allowed: ros__parameters"),
    (lambda d: d.update({"/**": {"ros__parameters": {"mode": "lockstep"}}}),
     "key '/**.ros__parameters.mode' is unknown; allowed: scenario, diagnostics_period, use_sim_time, "
     "start_type_description_service"),
    (lambda d: d["controller_node"]["ros__parameters"].update(controller={"type": "lqr"}),
     "key 'controller_node.ros__parameters.controller.type' = 'lqr' is unknown; allowed: '', pid, hinf, smc"),
])
def test_bad_parameter_files(tmp_path, mutate, message):
    d = yaml.safe_load(RIG.read_text())
    mutate(d)
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(d))
    with pytest.raises(ParameterFileError) as err:
        check_parameter_file(f)
    assert str(err.value) == f"parameter file {f} {message}"


@pytest.mark.parametrize("text,message", [("", "is empty"), ("a: [", "is not valid YAML: expected the node content"),
                                          ("- 1\n", "must be a mapping, got list")])
def test_unreadable_parameter_files(tmp_path, text, message):
    f = tmp_path / "p.yaml"
    f.write_text(text)
    with pytest.raises(ParameterFileError, match="^parameter file .*" + message):
        check_parameter_file(f)
    with pytest.raises(ParameterFileError, match="does not exist"):
        check_parameter_file(tmp_path / "missing.yaml")


def test_unknown_override_and_read_only():
    import os
    domain = reserve("test_msgs_nodeutil")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    table = read_only((Param("a", 1.0, "a", lo=0.0, hi=2.0), Param("b", True, "b")), writable=("b",))
    assert [p.read_only for p in table] == [True, False]
    try:
        n = Node("t", context=ctx, parameter_overrides=[Parameter("aa", value=1.0)])
        with pytest.raises(ParameterFileError, match=r"^parameter t.aa is unknown; allowed: a, b$"):
            declare(n, table)
        n.destroy_node()
        n = Node("t2", context=ctx)
        assert declare(n, table) == {"a": 1.0, "b": True}
        assert not n.set_parameters([Parameter("a", value=0.5)])[0].successful      # read-only
        assert n.set_parameters([Parameter("b", value=False)])[0].successful
        n.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_plant_and_estimator_start_up_parameters_are_read_only():
    tables = node_tables()
    assert [p.name for p in tables["plant_node"] if not p.read_only] == ["start"]
    assert all(p.read_only for p in tables["estimator_node"])


def test_inputs_matched_answers_from_the_readers_side(node_ctx):
    """``~/inputs_matched`` says success only once every listed subscription has paired with a publisher
    (what the start handshake asks the controller and the estimator): False with no publisher, True once
    one exists and the reader has paired with it."""
    import time

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    from obm_msgs_py.nodeutil import INPUTS_MATCHED, add_inputs_matched_service
    loop, asker, writer = (Node(n, context=node_ctx) for n in ("loop_node", "asker", "writer"))
    executor = SingleThreadedExecutor(context=node_ctx)
    for n in (loop, asker, writer):
        executor.add_node(n)
    sub = loop.create_subscription(String, "/obm_test/in", lambda _m: None, 10)
    add_inputs_matched_service(loop, [sub])
    client = asker.create_client(Trigger, f"/loop_node/{INPUTS_MATCHED}")

    def ask():
        future = client.call_async(Trigger.Request())
        executor.spin_until_future_complete(future, timeout_sec=30)
        assert future.done()
        return future.result()
    try:
        assert client.wait_for_service(timeout_sec=30)
        first = ask()
        assert not first.success and first.message == "/obm_test/in: 0"
        writer.create_publisher(String, "/obm_test/in", 10)
        deadline = time.monotonic() + 30
        while not (answer := ask()).success:
            assert time.monotonic() < deadline, answer.message
            executor.spin_once(timeout_sec=0.05)
        assert answer.message == "/obm_test/in: 1" and sub.get_publisher_count() == 1
    finally:
        executor.shutdown()
        for n in (loop, asker, writer):
            n.destroy_node()
