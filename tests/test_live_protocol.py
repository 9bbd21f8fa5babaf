"""The live server on the Foxglove WebSocket protocol, from a plain WebSocket client: what it
advertises, that the advertised ros2msg schemas decode the messages (mcap_ros2, not rclpy), that a
lockstep run sends every recorded sample, that the derived errors equal the bag's (obm_control.metrics),
and that the run itself is the headless one (the live node is not on the loop's path)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from livekit import HANG, FoxgloveClient, wait_until
from rosdomain import reserve

PLANT_TOPICS = ("/obm/joint_states", "/obm/gyro", "/obm/ground_truth")
SAMPLE_TOPICS = ("/obm/joint_states", "/obm/gyro", "/obm/ground_truth", "/obm/joint_command",
                 "/obm/base_estimate", "/obm/reference", "/obm/controller_state")


@pytest.fixture(scope="module")
def domains():
    """One domain per run, held for the module: a live node that has just left a domain can still be in
    its graph for a moment and would satisfy the next run's start conditions."""
    return {"lockstep": reserve("test_live_protocol-lockstep"), "realtime": reserve("test_live_protocol-realtime")}


@pytest.fixture
def domain_id(monkeypatch, domains, mode):
    did = domains[mode]
    monkeypatch.setenv("ROS_DOMAIN_ID", str(did))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return did


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_run_through_the_live_server(tmp_path, domain_id, mode):
    from mcap_ros2._dynamic import generate_dynamic

    from obm_control.baglog import read_run
    from obm_control.graph import run_graph
    from obm_control.live import channels
    from obm_control.live.launch import LiveProcess
    from obm_control.metrics import tracking_error
    from obm_control.runner import simulate
    from obm_msgs_py.bag import BagReader
    from obm_plant.scenario import load_scenario

    live = LiveProcess(domain_id=domain_id, port=0, http_port=None, echo=None)
    clients = []
    try:
        url = live.lines[0].split()[2]
        clients = [FoxgloveClient(url), FoxgloveClient(url)]            # two viewers, each gets everything
        client, other = clients
        assert client.subprotocol == "foxglove.sdk.v1"
        want = set(channels.RAW_TOPICS) | set(channels.DERIVED)
        wait_until(lambda: want <= set(client.topics()) and len(client.services) >= 2, "the advertisements")
        adv = client.topics()
        for t in channels.RAW_TOPICS:
            assert (adv[t]["encoding"], adv[t]["schemaEncoding"]) == ("cdr", "ros2msg")
            assert adv[t]["schemaName"] in ("sensor_msgs/msg/JointState", "sensor_msgs/msg/Imu",
                                            "diagnostic_msgs/msg/DiagnosticArray")
        for t in channels.DERIVED:
            assert (adv[t]["encoding"], adv[t]["schemaEncoding"]) == ("json", "jsonschema")
        wait_until(lambda: want <= set(other.topics()) and len(other.services) >= 2, "the advertisements")
        for c in clients:
            c.subscribe(sorted(want))
            c.call("/obm/live/record", {"action": "status"})          # the subscriptions are in place
        page_bag = tmp_path / "from-the-page.mcap"                     # the page's "Start recording"
        assert client.call("/obm/live/record", {"action": "start", "path": str(page_bag)})["recording"] == str(page_bag)
        _assert_reads_the_relay_only(domain_id)
        bag = tmp_path / "live.mcap"
        # lockstep 5 s: the default scenario's torques and errors are zero until t = 4 s
        duration = 5.0 if mode == "lockstep" else 1.0
        m = run_graph(mode=mode, duration=duration, bag=str(bag), domain_id=domain_id, command_timeout=HANG,
                      **live.graph_options(mode=mode))
        counts = {t: m["message_counts"][t] for t in SAMPLE_TOPICS}
        assert counts["/obm/joint_states"] == 501 if mode == "lockstep" else counts["/obm/joint_states"] > 50
        # lockstep: every sample; realtime: every sample of the plant (it waits for the live node's pairing),
        # the others from the first that reached the live node on (the controller never waits for a viewer)
        exact = SAMPLE_TOPICS if mode == "lockstep" else PLANT_TOPICS
        for c in clients:
            wait_until(lambda: all(c.count(t) >= counts[t] for t in exact),
                       lambda: f"every sample over the socket: {counts} recorded, {({t: c.count(t) for t in exact})} sent")
            c.call("/obm/live/record", {"action": "status"})
            assert {t: c.count(t) for t in exact} == {t: counts[t] for t in exact}
        # /diagnostics is VOLATILE: the start conditions hold the plant's and the controller's writers
        # until the view's reader has paired (a busy clone got 0 without); on failure the message gives the
        # live node's own counts (its last line), to tell pairing from relay
        assert client.count("/diagnostics") >= 1, f"no /diagnostics at the client; the live node: {live.stop()}"
        stopped = client.call("/obm/live/record", {"action": "stop"})
        assert stopped["recording"] is None and stopped["counts"]["/obm/joint_states"] == counts["/obm/joint_states"]
        # the advertised schema text decodes what was sent (mcap_ros2's own CDR reader) into the bag's values
        with BagReader(bag) as reader:
            recorded = {}
            for rec in reader.messages(list(SAMPLE_TOPICS)):
                recorded.setdefault(rec.topic, []).append(rec.message)
        for t in SAMPLE_TOPICS:
            decode = generate_dynamic(adv[t]["schemaName"], adv[t]["schema"])[adv[t]["schemaName"]]
            sent = [decode(p) for _, p in client.messages[t]]
            stamp = lambda msg: (msg.header.stamp.sec, msg.header.stamp.nanosec)  # noqa: E731
            want = sorted(map(stamp, recorded[t]))
            assert sorted(map(stamp, sent)) == want[len(want) - len(sent):] and len(sent) > 0.9 * len(want), t
            by_stamp = {stamp(x): x for x in recorded[t]}
            for x in sent:
                y = by_stamp[stamp(x)]
                if t == "/obm/gyro":
                    assert x.angular_velocity.z == y.angular_velocity.z
                else:
                    np.testing.assert_array_equal(x.position, y.position)
                    np.testing.assert_array_equal(x.effort, y.effort)
        if mode == "realtime":                       # the joins below need the controller's first samples
            return
        # derived: the link errors are the bag's (metrics.tracking_error on read_run's log), sample by sample
        run = read_run(bag)
        err = tracking_error(run["scenario"].problem, run["true_params"], run["log"])
        ts_ns = run["scenario"].Ts * 1e9
        import json
        live_err = {round(json.loads(p)["stamp_ns"] / ts_ns): json.loads(p) for _, p in client.messages[channels.ERRORS]}
        assert len(live_err) == len(err) == len(run["log"]["t"]) and np.count_nonzero(err) > 100
        for k, e in zip(sorted(live_err), err):
            assert (live_err[k]["e1"], live_err[k]["e2"]) == pytest.approx(tuple(e), abs=1e-12)
        page_run = read_run(page_bag)              # the page's recording holds the same run
        for key in ("q", "qb", "tau", "r", "enc"):
            np.testing.assert_array_equal(page_run["log"][key], run["log"][key], err_msg=key)
        # torque fractions: the applied torque over the motors' limits
        tau = [json.loads(p) for _, p in client.messages[channels.TORQUE]]
        assert len(tau) == counts["/obm/ground_truth"] and all(abs(f) <= 1 + 1e-12 for x in tau for f in x["fraction"] if f is not None)
        # the run with the live server attached is the headless run, bit for bit
        ref = simulate(scenario=load_scenario(None, duration=duration))
        for key in ("q", "dq", "qb", "tau", "r", "enc", "gyro", "tau_raw"):
            np.testing.assert_array_equal(run["log"][key], ref.log[key], err_msg=key)
        assert math.isfinite(m["rmse"])
    finally:
        try:
            for c in clients:
                c.close()
        finally:
            last = live.stop()
    assert last.startswith("messages")


def _assert_reads_the_relay_only(domain_id):
    """The view beside ``obm rig --live`` (and its page's recording) reads the recorder's relay: no
    reader of its own on the loop's topics (obm_control.graph.relay)."""
    import rclpy
    from rclpy.node import Node

    from obm_control.graph import relay
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        probe = Node("relay_probe", context=ctx)
        wait_until(lambda: probe.count_subscribers(relay.TOPIC) >= 1, "the live view's reader of the relay")
        assert {t: probe.count_subscribers(t) for t in SAMPLE_TOPICS} == {t: 0 for t in SAMPLE_TOPICS}
    finally:
        ctx.try_shutdown()


def test_a_view_whose_reader_pairs_late_still_gets_the_first_samples():
    """The live view reads with the writers' TRANSIENT_LOCAL history: samples published before its
    reader paired still reach it. (With the loop readers' VOLATILE QoS they were lost; a busy machine
    lost the controller's and the estimator's first 65 samples that way when a recording started from
    the page had already made the run's subscriber count.) Fails on a VOLATILE reader: 0 of 5."""
    import threading

    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from obm_control.live.server import LiveNode, LiveOptions
    from obm_msgs_py import qos, topics
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=reserve("test_live_protocol-late"))
    live, stop, spinner = None, threading.Event(), None
    try:
        writer = Node("late_pairing_writer", context=ctx)
        pub = writer.create_publisher(JointState, topics.JOINT_STATES, qos.publisher_qos(topics.JOINT_STATES))

        def publish(k):
            msg = JointState()
            msg.header.stamp.sec, msg.header.stamp.nanosec = 0, 10_000_000 * k
            msg.name, msg.position = ["qb", "q1", "q2"], [0.0, 0.001 * k, 0.0]
            pub.publish(msg)
        for k in range(5):
            publish(k)                               # before the live view exists: only the history has them
        live = LiveNode(ctx, LiveOptions(port=0, http_port=None, scenario=""))
        spinner = threading.Thread(target=live.spin, args=(stop,), daemon=True)
        spinner.start()
        counts = live.view.feed.counts
        wait_until(lambda: counts.get(topics.JOINT_STATES, 0) >= 5,
                   lambda: f"the 5 samples from before the pairing ({counts.get(topics.JOINT_STATES, 0)} came)",
                   timeout=20)
        publish(5)                                   # and the live ones after them
        wait_until(lambda: counts.get(topics.JOINT_STATES, 0) >= 6, "the sample after the pairing", timeout=20)
        assert counts[topics.JOINT_STATES] == 6
    finally:
        _stop_view(ctx, stop, spinner, live)


@pytest.mark.parametrize("relays", [True, False])
def test_a_standalone_view_finds_the_relay_by_itself(relays):
    """``obm live`` (source auto) beside a running rig asks its recorder whether it relays (the
    ``live_relay`` parameter ``obm rig --live`` declares) and reads the relay if so, the topics if not."""
    import threading

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from obm_control.graph import relay
    from obm_control.live import channels
    from obm_control.live.server import LiveNode, LiveOptions
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=reserve(f"test_live_protocol-auto-{relays}"))
    live, stop, spinner, executor = None, threading.Event(), None, None
    try:
        recorder = Node(relay.RECORDER_NODE, context=ctx)          # the run's recorder, as the graph makes it
        if relays:
            recorder.declare_parameter(relay.RELAY_PARAMETER, 1)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(recorder)

        def serve():                                                 # the recorder answers parameter requests
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.05)
        spinner = threading.Thread(target=serve, daemon=True)
        spinner.start()
        live = LiveNode(ctx, LiveOptions(port=0, http_port=None, scenario="", source="auto"))
        assert live.source == ("relay" if relays else "topics")
        assert [s.topic_name for s in live.subs] == ([relay.TOPIC] if relays else list(channels.RAW_TOPICS))
    finally:
        _stop_view(ctx, stop, spinner, live, executor)


def test_a_bad_message_in_a_relay_batch_costs_only_itself():
    """A relayed message the derived channels cannot read (a foreign /obm/reference with the wrong
    names) is counted; the frames after it in the same batch still reach the view."""
    import rclpy

    from obm_control.graph import relay
    from obm_control.live.server import LiveNode, LiveOptions
    from obm_msgs_py import convert, topics, wire
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=reserve("test_live_protocol-bad-frame"))
    live = None
    try:
        live = LiveNode(ctx, LiveOptions(port=0, http_port=None, scenario="", source="relay"))
        bad = convert.serialize(convert.make_command(10_000_000, [0.0, 0.0]))       # a command's names
        frames = [(topics.JOINT_STATES, wire.joint_states_bytes(10_000_000, 0.0, 0.1, 0.2), 10_000_000),
                  (topics.REFERENCE, bad, 10_000_000),
                  (topics.JOINT_STATES, wire.joint_states_bytes(20_000_000, 0.0, 0.1, 0.2), 20_000_000),
                  (topics.REFERENCE, wire.reference_bytes(20_000_000, [0.5, 1.0]), 20_000_000)]
        live._on_batch(relay.batch_bytes(b"".join(relay.frame(*f) for f in frames)))
        counts = live.view.feed.counts
        assert (counts[topics.JOINT_STATES], counts[topics.REFERENCE]) == (2, 2)
        assert (live.bad_messages, live.bad_batches) == (1, 0)
        live._on_batch(relay.batch_bytes(b"".join(relay.frame(*f) for f in frames))[:-3])   # cut short
        assert live.bad_batches == 1
    finally:
        if live is not None:
            live.close()
        ctx.try_shutdown()


def _stop_view(ctx, stop, spinner, live, executor=None) -> None:
    """A test's teardown: stop its spinning thread, then the view, its executor and its context."""
    stop.set()
    if spinner is not None:
        spinner.join(timeout=10)
    if live is not None:
        live.close()
    if executor is not None:
        executor.shutdown()
    ctx.try_shutdown()
