"""`obm topic info`, `obm node info` and `obm param dump` against a graph this test builds (one
rclpy Context on the test's own domain, LOCALHOST discovery, shut down after the test), so the
expected output is known from the construction, not from the API the verbs call."""
from __future__ import annotations

import os
import re
import subprocess
import sys
import threading

import pytest
import yaml

pytestmark = pytest.mark.ros_graph

TIMEOUT = "60"       # s: discovery bound for the verbs (a hang, never the criterion)


def obm(ctx, *args):
    env = dict(os.environ, ROS_DOMAIN_ID=str(ctx.get_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run([sys.executable, "-m", "obm_control.cli", *args], capture_output=True, text=True,
                          env=env, timeout=300)


class Spin:
    """Spin the test's nodes in a thread (their parameter services answer the CLI)."""

    def __init__(self, ctx, *nodes):
        from rclpy.executors import SingleThreadedExecutor
        self.ex = SingleThreadedExecutor(context=ctx)
        for n in nodes:
            self.ex.add_node(n)
        self.stop = threading.Event()
        self.th = threading.Thread(target=lambda: [self.ex.spin_once(timeout_sec=0.05)
                                                   for _ in iter(self.stop.is_set, True)])

    def __enter__(self):
        self.th.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.th.join()
        self.ex.shutdown()


def test_topic_info_counts_and_lists_the_endpoints(node_ctx):
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    a = rclpy.create_node("talker_a", context=node_ctx)
    b = rclpy.create_node("talker_b", namespace="/lab", context=node_ctx)
    be = ReliabilityPolicy.BEST_EFFORT
    # (the history and depth are the endpoint's own: DDS discovery does not announce them)
    made = [("talker_a", "/", "PUBLISHER", "RELIABLE"), ("talker_b", "/lab", "PUBLISHER", "BEST_EFFORT"),
            ("talker_a", "/", "SUBSCRIPTION", "RELIABLE"), ("talker_b", "/lab", "SUBSCRIPTION", "BEST_EFFORT"),
            ("talker_b", "/lab", "SUBSCRIPTION", "RELIABLE")]
    a.create_publisher(String, "/probe/chatter", QoSProfile(depth=7))
    b.create_publisher(String, "/probe/chatter", QoSProfile(depth=3, reliability=be))
    a.create_subscription(String, "/probe/chatter", lambda m: None, 10)
    b.create_subscription(String, "/probe/chatter", lambda m: None, QoSProfile(depth=5, reliability=be))
    b.create_subscription(String, "/probe/chatter", lambda m: None, QoSProfile(depth=1))
    try:
        p = obm(node_ctx, "topic", "info", "/probe/chatter", "--spin-time", "2", "--timeout", TIMEOUT)
        v = obm(node_ctx, "topic", "info", "probe/chatter", "-v", "--spin-time", "2", "--timeout", TIMEOUT)
        bad = obm(node_ctx, "topic", "info", "/probe/none", "--timeout", "2", "--spin-time", "0.5")
    finally:
        a.destroy_node()
        b.destroy_node()
    assert p.returncode == 0, p.stderr
    assert p.stdout == "Type: std_msgs/msg/String\nPublisher count: 2\nSubscription count: 3\n"
    assert v.returncode == 0, v.stderr
    assert v.stdout.startswith("Type: std_msgs/msg/String\n\nPublisher count: 2\n\n")
    blocks = re.findall(r"Node name: (\S+)\nNode namespace: (\S+)\nTopic type: std_msgs/msg/String\n"
                        r"Topic type hash: RIHS01_[0-9a-f]{64}\nEndpoint type: (\w+)\nGID: [0-9a-f.]+\nQoS profile:\n"
                        r"  Reliability: (\w+)\n  History \(Depth\): \w+ \(\d+\)\n  Durability: VOLATILE\n", v.stdout)
    assert sorted(blocks) == sorted(made)
    assert v.stdout.index("Subscription count: 3") > v.stdout.rindex("Endpoint type: PUBLISHER")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1, bad.stderr
    assert bad.stderr.startswith("obm topic info: error: topic /probe/none is not in the graph within 2 s "
                                 f"(domain {node_ctx.get_domain_id()}); topics seen: ")


def _sections(text: str) -> tuple[str, dict[str, list[str]]]:
    lines = text.splitlines()
    out: dict[str, list[str]] = {}
    for line in lines[1:]:
        if line.startswith("    "):
            out[current].append(line[4:])
        else:
            assert line.startswith("  ") and line.endswith(":"), line
            current = line.strip()[:-1]
            out[current] = []
    return lines[0], out


def test_node_info_lists_what_the_node_has(node_ctx):
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from std_srvs.srv import SetBool, Trigger
    n = rclpy.create_node("probe", namespace="/lab", context=node_ctx)
    n.create_publisher(String, "out", 10)
    n.create_publisher(JointState, "/probe_state", 10)
    n.create_publisher(String, "_hidden", 10)
    n.create_subscription(String, "in", lambda m: None, 10)
    n.create_service(Trigger, "~/reset", lambda req, res: res)
    n.create_client(SetBool, "/lab/other/enable")
    try:
        p = obm(node_ctx, "node", "info", "/lab/probe", "--spin-time", "2", "--timeout", TIMEOUT)
        h = obm(node_ctx, "node", "info", "/lab/probe", "--include-hidden", "--spin-time", "2", "--timeout", TIMEOUT)
        bad = obm(node_ctx, "node", "info", "no_such_node", "--timeout", "2")
    finally:
        n.destroy_node()
    assert p.returncode == 0, p.stderr
    name, sections = _sections(p.stdout)
    # what every rclpy node has: /rosout, parameter events, the parameter and type-description services
    standard = {f"/lab/probe/{s}: rcl_interfaces/srv/{t}" for s, t in (
        ("describe_parameters", "DescribeParameters"), ("get_parameter_types", "GetParameterTypes"),
        ("get_parameters", "GetParameters"), ("list_parameters", "ListParameters"),
        ("set_parameters", "SetParameters"), ("set_parameters_atomically", "SetParametersAtomically"))}
    standard.add("/lab/probe/get_type_description: type_description_interfaces/srv/GetTypeDescription")
    assert name == "/lab/probe"
    assert list(sections) == ["Subscribers", "Publishers", "Service Servers", "Service Clients", "Action Servers",
                              "Action Clients"]
    assert sections["Subscribers"] == ["/lab/in: std_msgs/msg/String"]
    assert sections["Publishers"] == ["/lab/out: std_msgs/msg/String", "/parameter_events: rcl_interfaces/msg/ParameterEvent",
                                      "/probe_state: sensor_msgs/msg/JointState", "/rosout: rcl_interfaces/msg/Log"]
    assert set(sections["Service Servers"]) == standard | {"/lab/probe/reset: std_srvs/srv/Trigger"}
    assert sections["Service Servers"] == sorted(sections["Service Servers"])
    assert sections["Service Clients"] == ["/lab/other/enable: std_srvs/srv/SetBool"]
    assert sections["Action Servers"] == sections["Action Clients"] == []
    assert h.returncode == 0, h.stderr
    assert _sections(h.stdout)[1]["Publishers"] == sorted(sections["Publishers"] + ["/lab/_hidden: std_msgs/msg/String"])
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "node /no_such_node not found" in bad.stderr


def test_param_dump_is_a_parameter_file_the_rig_loads(node_ctx, tmp_path):
    from rclpy.parameter import Parameter, parameter_dict_from_yaml_file

    from obm_control.controller_node import ControllerNode
    from obm_control.node_params import check_parameter_file
    from obm_estimation.estimator_node import EstimatorNode
    from obm_msgs_py.nodeutil import load_parameter_file, overrides
    est = EstimatorNode(context=node_ctx, parameter_overrides=overrides({"diagnostics_period": 2.5}))
    ctl = ControllerNode(context=node_ctx, parameter_overrides=overrides(
        {"controller.type": "pid", "controller.boundary_layer": 0.25, "require_matched": ["/obm/joint_command:1"]}))
    f = tmp_path / "dump.yaml"
    try:
        with Spin(node_ctx, est, ctl):
            p = obm(node_ctx, "param", "dump", "estimator_node", "/controller_node", "-o", str(f), "--timeout", TIMEOUT)
            s = obm(node_ctx, "param", "dump", "controller_node", "--timeout", TIMEOUT)
        truth = {"estimator_node": est.get_parameters_by_prefix(""), "controller_node": ctl.get_parameters_by_prefix("")}
    finally:
        est.destroy_node()
        ctl.destroy_node()
    assert p.returncode == 0 and p.stdout == "", p.stderr
    doc = yaml.safe_load(f.read_text())
    assert list(doc) == ["/estimator_node", "/controller_node"]
    assert all(list(block) == ["ros__parameters"] for block in doc.values())
    c = doc["/controller_node"]["ros__parameters"]
    assert c["controller"] == {"boundary_layer": 0.25, "design": "", "type": "pid"}     # nested, as ros2 writes it
    assert s.returncode == 0 and yaml.safe_load(s.stdout) == {"/controller_node": doc["/controller_node"]}
    check_parameter_file(f)                                   # what `obm rig --params` checks first
    for name, params in truth.items():
        assert set(params) >= {"use_sim_time", "diagnostics_period"}
        loaded = load_parameter_file(f, name)                 # what the rig gives the node
        assert loaded == {k: v.value for k, v in params.items()}, name
        ros = parameter_dict_from_yaml_file(str(f), target_nodes=[f"/{name}"])   # ROS's own reader
        assert set(ros) == set(params), name
        for k, msg in ros.items():
            got = Parameter.from_parameter_msg(msg)
            assert got.type_ == params[k].type_ and got.value == params[k].value, (name, k)
    assert truth["estimator_node"]["diagnostics_period"].value == 2.5
