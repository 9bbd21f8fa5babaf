"""scripts/replay_bag.py: matched-subscriber handshake, acknowledged delivery at every rate."""
from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import pytest
from rosdomain import reserve

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    from obm_control.graph import run_graph
    path = tmp_path_factory.mktemp("replay") / "r.mcap"
    run_graph(duration=2.0, bag=str(path), domain_id=_domain(5))
    return path


_ids = iter(range(1000))


def _domain(offset: int) -> int:
    return reserve(f"test_replay_bag:{offset}")


@pytest.fixture
def ctx(monkeypatch):
    import rclpy
    did = _domain(11 + next(_ids))
    monkeypatch.setenv("ROS_DOMAIN_ID", str(did))
    c = rclpy.Context()
    rclpy.init(context=c, domain_id=did)
    yield c
    c.try_shutdown()


def _recorded(path, topic):
    from obm_msgs_py.bag import BagReader
    with BagReader(path) as b:
        return [bytes(r.data) for r in b.messages([topic], decode=False)]


@pytest.mark.parametrize("rate", [1.0, 5.0, 20.0, None])
def test_replay_delivers_every_message(bag, ctx, rate):
    """A subscriber started before the replay receives every message, byte for byte, in order."""
    from obm_msgs_py import topics
    from obm_msgs_py.nodeutil import make_executor
    from obm_msgs_py.qos import subscription_qos
    import rclpy
    from replay_bag import replay
    ctx_node = rclpy.create_node("replay_sink", context=ctx)
    got = {topics.GYRO: [], topics.JOINT_COMMAND: []}
    for name in got:
        ctx_node.create_subscription(topics.TOPICS[name].msg_class, name, got[name].append,
                                     subscription_qos(name), raw=True)
    ex = make_executor("events", ctx)
    ex.add_node(ctx_node)
    stop = threading.Event()
    th = threading.Thread(target=lambda: [ex.spin_once(timeout_sec=0.05) for _ in iter(stop.is_set, True)])
    th.start()
    stats: dict = {}
    try:
        counts = replay(bag, rate=rate, topic_names=list(got), context=ctx, stats=stats)
        deadline = time.monotonic() + 30.0
        while sum(map(len, got.values())) < sum(counts.values()) and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        stop.set()
        th.join()
        ex.shutdown()
        ctx_node.destroy_node()
    for name in got:
        rec = _recorded(bag, name)
        assert counts[name] == len(rec) == 201
        assert stats["delivered"][name] == len(rec)
        assert [bytes(m) for m in got[name]] == rec


def test_replay_without_subscriber_fails_clearly(bag, ctx):
    from replay_bag import ReplayError, replay
    with pytest.raises(ReplayError, match="no matched subscriber after 0.3 s on /obm/gyro"):
        replay(bag, rate=None, topic_names=["/obm/gyro"], context=ctx, match_timeout=0.3)


def test_replay_cli_rejects_a_bad_rate(bag):
    import subprocess
    p = subprocess.run([sys.executable, str(ROOT / "scripts/replay_bag.py"), str(bag), "--rate", "-2"],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "--rate '-2'" in p.stderr and "Traceback" not in p.stderr
