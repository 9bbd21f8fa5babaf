"""`obm bag play` (obm_msgs_py.bag.player.play): matched-subscriber handshake, acknowledged delivery
at every rate, /clock only with --clock, loops, and the command line (scripts/replay_bag.py is the
same verb).

Each test has one rclpy Context on its own ROS domain with LOCALHOST discovery, shut down at the
end; the player runs in that Context (one participant: its writers and the test's readers pair
when they are created) or as an `obm bag play` process (then the player waits for the test's
subscriptions to match before it publishes). Rates are checked through what they change in the
data (the /clock ticks' count and stamps), never through wall-clock durations.
"""
from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from rosdomain import destroy_nodes, reserve

ROOT = Path(__file__).resolve().parents[1]
HANG = 60.0          # s: bounds a hang (never a pass/fail criterion)
N = 50               # samples per topic in the synthetic bag, 10 ms apart
T0 = 1_000_000_000   # ns: the first log time


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    from obm_control.graph import run_graph
    path = tmp_path_factory.mktemp("replay") / "r.mcap"
    run_graph(duration=2.0, bag=str(path), domain_id=_domain(5))
    return path


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory):
    """/obm/gyro and /obm/joint_states, N samples each at the same log times T0 + 10 ms k."""
    from sensor_msgs.msg import Imu, JointState

    from obm_msgs_py import convert, topics
    from obm_msgs_py.bag import BagWriter
    path = tmp_path_factory.mktemp("replay_small") / "s.mcap"
    with BagWriter(path) as w:
        for k in range(N):
            t = T0 + 10_000_000 * k
            imu = Imu()
            imu.header.stamp = convert.ns_to_stamp(t)
            imu.angular_velocity.z = 0.001 * k
            w.write_message(topics.GYRO, imu)
            js = JointState()
            js.header.stamp = convert.ns_to_stamp(t)
            js.position = [float(k), 0.0, 0.0]
            w.write_message(topics.JOINT_STATES, js)
    return path


_ids = itertools.count()


def _domain(offset: int) -> int:
    return reserve(f"test_replay_bag:{offset}")


@pytest.fixture
def ctx(monkeypatch):
    import rclpy
    did = _domain(11 + next(_ids))
    monkeypatch.setenv("ROS_DOMAIN_ID", str(did))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    c = rclpy.Context()
    rclpy.init(context=c, domain_id=did)
    yield c
    destroy_nodes(c)
    c.try_shutdown()


def _recorded(path, topic):
    from obm_msgs_py.bag import BagReader
    with BagReader(path) as b:
        return [bytes(r.data) for r in b.messages([topic], decode=False)]


def _log_times(path, topic):
    from obm_msgs_py.bag import BagReader
    with BagReader(path) as b:
        return [r.log_time_ns for r in b.messages([topic], decode=False)]


class Sink:
    """Subscriptions in the test's Context, spun by a thread: raw bytes per topic, /clock stamps."""

    def __init__(self, ctx, names, clock: bool = True):
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from obm_msgs_py import convert, topics
        from obm_msgs_py.nodeutil import make_executor
        from obm_msgs_py.qos import recorder_qos
        self.node = rclpy.create_node(f"replay_sink_{next(_ids)}", context=ctx)
        self.got = {n: [] for n in names}
        self.clock: list[int] = []
        # the recorder's QoS (TRANSIENT_LOCAL, as the player's writers): the player starts once its
        # writers have matched, but a VOLATILE reader that has not yet matched the writer on its own
        # side acknowledges what comes before as not its own and never delivers it (seen once with
        # both cores busy: 0 of 50 gyro messages); a transient-local reader gets the writer's history
        for name in names:
            self.node.create_subscription(topics.TOPICS[name].msg_class, name, self.got[name].append,
                                          recorder_qos(name), raw=True)
        if clock:
            # best effort like the ROS clock QoS, deep enough that no tick is overwritten unread
            self.node.create_subscription(topics.TOPICS[topics.CLOCK].msg_class, topics.CLOCK,
                                          lambda m: self.clock.append(convert.parse_clock(m)),
                                          QoSProfile(depth=10000, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.ex = make_executor("single", ctx)
        self.ex.add_node(self.node)
        self.stop = threading.Event()
        self.th = threading.Thread(target=lambda: [self.ex.spin_once(timeout_sec=0.05)
                                                   for _ in iter(self.stop.is_set, True)])
        self.th.start()

    def wait(self, cond, what):
        deadline = time.monotonic() + HANG
        while not cond():
            assert time.monotonic() < deadline, f"no {what} within {HANG} s"
            time.sleep(0.01)                 # polling what arrived, not a handshake

    def close(self):
        self.stop.set()
        self.th.join()
        self.ex.shutdown()
        self.node.destroy_node()


@pytest.mark.parametrize("rate", [1.0, 5.0, 20.0, None])
def test_replay_delivers_every_message(bag, ctx, rate):
    """A subscriber started before the replay receives every message, byte for byte, in order."""
    from obm_msgs_py import topics
    from obm_msgs_py.bag import play
    sink = Sink(ctx, [topics.GYRO, topics.JOINT_COMMAND], clock=False)
    try:
        res = play(bag=bag, rate=rate, topics=list(sink.got), context=ctx)
        counts = res["published"]
        sink.wait(lambda: sum(map(len, sink.got.values())) >= sum(counts.values()), "replayed messages")
    finally:
        sink.close()
    for name in sink.got:
        rec = _recorded(bag, name)
        assert counts[name] == len(rec) == 201
        assert res["delivered"][name] == len(rec)
        assert [bytes(m) for m in sink.got[name]] == rec


def test_replay_without_subscriber_fails_clearly(bag, ctx):
    from obm_msgs_py.bag import PlaybackError, play
    with pytest.raises(PlaybackError, match="no matched subscriber after 0.3 s on /obm/gyro"):
        play(bag=bag, rate=None, topics=["/obm/gyro"], context=ctx, match_timeout=0.3)


def test_replay_cli_rejects_a_bad_rate(bag):
    p = subprocess.run([sys.executable, str(ROOT / "scripts/replay_bag.py"), str(bag), "--rate", "-2"],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "--rate '-2'" in p.stderr and "Traceback" not in p.stderr
    assert p.stderr.startswith("obm bag play: error: ") and p.stderr.count("\n") == 1, p.stderr


# ---------------------------------------------------------------------------------------------- /clock
@pytest.mark.parametrize("clock", [False, True])
def test_clock_is_published_only_with_clock(small_bag, ctx, clock):
    """Without --clock no /clock message arrives (the data do); with it, one tick per log time,
    carrying that log time."""
    from obm_msgs_py import topics
    from obm_msgs_py.bag import play
    names = [topics.GYRO, topics.JOINT_STATES]
    sink = Sink(ctx, names)
    try:
        res = play(bag=small_bag, rate=20.0, topics=names, clock=clock, context=ctx)
        sink.wait(lambda: all(len(sink.got[n]) >= N for n in names), "replayed messages")
        if clock:
            sink.wait(lambda: len(sink.clock) >= res["clock"], "/clock ticks")
    finally:
        sink.close()
    for n in names:
        assert [bytes(m) for m in sink.got[n]] == _recorded(small_bag, n)
    expected = sorted(set(_log_times(small_bag, topics.GYRO)))
    assert expected == [T0 + 10_000_000 * k for k in range(N)]
    if clock:
        assert res["clock"] == len(expected) and res["subscribers"][topics.CLOCK] >= 1
        assert sink.clock == expected
    else:
        assert res["clock"] == 0 and topics.CLOCK not in res["subscribers"]
        assert sink.clock == []


@pytest.mark.parametrize("rate", [2.0, 10.0])
def test_clock_frequency_follows_the_rate(small_bag, ctx, rate):
    """--clock 40: 40 ticks per wall second, so rate/40 s of bag time apart; over the bag's 0.49 s
    that is floor(0.49 * 40 / rate) + 1 ticks (10 at rate 2, 2 at rate 10)."""
    from obm_msgs_py import topics
    from obm_msgs_py.bag import play
    sink = Sink(ctx, [topics.GYRO])
    try:
        res = play(bag=small_bag, rate=rate, topics=[topics.GYRO], clock=40.0, context=ctx)
        sink.wait(lambda: len(sink.got[topics.GYRO]) >= N and len(sink.clock) >= res["clock"], "ticks and data")
    finally:
        sink.close()
    step = round(rate / 40.0 * 1e9)
    expected = [T0 + k * step for k in range(int(0.49 * 40 / rate + 1e-9) + 1)]
    assert len(expected) == {2.0: 10, 10.0: 2}[rate]
    assert res["clock"] == len(expected) and sink.clock == expected
    assert [bytes(m) for m in sink.got[topics.GYRO]] == _recorded(small_bag, topics.GYRO)


def test_loops_replay_the_bag_again(small_bag, ctx):
    """loops=3 (as fast as possible): the data three times over, and the /clock stamps restart at
    the first log time at each pass."""
    from obm_msgs_py import topics
    from obm_msgs_py.bag import play
    sink = Sink(ctx, [topics.GYRO])
    try:
        res = play(bag=small_bag, rate=None, loops=3, topics=[topics.GYRO], clock=True, context=ctx)
        sink.wait(lambda: len(sink.got[topics.GYRO]) >= 3 * N and len(sink.clock) >= res["clock"], "three passes")
    finally:
        sink.close()
    rec = _recorded(small_bag, topics.GYRO)
    assert res["loops"] == 3 and res["published"][topics.GYRO] == res["delivered"][topics.GYRO] == 3 * N
    assert [bytes(m) for m in sink.got[topics.GYRO]] == rec * 3
    assert sink.clock == [T0 + 10_000_000 * k for k in range(N)] * 3


# ---------------------------------------------------------------------------------------------- command line
def _obm_play(bag, *args):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")   # ROS_DOMAIN_ID: the ctx fixture's
    return subprocess.Popen([sys.executable, "-m", "obm_control.cli", "bag", "play", str(bag), *args],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("clock", [False, True])
def test_cli_play_with_and_without_clock(small_bag, ctx, clock):
    """`obm bag play` in its own process: it waits for the test's subscriptions (data, and /clock
    with --clock) to match, then publishes. /clock is best effort, so a tick sent before the
    test's reader has paired with the player's writer may be lost: the ticks received are log
    times of the bag, in order; without --clock there is none."""
    from obm_msgs_py import topics
    sink = Sink(ctx, [topics.GYRO])
    try:
        p = _obm_play(small_bag, "-r", "5", "--topics", topics.GYRO, *(["--clock"] if clock else []),
                      "--match-timeout", str(HANG))
        out, err = p.communicate(timeout=HANG * 2)
        assert p.returncode == 0, err
        sink.wait(lambda: len(sink.got[topics.GYRO]) >= N, "replayed messages")
    finally:
        sink.close()
    assert [bytes(m) for m in sink.got[topics.GYRO]] == _recorded(small_bag, topics.GYRO)
    expected = [T0 + 10_000_000 * k for k in range(N)]
    if clock:
        assert f"published {topics.GYRO} {N}, /clock {N}" in out
        assert sink.clock and sink.clock == [t for t in expected if t in set(sink.clock)]
        assert sink.clock[-1] == expected[-1]          # sent well after the pairing
    else:
        assert out.startswith(f"published {topics.GYRO} {N}\n") and sink.clock == []


def test_cli_loop_until_ctrl_c(small_bag, ctx):
    """`obm bag play -l` plays the bag again and again; Ctrl-C ends it with status 0."""
    from obm_msgs_py import topics
    sink = Sink(ctx, [topics.GYRO], clock=False)
    try:
        p = _obm_play(small_bag, "-l", "-r", "max", "--topics", topics.GYRO, "--match-timeout", str(HANG))
        try:
            sink.wait(lambda: len(sink.got[topics.GYRO]) > 2 * N or p.poll() is not None, "a third pass")
        finally:
            p.send_signal(signal.SIGINT)
            out, err = p.communicate(timeout=HANG)
    finally:
        sink.close()
    assert p.returncode == 0 and "Traceback" not in err, err
    got = [bytes(m) for m in sink.got[topics.GYRO]]
    rec = _recorded(small_bag, topics.GYRO)
    assert len(got) > 2 * N and got == (rec * (len(got) // N + 1))[:len(got)]
    assert "(stopped)" in out and "loops)" in out
