"""``obm intruder``: a hostile participant for the command-arbitration tests and the fault study.

    obm intruder [--mode MODE] [--torque X] [--subscribers N] [--domain-id N]

It subscribes to /obm/joint_states and answers every sample at once, first, with a command that
carries the sample's own stamp (so a plant that checks stamps only would apply it). MODE:

* ``answer``     well-formed command, torque ``--torque`` × the limits on both joints (default 1)
* ``names``      joint names ``joint1, joint2`` (malformed)
* ``length``     three torques
* ``nan``        NaN torques
* ``huge``       1e300 N m
* ``wrong-type`` a std_msgs/String on /obm/joint_command (a different type on the topic)

Answers start once the command publisher has ``--subscribers`` matched subscriptions (the plant
and the recorder), so every message it counts was deliverable. It prints ``ready`` once subscribed;
on SIGINT/SIGTERM it prints one JSON object: ``{"sent": N, "samples_seen": M, "mode": ...}``.
"""
from __future__ import annotations

import json
import os
import signal
import sys

from obm_msgs_py.errors import UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm intruder"
MODES = ("answer", "names", "length", "nan", "huge", "wrong-type")


def run(*, mode: str = "answer", torque: float = 1.0, subscribers: int = 2, domain_id=None, on_ready=None) -> dict:
    """Answer every sample until SIGINT/SIGTERM; returns {"sent", "samples_seen", "mode"}.
    ``on_ready()`` is called once the node is subscribed."""
    if mode not in MODES:
        raise UsageError(f"--mode {mode}: unknown; allowed: {', '.join(MODES)}")
    if subscribers < 0:
        raise UsageError(f"--subscribers {subscribers}: must be >= 0")
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from obm_msgs_py import convert, topics
    from obm_msgs_py.network import closed_by_default
    from obm_msgs_py.nodeutil import make_executor
    from obm_msgs_py.qos import publisher_qos, subscription_qos
    from obm_plant.params import load_rig_params

    closed_by_default()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id if domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "0")))
    node = rclpy.create_node(f"intruder_{os.getpid()}", context=ctx)
    tau = [torque * float(v) for v in load_rig_params().tau_max]
    wrong = mode == "wrong-type"
    pub = node.create_publisher(String if wrong else JointState, topics.JOINT_COMMAND,
                                publisher_qos(topics.JOINT_COMMAND))
    state = {"sent": 0, "samples_seen": 0, "mode": mode}

    def on_sample(msg):
        state["samples_seen"] += 1
        if pub.get_subscription_count() < subscribers:
            return
        t_ns = convert.stamp_to_ns(msg.header.stamp)
        if wrong:
            pub.publish(String(data=f"torque please {t_ns}"))
        else:
            cmd = JointState()
            cmd.header.stamp = msg.header.stamp            # the sample's own stamp: answer-first attack
            cmd.name = ["joint1", "joint2"] if mode == "names" else list(convert.COMMAND_NAMES)
            cmd.effort = {"answer": tau, "names": tau, "length": tau + [0.0], "nan": [float("nan")] * 2,
                          "huge": [1e300, -1e300]}[mode]
            pub.publish(cmd)
        state["sent"] += 1

    node.create_subscription(JointState, topics.JOINT_STATES, on_sample, subscription_qos(topics.JOINT_STATES))
    stop = {"flag": False}
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.update(flag=True))
    ex = make_executor("events", ctx)
    ex.add_node(node)
    if on_ready is not None:
        on_ready()
    try:
        while not stop["flag"] and ctx.ok():
            ex.spin_once(timeout_sec=0.05)
    finally:
        node.destroy_node()
        ctx.try_shutdown()
    return state


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("--mode", choices=MODES, default="answer", help="what to send (default answer; see above)")
    ap.add_argument("--torque", type=float, default=1.0, help="answer: fraction of the torque limits (default 1)")
    ap.add_argument("--subscribers", type=int, default=2,
                    help="matched subscriptions of the command publisher before answering (default 2)")
    flags.add_domain_id(ap)
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    flags.check_common(args)
    state = run(mode=args.mode, torque=args.torque, subscribers=args.subscribers, domain_id=args.domain_id,
                on_ready=lambda: print("ready", flush=True))
    print(json.dumps(state), flush=True)
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
