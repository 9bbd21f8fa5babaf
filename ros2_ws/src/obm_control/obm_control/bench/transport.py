"""What one more reader in another process costs the rig's publisher: the decision behind keeping the
run's recorder in the graph's process (docs/rig.md, "Later cuts (2026-12-25)").

    python -m obm_control.bench.transport [--messages N] [--repeats R] [--quick] [--json]

``bench(messages=2000, repeats=5, quick=False) -> dict``: eight topics with the rig's sample QoS
(``qos.publisher_qos``), an /obm/joint_states-sized payload (``wire.joint_states_bytes``) published
``messages`` times on each, in this process; the readers are raw subscriptions with the recorder's QoS
that nobody spins, taken every ten rounds as the run's recorder takes them. Two arms, alternated
``repeats`` times: ``local`` (the readers in this process only) and ``remote`` (the same, plus a
reader of each topic in a child process that takes them every 2 ms). The figure is the publisher's
time per message including the local takes, min / median / max over the repeats [µs]:

* ``transport_publish_local_us``: the readers in this process only;
* ``transport_publish_remote_us``: with the reader in the child process too;
* ``transport_remote_over_local``: the ratio of the medians;
* ``transport_remote_received``: {received, sent}: what the child processes took of what the remote
  arms published (the writers' history of the earlier arms, which a transient-local reader also
  gets, is told apart by its stamp). Less than all is possible although the QoS is reliable once
  ``messages`` exceeds the writers' depth (``qos.SAMPLE_DEPTH``, 1000): the publisher here publishes
  back to back, faster than any run of the rig, and a keep-last writer overwrites what a reader in
  another process has not yet acknowledged.

Both processes run on the benchmarks' ROS domain (``ROS_DOMAIN_ID``, else 90 + pid % 10; one of the
benchmarks' graphs at a time, :func:`.common.ros_graph_lock`), LOCALHOST discovery.
"""
from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time

from .common import ros_domain, ros_graph_lock, section_entry

PROG = "python -m obm_control.bench.transport"
N_TOPICS = 8

_READER = r"""
import sys, time
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from obm_msgs_py import qos, topics
rclpy.init(domain_id=int(sys.argv[1]))
n = Node("obm_bench_transport_reader")
subs = [n.create_subscription(JointState, t, lambda d: None, qos.recorder_qos(topics.JOINT_STATES), raw=True)
        for t in sys.argv[4:]]
print("ready", flush=True)
want, stamp, got = int(sys.argv[2]), sys.argv[3].encode(), 0
quiet_until = time.monotonic() + 30           # ends 1 s after the last message (or 30 s without any)
while got < want and time.monotonic() < quiet_until:
    for s in subs:
        with s.handle:
            while (m := s.handle.take_message(JointState, True)) is not None:
                got += m[0][4:12].hex().encode() == stamp      # this arm's, not the writers' history
                quiet_until = time.monotonic() + 1.0
    time.sleep(0.002)
print(got, flush=True)
"""


def _round(pubs, data) -> None:
    for p in pubs:
        p.publish(data)


def _take_all(subs, cls) -> None:
    for s in subs:
        with s.handle:
            while s.handle.take_message(cls, True) is not None:
                pass


def _remote_reader(domain: int, env: dict, names: list[str], want: int, data: bytes, pubs) -> subprocess.Popen:
    """The child process's readers, started and paired with ``pubs``' writers."""
    child = subprocess.Popen([sys.executable, "-c", _READER, str(domain), str(want), data[4:12].hex(), *names],
                             env=env, stdout=subprocess.PIPE, text=True)
    child.stdout.readline()                                  # its readers exist
    deadline = time.monotonic() + 20
    while any(p.get_subscription_count() < 2 for p in pubs):  # and have paired with the writers
        if time.monotonic() > deadline:
            child.kill()
            raise RuntimeError("the remote reader did not pair with the publishers within 20 s")
        time.sleep(0.01)
    return child


def _alternate(node, domain: int, env: dict, names: list[str], messages: int, repeats: int) -> tuple[dict, int, int]:
    """({arm: [µs a message per repeat]}, received, sent) of the alternated arms on ``node``."""
    from sensor_msgs.msg import JointState

    from obm_msgs_py import qos, topics, wire
    pubs = [node.create_publisher(JointState, t, qos.publisher_qos(topics.JOINT_STATES)) for t in names]
    local = [node.create_subscription(JointState, t, lambda d: None, qos.recorder_qos(topics.JOINT_STATES), raw=True)
             for t in names]
    times, received, sent = {"local": [], "remote": []}, 0, 0
    for rep in range(repeats):
        for a, arm in enumerate(("local", "remote")):
            data = wire.joint_states_bytes((2 * rep + a + 1) * 1_000_000_000, 0.1, 0.2, 0.3)   # each arm's own stamp
            child = _remote_reader(domain, env, names, messages * N_TOPICS, data, pubs) if arm == "remote" else None
            t0 = time.perf_counter_ns()
            for k in range(messages):
                _round(pubs, data)
                if k % 10 == 9:                              # as the recorder takes them, in batches
                    _take_all(local, JointState)
            times[arm].append((time.perf_counter_ns() - t0) / (messages * N_TOPICS) / 1e3)
            _take_all(local, JointState)
            if child is not None:
                out, _ = child.communicate(timeout=90)
                received += int(out.split()[-1])
                sent += messages * N_TOPICS
    return times, received, sent


def bench(*, messages: int = 2000, repeats: int = 5, quick: bool = False) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    if quick:
        messages, repeats = 500, 2
    domain = int(ros_domain())
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    names = [f"/obm_bench_transport_{os.getpid()}/t{i}" for i in range(N_TOPICS)]
    with ros_graph_lock():
        ctx = Context()
        rclpy.init(context=ctx, domain_id=domain)
        try:
            node = Node("obm_bench_transport", context=ctx)
            times, received, sent = _alternate(node, domain, env, names, messages, repeats)
            node.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)

    def mmm(xs):
        return {"min": min(xs), "median": statistics.median(xs), "max": max(xs)}
    return {"transport_publish_local_us": mmm(times["local"]), "transport_publish_remote_us": mmm(times["remote"]),
            "transport_remote_over_local": statistics.median(times["remote"]) / statistics.median(times["local"]),
            "transport_remote_received": {"received": received, "sent": sent}}


def _add_arguments(p) -> None:
    p.add_argument("--messages", type=int, default=2000, help="rounds of eight publishes per arm (default 2000)")
    p.add_argument("--repeats", type=int, default=5, help="alternations of the two arms (default 5)")


parser, main = section_entry(PROG, __doc__, bench, _add_arguments, lambda a: {"messages": a.messages, "repeats": a.repeats})

if __name__ == "__main__":
    sys.exit(main())
