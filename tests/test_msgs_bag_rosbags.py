"""Every kind of bag the project writes, read by an implementation we did not write: rosbags 0.11.9
(pure-Python rosbag2 reader, ``rosbags.rosbag2.Reader`` on the single .mcap file, messages decoded
with its ROS 2 Jazzy type store). Counts, topics, types, QoS, timestamps and every decoded value are
compared with what obm_msgs_py.bag.BagReader returns.

rosbags needs the MCAP footer, which a killed writer never wrote: for that bag the complete records
are kept (a 12-line walk over MCAP's opcode/length framing, written here from the MCAP spec) and an
empty footer is appended; rosbags then finds no index and scans the data section itself. Its
``Reader.messages`` refuses an unindexed file whose log times are not monotonic (realtime arrival
order), so the scan is read through its MCAP storage plugin's ``messages_scan``.
"""
from __future__ import annotations

import dataclasses
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rosbags = pytest.importorskip("rosbags")
from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.rosbag2.errors import ReaderError  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from obm_msgs_py import qos, topics  # noqa: E402
from obm_msgs_py.bag import BagReader  # noqa: E402
from rosdomain import reserve

ROOT = Path(__file__).resolve().parents[1]
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
MAGIC = b"\x89MCAP0\r\n"


def _domain(i: int) -> int:
    return reserve(f"test_msgs_bag_rosbags:{i}")


def _killed_bag(path: Path, domain: int) -> Path:
    """run_rig.py in realtime, SIGKILLed once the bag on disk holds 100 complete samples."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    p = subprocess.Popen([sys.executable, str(ROOT / "scripts/run_rig.py"), "--mode", "realtime", "--duration", "60",
                          "--bag", str(path)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and p.poll() is None:
            if path.is_file() and path.stat().st_size > 0:
                try:
                    with BagReader(path) as r:
                        if r.message_counts.get(topics.GROUND_TRUTH, 0) >= 100:
                            break
                except ValueError:                 # header not on disk yet
                    pass
            time.sleep(0.2)                        # polling the file, not standing in for a handshake
        else:
            raise AssertionError(f"run_rig.py did not record 100 samples: {p.stderr.read() if p.stderr else ''}")
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=60)
    return path


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    from obm_control.graph import run_graph
    from obm_plant.scenario import load_scenario
    d = tmp_path_factory.mktemp("bags")
    sc = load_scenario(None, duration=3.0).replace(base_source="estimator")
    import yaml
    (d / "est.yaml").write_text(yaml.safe_dump(sc.to_dict()))
    run_graph(duration=2.0, bag=str(d / "lockstep.mcap"), domain_id=_domain(0), command_timeout=5.0)
    run_graph(duration=2.0, mode="realtime", bag=str(d / "realtime.mcap"), domain_id=_domain(1))
    run_graph(scenario=str(d / "est.yaml"), bag=str(d / "estimator.mcap"), domain_id=_domain(2), command_timeout=5.0)
    _killed_bag(d / "killed.mcap", _domain(3))
    return {k: d / f"{k}.mcap" for k in ("lockstep", "realtime", "estimator", "killed")}


def recover(src: Path, dst: Path) -> Path:
    """Keep the complete MCAP records of an unfinalised file and close it with an empty footer
    (summary start 0: readers scan the data section)."""
    data = src.read_bytes()
    assert data[:8] == MAGIC
    pos = 8
    while pos + 9 <= len(data):
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        if pos + 9 + length > len(data):
            break
        pos += 9 + length
    footer = struct.pack("<BQQQI", 0x02, 20, 0, 0, 0)
    dst.write_bytes(data[:pos] + footer + MAGIC)
    return dst


def _same(ours, theirs, where: str) -> None:
    """Recursive comparison of an mcap_ros2-decoded message with a rosbags-decoded one."""
    if dataclasses.is_dataclass(theirs):
        for f in dataclasses.fields(theirs):
            if f.name == "__msgtype__" or f.name.isupper():      # ROS constants (fields are lower case)
                continue
            _same(getattr(ours, f.name), getattr(theirs, f.name), f"{where}.{f.name}")
    elif isinstance(theirs, np.ndarray):
        np.testing.assert_array_equal(np.asarray(ours, dtype=theirs.dtype), theirs, err_msg=where)
    elif isinstance(theirs, list):
        assert len(ours) == len(theirs), where
        for i, (a, b) in enumerate(zip(ours, theirs)):
            _same(a, b, f"{where}[{i}]")
    elif isinstance(theirs, float) and np.isnan(theirs):
        assert np.isnan(ours), where
    else:
        assert ours == theirs, where


def _compare(path: Path, *, finalized: bool, scan: bool = False) -> dict:
    with BagReader(path) as ours:
        assert ours.finalized is finalized
        mine = list(ours.messages(log_time_order=False))
        info = ours.topics
        counts = ours.message_counts
    with Reader(path) as theirs:
        conns = {c.topic: c for c in theirs.connections}
        assert set(conns) == set(info)
        assert theirs.message_count == len(mine) == sum(counts.values())
        assert theirs.ros_distro in (None, "jazzy")
        for name, c in conns.items():
            assert c.msgtype == info[name].type, name
            assert c.msgcount == counts[name], name
            assert c.ext.serialization_format == "cdr"
            spec = qos.publisher_qos(name)        # the profile the nodes offer (rclpy object)
            [q] = c.ext.offered_qos_profiles
            assert (q.history.name, q.depth, q.reliability.name, q.durability.name) == \
                (spec.history.name, spec.depth, spec.reliability.name, spec.durability.name), name
        theirs_msgs = list(theirs.storage.messages_scan(theirs.connections) if scan else theirs.messages())
    assert len(theirs_msgs) == len(mine)
    # rosbags yields in log-time order per the file; compare as (topic, time, bytes) multisets and values
    key = lambda t, ns, data: (t, ns, bytes(data))                      # noqa: E731
    assert sorted(key(c.topic, ns, raw) for c, ns, raw in theirs_msgs) == \
        sorted(key(m.topic, m.log_time_ns, m.data) for m in mine)
    by_key = {key(m.topic, m.log_time_ns, m.data): m for m in mine}
    for c, ns, raw in theirs_msgs:
        decoded = TYPESTORE.deserialize_cdr(raw, c.msgtype)
        _same(by_key[key(c.topic, ns, raw)].message, decoded, f"{c.topic}@{ns}")
    return counts


@pytest.mark.parametrize("kind", ["lockstep", "realtime", "estimator"])
def test_finalised_bags_read_by_rosbags(bags, kind):
    counts = _compare(bags[kind], finalized=True)
    n = counts[topics.GROUND_TRUTH]
    assert n == {"lockstep": 201, "estimator": 301}.get(kind, n) and n > 100
    for t in (topics.JOINT_STATES, topics.GYRO, topics.JOINT_COMMAND, topics.REFERENCE):
        assert counts[t] == n if kind != "realtime" else abs(counts[t] - n) <= 2, t
    if kind == "estimator":
        assert counts[topics.BASE_ESTIMATE] == n


def test_killed_bag_read_by_rosbags_after_recovery(bags, tmp_path):
    with pytest.raises(ReaderError):                   # rosbags needs the footer a killed writer never wrote
        with Reader(bags["killed"]):
            pass
    fixed = recover(bags["killed"], tmp_path / "recovered.mcap")
    with BagReader(bags["killed"]) as r:
        killed = sorted((m.topic, m.log_time_ns, m.data) for m in r.messages(decode=False, log_time_order=False))
    with Reader(fixed) as theirs:
        got = sorted((c.topic, ns, bytes(raw)) for c, ns, raw in theirs.storage.messages_scan(theirs.connections))
    assert got == killed and len(got) > 500
    counts = _compare(fixed, finalized=False, scan=True)
    assert counts[topics.GROUND_TRUTH] >= 100
