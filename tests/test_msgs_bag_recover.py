"""`obm bag recover` / `obm bag reindex` (obm_msgs_py.bag.recover): a recording cut short (a killed
writer leaves its completed chunks and nothing after them) becomes a finalised bag that rosbags
0.11.9 (an independent rosbag2 reader) opens through its index; the messages, their stamps and
bytes are those of the chunks that were complete before the cut. And `obm bag` on a file that is
not a bag says so in one line naming the file, without raw bytes."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

rosbags = pytest.importorskip("rosbags")
from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.rosbag2.errors import ReaderError  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from obm_msgs_py import topics  # noqa: E402
from obm_msgs_py.bag import BagReader, BagWriter  # noqa: E402

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
GROUPS, PER_GROUP = 5, 20         # flushes (one chunk each) x samples per topic


def obm(*args):
    return subprocess.run([sys.executable, "-m", "obm_control.cli", *args], capture_output=True, text=True,
                          timeout=120)


def _write(path: Path) -> tuple[list[int], list[list[tuple[str, int, bytes]]]]:
    """A bag of GROUPS chunks (flush after each group of samples on two topics), an attachment and a
    metadata record; returns the file size after each flush and what each group wrote."""
    from sensor_msgs.msg import Imu, JointState

    from obm_msgs_py import convert
    sizes, groups = [], []
    with BagWriter(path, metadata={"commit": "abc123"}) as w:
        w.add_attachment("K22.json", b'{"name": "K22"}', "application/json")
        w.add_metadata("scenario", {"yaml": "name: cut\n"})
        k = 0
        for _g in range(GROUPS):
            group = []
            for _ in range(PER_GROUP):
                t = 2_000_000_000 + 10_000_000 * k
                imu = Imu()
                imu.header.stamp = convert.ns_to_stamp(t)
                imu.angular_velocity.z = 1e-3 * k
                js = JointState()
                js.header.stamp = convert.ns_to_stamp(t)
                js.position = [0.1 * k, -0.2 * k, 0.3]
                for topic, msg in ((topics.GYRO, imu), (topics.JOINT_STATES, js)):
                    w.write_message(topic, msg)
                    group.append((topic, t, bytes(convert.serialize(msg))))
                k += 1
            w.flush()                          # the group's chunk is on disk now
            sizes.append(path.stat().st_size)
            groups.append(group)
    return sizes, groups


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    d = tmp_path_factory.mktemp("recover")
    sizes, groups = _write(d / "full.mcap")
    return d, sizes, groups


def _rosbags(path: Path):
    with Reader(path) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        msgs = [(c.topic, t, bytes(raw)) for c, t, raw in r.messages()]       # through the index
        for c, _t, raw in r.messages():
            TYPESTORE.deserialize_cdr(raw, c.msgtype)                          # decodes
        return r.message_count, counts, msgs, r.start_time, r.end_time


@pytest.mark.parametrize("kept, into", [(2, 0), (3, 57), (5, 0)])
def test_cut_recording_recovered_is_read_by_rosbags(written, tmp_path, kept, into):
    """Cut ``into`` bytes after the end of chunk ``kept`` (0: right at it, as a SIGKILL between
    chunks leaves it; 57: in the middle of the next chunk); kept = 5 keeps every chunk but not the
    summary and footer the writer adds at close."""
    d, sizes, groups = written
    data = (d / "full.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:sizes[kept - 1] + into])
    with pytest.raises(ReaderError):                          # what a killed recording is to rosbag2 tools
        with Reader(cut):
            pass
    p = obm("bag", "recover", str(cut))
    assert p.returncode == 0, p.stderr
    expect = [m for g in groups[:kept] for m in g]
    n = len(expect)
    assert p.stdout.startswith(f"{cut}: {n} messages ({topics.GYRO} {n // 2}, {topics.JOINT_STATES} {n // 2})")
    assert ("dropped the incomplete tail" in p.stdout) is (into > 0)
    if into:
        assert f"dropped the incomplete tail of {cut}: {into} bytes after the last complete record" in p.stdout
    total, counts, msgs, start, end = _rosbags(cut)
    assert total == n and counts == {topics.GYRO: n // 2, topics.JOINT_STATES: n // 2}
    assert sorted(msgs) == sorted(expect)
    assert (start, end) == (min(t for _, t, _ in expect), max(t for _, t, _ in expect) + 1)  # rosbags: end + 1
    with BagReader(cut) as r:
        assert r.finalized and r.message_count == n
        assert r.custom_data == {"commit": "abc123"} and r.metadata("scenario") == {"yaml": "name: cut\n"}
        assert [(a.name, a.data) for a in r.attachments()] == [("K22.json", b'{"name": "K22"}')]
        md = r.rosbag2_metadata()
        assert md["message_count"] == n and md["duration"]["nanoseconds"] == end - 1 - start
        with BagReader(d / "full.mcap") as full:                # channel QoS and type hash as written
            assert r.topics == {k: v.__class__(**{**v.__dict__, "message_count": n // 2})
                                for k, v in full.topics.items()}


def test_output_file_and_the_ros2_name(written, tmp_path):
    d, sizes, groups = written
    cut = tmp_path / "k.mcap"
    cut.write_bytes((d / "full.mcap").read_bytes()[:sizes[0] + 10])
    before = cut.read_bytes()
    out = tmp_path / "sub" / "fixed.mcap"
    p = obm("bag", "reindex", str(cut), "-o", str(out))
    assert p.returncode == 0, p.stderr
    assert cut.read_bytes() == before                         # -o leaves the recording as it was
    assert _rosbags(out)[0] == len(groups[0])
    again = obm("bag", "recover", str(out))
    assert again.returncode == 0 and again.stdout.strip() == f"{out} is finalised already; nothing to recover"


@pytest.mark.parametrize("blob, what", [
    (b"myhost\n", 'it starts with "myhost\\n", not the MCAP magic'),
    (b"\x7fELF\x02\x01\x01\x00\x00\x00\x00\x00", "it starts with binary data, not the MCAP magic"),
    ("problème: \"x\"\tand a long line\n".encode(), 'it starts with "problème: \\"x\\"\\tan"..., not the MCAP magic'),
    (b"SQLite format 3\x00" + bytes(84), "it is an SQLite database, e.g. a rosbag2 .db3 bag; obm reads MCAP bags"),
    (b"#ROSBAG V2.0\n" + bytes(20), "it is a ROS 1 bag; obm reads ROS 2 MCAP bags"),
])
def test_a_file_that_is_not_a_bag_is_one_clean_line(tmp_path, blob, what):
    f = tmp_path / "hostname"
    f.write_bytes(blob)
    p = obm("bag", "info", str(f))
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr == f"obm bag info: error: {f} is not an MCAP file ({what})\n"
    assert p.stderr[:-1].isprintable()


@pytest.mark.parametrize("verb", [["export", "--to", "csv", "out"], ["recover"], ["play"]])
def test_every_bag_verb_says_the_same(tmp_path, verb):
    f = tmp_path / "hostname"
    f.write_bytes(b"myhost\n")
    p = obm("bag", verb[0], str(f), *verb[1:])
    assert p.returncode == 2 and p.stderr == \
        f'obm bag {verb[0]}: error: {f} is not an MCAP file (it starts with "myhost\\n", not the MCAP magic)\n'


def test_a_directory_holding_one_bag_is_that_bag(written, tmp_path):
    d, _sizes, groups = written
    (tmp_path / "bag").mkdir()
    os.link(d / "full.mcap", tmp_path / "bag" / "full_0.mcap")
    p = obm("bag", "info", str(tmp_path / "bag"))
    assert p.returncode == 0 and f"Messages:          {GROUPS * 2 * PER_GROUP}" in p.stdout, p.stderr
    e = obm("bag", "info", str(tmp_path))
    assert e.returncode == 2 and e.stderr.strip() == \
        f"obm bag info: error: {tmp_path} is a directory with no .mcap files; give the bag's .mcap file"
