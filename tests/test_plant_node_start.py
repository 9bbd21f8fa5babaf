"""The plant node's start: sample 0 waits until its own writers have paired with the required readers
(``require_matched``), /diagnostics included, so a VOLATILE reader gets the plant's first diagnostics."""
from __future__ import annotations

import time

from livekit import wait_until


def test_sample_0_waits_for_a_diagnostics_reader_which_then_gets_the_first_diagnostics(node_ctx, monkeypatch):
    """With ``require_matched: /diagnostics:1`` the plant does not start while no reader of its
    diagnostics exists, and starts once one has paired; that reader, VOLATILE like every /diagnostics
    reader, receives the diagnostics of t = 0 (in lockstep published once sample 0 is answered).
    Before, the plant refused the topic (ValueError: not published by plant_node), and a live view whose
    diagnostics reader paired late got none."""
    monkeypatch.delenv("OBM_COMMAND_KEY", raising=False)
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from obm_msgs_py import convert, qos, topics, wire
    from obm_msgs_py.nodeutil import overrides
    from obm_plant.plant_node import PlantNode
    plant = PlantNode(context=node_ctx, parameter_overrides=overrides(
        {"mode": "lockstep", "autostart": True, "settle_time": 0.0, "start_timeout": 600.0,
         "require_subscribers": [f"{topics.JOINT_STATES}:0"], "require_matched": [f"{topics.DIAGNOSTICS}:1"]}))
    reader_node = Node("diagnostics_reader", context=node_ctx)
    executor = SingleThreadedExecutor(context=node_ctx)
    executor.add_node(reader_node)
    got = []
    try:
        plant._try_start()
        assert not plant.started                        # no reader of /diagnostics: it can never have paired
        profile = qos.subscription_qos(topics.DIAGNOSTICS)
        assert profile.durability.name == "VOLATILE"    # a reader that pairs late gets nothing from before
        reader_node.create_subscription(topics.TOPICS[topics.DIAGNOSTICS].msg_class, topics.DIAGNOSTICS,
                                        got.append, profile)
        deadline = time.monotonic() + 60.0
        while not plant.started:                        # the plant's own start check, as its timer runs it
            assert time.monotonic() < deadline, "the plant did not start once a diagnostics reader existed"
            plant._try_start()
            executor.spin_once(timeout_sec=0.01)
        plant._on_command(wire.command_bytes(0, [0.0, 0.0]))     # the controller's answer to sample 0
        wait_until(lambda: (executor.spin_once(timeout_sec=0.01), len(got) >= 1)[1], "the first diagnostics",
                   timeout=60.0)
        t_ns, statuses = convert.parse_diagnostics(got[0])
        assert t_ns == 0 and [s.name for s in statuses] == ["plant_node"]
    finally:
        plant.started = False
        executor.remove_node(reader_node)
        executor.shutdown()
        reader_node.destroy_node()
        plant.destroy_node()


def test_a_command_sent_before_the_plants_reader_paired_still_reaches_the_plant(node_ctx, monkeypatch):
    """A controller's writer can send before the plant's reader has paired with it (a restarted
    controller's writer sees its own side of the pairing only): once sample 0 is out, a new writer in
    another participant sends the answer to it at once, as a rule before the pairing (within one
    process the pairing can be quick). The plant's command reader (TRANSIENT_LOCAL, the writer's QoS)
    gets it on pairing and takes it: sample 1 follows with no miss. A VOLATILE reader, as the plant
    had until a fresh clone showed the loss, never received it (3 of 3 runs: the plant stayed at
    sample 0 for the 50 s)."""
    monkeypatch.delenv("OBM_COMMAND_KEY", raising=False)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from obm_msgs_py import qos, topics, wire
    from obm_msgs_py.nodeutil import overrides
    from obm_plant.plant_node import PlantNode
    plant = PlantNode(context=node_ctx, parameter_overrides=overrides(
        {"mode": "lockstep", "autostart": True, "settle_time": 0.0, "start_timeout": 600.0,
         "command_timeout": 60.0, "require_subscribers": [f"{topics.JOINT_STATES}:0"]}))
    executor = SingleThreadedExecutor(context=node_ctx)
    executor.add_node(plant)
    writer_node, other = None, None
    try:
        wait_until(lambda: (executor.spin_once(timeout_sec=0.01), plant.started)[1], "the plant's start",
                   timeout=60.0)
        assert plant.k == 0 and plant.t_ns == 0         # sample 0 is out; the plant waits for its answer
        other = rclpy.Context()                         # another participant, as a controller's process
        rclpy.init(context=other, domain_id=node_ctx.get_domain_id())
        writer_node = Node("late_controller", context=other)
        pub = writer_node.create_publisher(topics.TOPICS[topics.JOINT_COMMAND].msg_class, topics.JOINT_COMMAND,
                                           qos.publisher_qos(topics.JOINT_COMMAND))
        pub.publish(wire.command_bytes(0, [0.01, -0.02]))
        wait_until(lambda: (executor.spin_once(timeout_sec=0.01), plant.k >= 1)[1],
                   lambda: f"the plant to take the command (at sample {plant.k}, {plant.gate.counters()})",
                   timeout=50.0)                        # below the command timeout: no miss can end the wait
        assert plant.gate.counters()["commands_accepted"] == 1 and plant.stale_commands == 0
        assert plant.watchdog.consecutive == 0          # no missed period
        assert list(plant.tau) == [0.01, -0.02]
    finally:
        plant.started = False
        executor.remove_node(plant)
        executor.shutdown()
        if writer_node is not None:
            writer_node.destroy_node()
        if other is not None:
            other.try_shutdown()
        plant.destroy_node()
