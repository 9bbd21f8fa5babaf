"""obm_msgs_py.bag: rosbag2-compatible MCAP writing, reading (also of killed-writer files), recording."""
import os
import signal
import struct
import subprocess
import sys
import textwrap
import time
import uuid

import numpy as np
import pytest
import rclpy
import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from obm_msgs_py import bag, qos, schema, topics
from obm_msgs_py import convert as cv
from rosdomain import reserve

PERIOD = 10_000_000  # 10 ms


def sample_messages(n=6):
    """(topic, msg, t_ns) for every OBM topic, n periods, realistic values."""
    out = []
    for k in range(n):
        t = 1_000_000_000 + k * PERIOD
        out += [
            (topics.CLOCK, cv.make_clock(t), t),
            (topics.JOINT_STATES, cv.make_joint_states(t, 0.01 * k, 0.1 * k, -0.2 * k), t),
            (topics.GYRO, cv.make_gyro(t, 0.3 + k, sigma=0.14), t),
            (topics.GROUND_TRUTH, cv.make_ground_truth(t, [k, 2 * k], [0.5, 0.25], 0.1, 0.2, 0.3,
                                                       [1.0, -1.0]), t),
            (topics.BASE_ESTIMATE, cv.make_base_estimate(t, 0.1 * k, 0.2), t),
            (topics.JOINT_COMMAND, cv.make_command(t, [0.5 * k, -0.25]), t),
            (topics.REFERENCE, cv.make_reference(t, [0.5, 1.0], [0, 0], [0, 0],
                                                 {"rg1": 0.52, "rg2": 1.57}), t),
            (topics.CONTROLLER_STATE, cv.make_controller_state(t, 0.1 * k, 0.2, [3.0, -4.0]), t),
            (topics.DIAGNOSTICS, cv.make_diagnostics(t, "plant_node", "OK", "running",
                                                     {"step": k, "misses": 0}), t),
        ]
    return out


def write_bag(path, messages, serializer=cv.serialize, **kw):
    """Write messages (real CDR bytes); returns the payloads written, in order."""
    payloads = []
    with bag.BagWriter(path, **kw) as w:
        for name, spec in topics.TOPICS.items():
            w.add_topic(name, spec.type)
        for name, msg, t in messages:
            data = serializer(msg)
            payloads.append(data)
            assert w.write(name, data, t)
    assert w.closed
    return payloads


PARSERS = {
    topics.JOINT_STATES: cv.parse_joint_states, topics.GYRO: cv.parse_gyro,
    topics.GROUND_TRUTH: cv.parse_ground_truth, topics.JOINT_COMMAND: cv.parse_command,
    topics.BASE_ESTIMATE: cv.parse_base_estimate, topics.REFERENCE: cv.parse_reference,
    topics.CONTROLLER_STATE: cv.parse_controller_state,
    topics.DIAGNOSTICS: cv.parse_diagnostics, topics.CLOCK: cv.parse_clock,
}


def test_round_trip_every_topic_through_mcap_ros2(tmp_path):
    msgs = sample_messages()
    path = tmp_path / "run.mcap"
    payloads = write_bag(path, msgs, serializer=serialize_message)   # plain rclpy bytes
    with bag.BagReader(path) as r:
        assert r.finalized and not r.truncated
        got = list(r.messages(log_time_order=False))
    assert len(got) == len(msgs)
    for (name, msg, t), data, m in zip(msgs, payloads, got):
        assert (m.topic, m.type, m.log_time_ns, m.publish_time_ns) == \
            (name, topics.TOPICS[name].type, t, t)
        assert m.data == data                              # payload stored as given
        parse = PARSERS[name]
        assert repr(parse(m.message)) == repr(parse(msg))  # mcap_ros2 decode == rclpy values
    # spot-check decoded fields directly
    gt = next(m.message for m in got if m.topic == topics.GROUND_TRUTH)
    assert list(gt.name) == ["q1", "q2", "qb"] and list(gt.effort) == [1.0, -1.0, 0.3]
    diag = next(m.message for m in got if m.topic == topics.DIAGNOSTICS)
    assert diag.status[0].name == "plant_node" and diag.status[0].values[0].key == "step"


def test_iteration_yields_topic_type_time_message(tmp_path):
    path = tmp_path / "a.mcap"
    write_bag(path, sample_messages(2))
    with bag.BagReader(path) as r:
        recs = list(r)
    topic, typ, t, msg = recs[0]
    assert topic == topics.CLOCK and typ == "rosgraph_msgs/msg/Clock" and t == 1_000_000_000
    assert cv.parse_clock(msg) == t
    assert [x.log_time_ns for x in recs] == sorted(x.log_time_ns for x in recs)


def test_two_writes_are_byte_identical(tmp_path):
    kw = dict(metadata={"scenario": "default"}, attachments=[("s.yaml", b"a: 1\n", "text/yaml")])
    # same file name in two directories: the name is part of the rosbag2 metadata
    pa = write_bag(tmp_path / "a" / "run.mcap", sample_messages(), **kw)
    pb = write_bag(tmp_path / "b" / "run.mcap", sample_messages(), **kw)
    assert pa == pb                      # canonical serialization: equal messages, equal bytes
    a, b = (tmp_path / "a" / "run.mcap").read_bytes(), (tmp_path / "b" / "run.mcap").read_bytes()
    assert a == b                        # and the writer adds nothing run-dependent
    with bag.BagReader(tmp_path / "a" / "run.mcap") as ra, \
            bag.BagReader(tmp_path / "b" / "run.mcap") as rb:
        da = [m.data for m in ra.messages(decode=False)]
        assert da == [m.data for m in rb.messages(decode=False)] == pa
    # write_message (serializes itself) gives the same payloads too
    with bag.BagWriter(tmp_path / "c.mcap") as w:
        for name, msg, t in sample_messages():
            w.write_message(name, msg)
    with bag.BagReader(tmp_path / "c.mcap") as rc:
        assert sorted(m.data for m in rc.messages(decode=False)) == sorted(pa)


def test_mcap_layout_like_rosbag2(tmp_path):
    path = tmp_path / "x.mcap"
    msgs = sample_messages(4)
    write_bag(path, msgs, compression="lz4")
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        assert header.profile == "ros2"
        assert "obm_msgs_py" in header.library
        assert summary is not None and summary.statistics is not None
        st = summary.statistics
        assert st.message_count == len(msgs)
        assert st.channel_count == len(topics.TOPICS)
        assert st.schema_count == len({s.type for s in topics.TOPICS.values()})  # once per type
        assert st.chunk_count >= 1 and len(summary.chunk_indexes) == st.chunk_count
        assert all(ci.compression == "lz4" for ci in summary.chunk_indexes)
        assert all(ci.message_index_length > 0 for ci in summary.chunk_indexes)
        assert st.message_start_time == msgs[0][2] and st.message_end_time == msgs[-1][2]
        for sc in summary.schemas.values():
            assert sc.encoding == "ros2msg"
            assert sc.data.decode() == schema.message_definition(sc.name)
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert ch.metadata["topic_type_hash"] == schema.type_hash(topics.TOPICS[ch.topic].type)
            (p,) = qos.qos_profiles_from_yaml(ch.metadata["offered_qos_profiles"])
            assert p == qos.publisher_qos(ch.topic)
            assert st.channel_message_counts[ch.id] == 4
        # sequence numbers count per channel from 1
        seqs = {}
        for _s, ch, m in reader.iter_messages(log_time_order=False):
            seqs.setdefault(ch.topic, []).append(m.sequence)
        assert all(v == [1, 2, 3, 4] for v in seqs.values())


def test_rosbag2_metadata_record(tmp_path):
    path = tmp_path / "meta.mcap"
    msgs = sample_messages(5)
    write_bag(path, msgs, metadata={"scenario": "attitude_global", "seed": "7"})
    with bag.BagReader(path) as r:
        recs = [(n, d) for n, d in r.metadata_records() if n == "rosbag2"]
        assert len(recs) == 2                       # at open and at close, like SequentialWriter
        initial = yaml.safe_load(recs[0][1]["serialized_metadata"])
        assert initial["message_count"] == 0 and initial["topics_with_message_count"] == []
        assert initial["starting_time"]["nanoseconds_since_epoch"] == 2**63 - 1
        md = r.rosbag2_metadata()
        assert md == yaml.safe_load(recs[-1][1]["serialized_metadata"])
        assert r.custom_data == {"scenario": "attitude_global", "seed": "7"}
    assert list(md) == ["version", "storage_identifier", "duration", "starting_time",
                        "message_count", "topics_with_message_count", "compression_format",
                        "compression_mode", "relative_file_paths", "files", "custom_data",
                        "ros_distro"]
    assert md["version"] == 9 and md["storage_identifier"] == "mcap" and md["ros_distro"] == "jazzy"
    assert md["message_count"] == len(msgs)
    assert md["starting_time"]["nanoseconds_since_epoch"] == msgs[0][2]
    assert md["duration"]["nanoseconds"] == msgs[-1][2] - msgs[0][2]
    assert md["relative_file_paths"] == ["meta.mcap"]
    assert md["files"] == [{"path": "meta.mcap",
                            "starting_time": {"nanoseconds_since_epoch": msgs[0][2]},
                            "duration": {"nanoseconds": msgs[-1][2] - msgs[0][2]},
                            "message_count": len(msgs)}]
    assert md["compression_format"] == "" and md["compression_mode"] == ""
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in md["topics_with_message_count"]}
    assert counts == {name: 5 for name in topics.TOPICS}
    for t in md["topics_with_message_count"]:
        tm = t["topic_metadata"]
        assert tm["type"] == topics.TOPICS[tm["name"]].type
        assert tm["serialization_format"] == "cdr"
        assert tm["type_description_hash"].startswith("RIHS01_")
        assert isinstance(tm["offered_qos_profiles"], list)       # version 9: a list, not a string
        assert qos.qos_profiles_from_yaml(tm["offered_qos_profiles"]) == [qos.publisher_qos(tm["name"])]


def test_empty_bag_metadata(tmp_path):
    with bag.BagWriter(tmp_path / "e.mcap") as w:
        pass
    assert w.closed
    with bag.BagReader(tmp_path / "e.mcap") as r:
        md = r.rosbag2_metadata()
        assert r.finalized and r.message_count == 0
    assert md["message_count"] == 0 and md["duration"]["nanoseconds"] == 0
    assert md["starting_time"]["nanoseconds_since_epoch"] == 2**63 - 1
    assert md["custom_data"] is None


def test_metadata_records_and_attachments(tmp_path):
    path = tmp_path / "att.mcap"
    with bag.BagWriter(path, attachments=[("design.yaml", b"gamma: 1.2\n", "text/yaml")]) as w:
        w.add_metadata("scenario", {"yaml": "problem: attitude-global\nseed: 3\n"})
        w.add_attachment("blob.bin", b"\x00\x01\x02", log_time_ns=5)
        with pytest.raises(ValueError):
            w.add_metadata("rosbag2", {"x": "y"})
    with bag.BagReader(path) as r:
        assert r.metadata("scenario") == {"yaml": "problem: attitude-global\nseed: 3\n"}
        assert r.metadata("nope") is None
        atts = {a.name: a for a in r.attachments()}
        assert atts["design.yaml"].data == b"gamma: 1.2\n"
        assert atts["design.yaml"].media_type == "text/yaml"
        assert atts["blob.bin"].data == b"\x00\x01\x02" and atts["blob.bin"].log_time == 5
        assert r.attachment("blob.bin").data == b"\x00\x01\x02"


def test_writer_errors_and_idempotent_close(tmp_path):
    path = tmp_path / "c.mcap"
    w = bag.BagWriter(path)
    cid = w.add_topic(topics.JOINT_STATES, "sensor_msgs/JointState")
    assert w.add_topic(topics.JOINT_STATES, "sensor_msgs/msg/JointState") == cid
    with pytest.raises(ValueError):
        w.add_topic(topics.JOINT_STATES, "sensor_msgs/msg/Imu")
    with pytest.raises(KeyError):
        w.write("/not/added", b"\x00\x01\x00\x00", 0)
    with pytest.raises(ValueError):
        w.write(topics.JOINT_STATES, b"\x00\x01\x00\x00", -1)
    assert w.write_message(topics.JOINT_STATES, cv.make_joint_states(PERIOD, 0, 0, 0))
    assert w.write_message(topics.CLOCK, cv.make_clock(2 * PERIOD))   # OBM topic added on use
    w.close()
    w.close()
    assert not w.write(topics.JOINT_STATES, b"\x00\x01\x00\x00", 0)
    assert w.dropped_after_close == 1
    with pytest.raises(RuntimeError):
        w.add_topic(topics.GYRO, "sensor_msgs/msg/Imu")
    with pytest.raises(FileExistsError):
        bag.BagWriter(path)
    with bag.BagReader(path) as r:
        assert r.message_counts == {topics.JOINT_STATES: 1, topics.CLOCK: 1}
        assert [m.log_time_ns for m in r.messages()] == [PERIOD, 2 * PERIOD]
    bag.BagWriter(path, overwrite=True).close()


def test_context_manager_finalises_on_exception(tmp_path):
    path = tmp_path / "exc.mcap"
    with pytest.raises(RuntimeError, match="boom"):
        with bag.BagWriter(path) as w:
            w.write_message(topics.CLOCK, cv.make_clock(1))
            raise RuntimeError("boom")
    with bag.BagReader(path) as r:
        assert r.finalized and r.message_count == 1


def test_close_requested_during_write_is_deferred(tmp_path):
    """A signal handler that closes the bag while a write is in progress on the same thread."""
    path = tmp_path / "sig.mcap"
    w = bag.BagWriter(path)
    w.add_topic(topics.CLOCK, "rosgraph_msgs/msg/Clock")
    inner = w._writer.add_message
    calls = []

    def interrupted(**kw):
        w.close()                  # what the handler would do, mid-write
        calls.append(w.closed)     # not closed yet: the write in progress must finish first
        inner(**kw)

    w._writer.add_message = interrupted
    assert w.write(topics.CLOCK, serialize_message(cv.make_clock(5)), 5)
    assert calls == [False] and w.closed
    with bag.BagReader(path) as r:
        assert r.finalized and r.message_count == 1
        assert r.rosbag2_metadata()["message_count"] == 1


def test_real_signal_handler_closes_bag(tmp_path):
    path = tmp_path / "alarm.mcap"
    w = bag.BagWriter(path, chunk_size=4096)
    w.add_topic(topics.CLOCK, "rosgraph_msgs/msg/Clock")
    old = signal.signal(signal.SIGALRM, lambda *_: w.close())
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.05)
        deadline = time.monotonic() + 5.0
        k = 0
        while w.write(topics.CLOCK, serialize_message(cv.make_clock(k)), k):
            k += 1
            assert time.monotonic() < deadline, "signal never arrived"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    assert w.closed and k > 0
    with bag.BagReader(path) as r:
        assert r.finalized
        assert r.message_count == w.message_count == k
        assert r.rosbag2_metadata()["message_count"] == k


def test_unfinalised_file_readable_up_to_last_flushed_chunk(tmp_path):
    path = tmp_path / "killed.mcap"
    script = textwrap.dedent(f"""
        import os, signal
        from rclpy.serialization import serialize_message
        from obm_msgs_py import bag, convert as cv, topics
        w = bag.BagWriter({str(path)!r}, metadata={{"run": "killed"}})
        w.add_topic(topics.JOINT_STATES, "sensor_msgs/msg/JointState")
        for k in range(30):
            if k in (10, 20):
                w.flush()
            w.write(topics.JOINT_STATES, serialize_message(cv.make_joint_states(k, k, 0.0, 0.0)), k)
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    with bag.BagReader(path) as r:
        assert not r.finalized and r.statistics is None
        assert r.profile == "ros2"
        msgs = list(r.messages())
        assert [cv.parse_joint_states(m.message).qb for m in msgs] == [float(k) for k in range(20)]
        assert r.message_counts == {topics.JOINT_STATES: 20}
        md = r.rosbag2_metadata()               # the record written at open
        assert md["version"] == 9 and md["custom_data"] == {"run": "killed"}
        assert r.topics[topics.JOINT_STATES].type == "sensor_msgs/msg/JointState"


def test_truncated_at_every_cut_yields_a_prefix(tmp_path):
    path = tmp_path / "full.mcap"
    msgs = [(topics.CLOCK, cv.make_clock(k * PERIOD), k * PERIOD) for k in range(40)]
    with bag.BagWriter(path, chunk_size=300) as w:        # many small chunks
        w.add_topic(topics.CLOCK, "rosgraph_msgs/msg/Clock")
        for name, msg, t in msgs:
            w.write(name, serialize_message(msg), t)
    data = path.read_bytes()
    full = [t for _, _, t in msgs]
    cut_path = tmp_path / "cut.mcap"
    seen_counts = set()
    for cut in range(0, len(data), 37):
        cut_path.write_bytes(data[:cut])
        try:
            r = bag.BagReader(cut_path)
        except bag.BagFileError:
            assert cut < 200         # only when not even the header survived
            continue
        with r:
            assert not r.finalized
            got = [m.log_time_ns for m in r.messages(log_time_order=False)]
            assert got == full[:len(got)]
            assert r.message_count == len(got)
            seen_counts.add(len(got))
    assert 0 in seen_counts and max(seen_counts) == len(full)
    assert len(seen_counts) > 5      # chunks really are recovered one by one


class _FakeClock:
    def __init__(self):
        self.t = 5_000

    def now(self):
        class _T:
            nanoseconds = self.t
        return _T()


class _FakeNode:
    """Just enough of rclpy.Node for BagRecorder, to drive its callbacks without DDS."""

    def __init__(self):
        self.subs = {}
        self.clock = _FakeClock()
        self.destroyed = []
        self.warnings = []

    def get_clock(self):
        return self.clock

    def create_subscription(self, cls, name, callback, profile, raw=False, callback_group=None):
        assert raw is True
        self.subs[name] = (cls, callback, profile)
        return name

    def destroy_subscription(self, sub):
        self.destroyed.append(sub)

    def get_logger(self):
        node = self

        class _Log:
            def warning(self, text):
                node.warnings.append(text)
        return _Log()


def test_recorder_callbacks_times_errors_and_canonicalization(tmp_path):
    node = _FakeNode()
    w = bag.BagWriter(tmp_path / "fake.mcap")
    rec = bag.BagRecorder(node, [topics.JOINT_STATES, topics.CLOCK], w, publish_time="source",
                          canonicalize=True)
    assert set(node.subs) == {topics.JOINT_STATES, topics.CLOCK}
    assert node.subs[topics.CLOCK][2].depth >= qos.RECORDER_DEPTH
    cb = node.subs[topics.JOINT_STATES][1]
    raw = bytearray(serialize_message(cv.make_joint_states(3 * PERIOD, 0.5, 0.25, 0.125)))
    raw[17:20] = b"\xaa\xbb\xcc"                 # garbage in the padding after frame_id
    cb(bytes(raw), {"source_timestamp": 77})
    cb(b"\x00\x01\x00\x00\x01", {})               # too short to carry a stamp
    node.subs[topics.CLOCK][1](serialize_message(cv.make_clock(4 * PERIOD)), {})
    assert rec.counts == {topics.JOINT_STATES: 1, topics.CLOCK: 1} and rec.total == 2
    assert rec.errors == {topics.JOINT_STATES: 1, topics.CLOCK: 0}
    # the short message is reported twice: its padding cannot be walked, and it has no stamp
    assert rec.not_canonical == {topics.JOINT_STATES: 1}
    assert rec.error_reasons[topics.JOINT_STATES].startswith("not recorded: ")
    assert [w.split(":")[0] for w in node.warnings] == [f"bag recorder, {topics.JOINT_STATES}"] * 2
    rec.stop()
    rec.stop()
    assert sorted(node.destroyed) == sorted([topics.JOINT_STATES, topics.CLOCK])
    w.close()
    with bag.BagReader(tmp_path / "fake.mcap") as r:
        js, clk = list(r.messages(log_time_order=False))
    assert (js.log_time_ns, js.publish_time_ns) == (3 * PERIOD, 77)     # header stamp, source time
    assert (clk.log_time_ns, clk.publish_time_ns) == (4 * PERIOD, 4 * PERIOD)  # no source time
    assert js.data == cv.serialize(cv.make_joint_states(3 * PERIOD, 0.5, 0.25, 0.125))
    # log_time='clock' uses the recorder clock; a header-less type would too
    node2 = _FakeNode()
    w2 = bag.BagWriter(tmp_path / "fake2.mcap")
    bag.BagRecorder(node2, [("/chatter", "std_msgs/msg/String")], w2, log_time="clock")
    from std_msgs.msg import String
    node2.subs["/chatter"][1](serialize_message(String(data="hi")))     # publish_time='log': no info arg
    w2.close()
    with bag.BagReader(tmp_path / "fake2.mcap") as r:
        (m,) = list(r.messages())
    assert m.log_time_ns == 5_000 and m.message.data == "hi"
    with pytest.raises(KeyError):
        bag.BagRecorder(_FakeNode(), ["/not/obm"], w2)
    with pytest.raises(ValueError):
        bag.BagRecorder(_FakeNode(), [topics.CLOCK], w2, log_time="wall")


# ---- live recording with rclpy ------------------------------------------------------------------

@pytest.fixture
def ros_context(monkeypatch):
    domain = reserve("test_msgs_bag")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        yield ctx
    finally:
        if ctx.ok():
            rclpy.shutdown(context=ctx)


def spin_until(executor, cond, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.02)
    return True


def test_recorder_pairing_late_gets_what_the_writer_sent_before_and_a_loop_reader_does_not(tmp_path, ros_context):
    """The restarted-controller case, made deterministic: a command writer publishes before any reader
    exists (as a writer does whose readers pair late); the recorder's reader, created afterwards,
    gets every one of those commands (transient-local history), the plant's kind of reader none
    (volatile: a loop never answers a writer's past); what follows reaches both."""
    n_before, n_after = 30, 5
    node = rclpy.create_node(f"obm_late_reader_{uuid.uuid4().hex[:8]}", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    writer = bag.BagWriter(tmp_path / "late.mcap")
    loop_got, recorder = [], None
    try:
        pub = node.create_publisher(JointState, topics.JOINT_COMMAND, qos.publisher_qos(topics.JOINT_COMMAND))
        for k in range(n_before):
            pub.publish(cv.make_command(k * PERIOD, [0.001 * k, 0.0]))
        node.create_subscription(JointState, topics.JOINT_COMMAND, loop_got.append,
                                 qos.subscription_qos(topics.JOINT_COMMAND))
        recorder = bag.BagRecorder(node, [(topics.JOINT_COMMAND, "sensor_msgs/msg/JointState")], writer)
        assert spin_until(executor, lambda: pub.get_subscription_count() >= 2), "no discovery"
        assert spin_until(executor, lambda: recorder.total >= n_before), recorder.counts
        for k in range(n_before, n_before + n_after):
            pub.publish(cv.make_command(k * PERIOD, [0.001 * k, 0.0]))
        assert spin_until(executor, lambda: recorder.total == n_before + n_after and len(loop_got) == n_after), \
            (recorder.counts, len(loop_got))
    finally:
        if recorder is not None:
            recorder.stop()
        executor.shutdown()
        node.destroy_node()
        writer.close()
    assert [m.header.stamp.nanosec for m in loop_got] == [k * PERIOD for k in range(n_before, n_before + n_after)]
    with bag.BagReader(tmp_path / "late.mcap") as r:
        assert [m.log_time_ns for m in r.messages()] == [k * PERIOD for k in range(n_before + n_after)]


def test_live_recorder_records_all_messages(tmp_path, ros_context):
    n = 40
    topic = f"/obm_test_{os.getpid()}_{uuid.uuid4().hex[:8]}/joint_states"
    node = rclpy.create_node(f"obm_bag_test_{uuid.uuid4().hex[:8]}", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    w_header = bag.BagWriter(tmp_path / "header.mcap")
    w_clock = bag.BagWriter(tmp_path / "clock.mcap")
    recorders = []
    try:
        pub = node.create_publisher(JointState, topic, qos.publisher_qos(topics.JOINT_STATES))
        spec = (topic, "sensor_msgs/msg/JointState")
        recorders.append(bag.BagRecorder(node, [spec], w_header, canonicalize=True))
        recorders.append(bag.BagRecorder(node, [spec], w_clock, log_time="clock",
                                         publish_time="source"))
        assert spin_until(executor, lambda: pub.get_subscription_count() >= 2), "no discovery"
        for k in range(n):
            pub.publish(cv.make_joint_states(k * PERIOD, 0.0, 0.001 * k, -0.001 * k))
        assert spin_until(executor, lambda: all(r.total == n for r in recorders)), \
            [r.counts for r in recorders]
        assert recorders[0].counts == {topic: n} and recorders[0].errors == {topic: 0}
        # closing a writer while its recorder still runs drops, never raises
        w_header.close()
        for k in range(n, n + 3):
            pub.publish(cv.make_joint_states(k * PERIOD, 0.0, 0.0, 0.0))
        assert spin_until(executor, lambda: w_header.dropped_after_close == 3
                          and recorders[1].total == n + 3)
        assert recorders[0].total == n
    finally:
        for r in recorders:
            r.stop()
        executor.shutdown()
        node.destroy_node()
        w_header.close()
        w_clock.close()
    with bag.BagReader(tmp_path / "header.mcap") as r:
        msgs = list(r.messages())
        assert r.rosbag2_metadata()["message_count"] == n
        assert r.topics[topic].offered_qos_profiles == "[]"    # not an OBM topic: nothing assumed
    assert len(msgs) == n
    assert [m.log_time_ns for m in msgs] == [k * PERIOD for k in range(n)]   # header stamps
    np.testing.assert_allclose([cv.parse_joint_states(m.message).q1 for m in msgs],
                               [0.001 * k for k in range(n)])
    assert [m.sequence for m in msgs] == list(range(1, n + 1))
    # canonicalized on receipt: identical to a local canonical serialization of what was sent
    assert [m.data for m in msgs] == [
        cv.serialize(cv.make_joint_states(k * PERIOD, 0.0, 0.001 * k, -0.001 * k)) for k in range(n)]
    with bag.BagReader(tmp_path / "clock.mcap") as r:
        clock_msgs = list(r.messages(log_time_order=False))
    assert len(clock_msgs) == n + 3
    times = [m.log_time_ns for m in clock_msgs]
    assert times == sorted(times) and times[0] > 10**18    # node clock (system time, no sim time)
    assert all(m.publish_time_ns > 10**18 for m in clock_msgs)  # middleware source timestamps


def test_deferred_recorder_writes_on_drain_in_arrival_order(tmp_path):
    node = _FakeNode()
    w = bag.BagWriter(tmp_path / "deferred.mcap")
    rec = bag.BagRecorder(node, [topics.JOINT_STATES, topics.CLOCK], w, canonicalize=True, deferred=True)
    msgs = [(topics.CLOCK, cv.make_clock(k * PERIOD)) if k % 2 else
            (topics.JOINT_STATES, cv.make_joint_states(k * PERIOD, 0.1 * k, 0.2, 0.3)) for k in range(6)]
    for name, m in msgs:
        node.subs[name][1](serialize_message(m))
    assert rec.total == 0                            # nothing written before drain
    assert rec.drain() == 6 and rec.drain() == 0
    assert rec.counts == {topics.JOINT_STATES: 3, topics.CLOCK: 3}
    w.close()
    with bag.BagReader(tmp_path / "deferred.mcap") as r:
        got = list(r.messages(log_time_order=False))
    assert [g.log_time_ns for g in got] == [k * PERIOD for k in range(6)]
    assert [g.data for g in got] == [cv.serialize(m) for _, m in msgs]
    with pytest.raises(ValueError, match="deferred"):
        bag.BagRecorder(_FakeNode(), [topics.CLOCK], w, deferred=True, publish_time="source")


def test_the_recorders_tap_gets_what_the_bag_gets(tmp_path):
    """``tap`` (the live relay's feed) sees every message written, as written (canonical bytes, log
    time), in the bag's order; a tap that raises is counted in tap_errors and the bag is unaffected."""
    node = _FakeNode()
    w = bag.BagWriter(tmp_path / "tap.mcap")
    seen = []

    def tap(topic, data, log_ns):
        seen.append((topic, data, log_ns))
        if len(seen) == 2:
            raise RuntimeError("a relay that failed once")
    rec = bag.BagRecorder(node, [topics.JOINT_STATES, topics.CLOCK], w, canonicalize=True, deferred=True, tap=tap)
    msgs = [(topics.CLOCK, cv.make_clock(k * PERIOD)) if k % 2 else
            (topics.JOINT_STATES, cv.make_joint_states(k * PERIOD, 0.1 * k, 0.2, 0.3)) for k in range(4)]
    for name, m in msgs:
        node.subs[name][1](serialize_message(m))
    assert seen == [] and rec.drain() == 4
    assert rec.counts == {topics.JOINT_STATES: 2, topics.CLOCK: 2} and rec.errors == {topics.JOINT_STATES: 0, topics.CLOCK: 0}
    assert rec.tap_errors == {topics.CLOCK: 1}
    w.close()
    with bag.BagReader(tmp_path / "tap.mcap") as r:
        got = [(g.topic, g.data, g.log_time_ns) for g in r.messages(log_time_order=False)]
    assert seen == got and [d for _, d, _ in got] == [cv.serialize(m) for _, m in msgs]


@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_the_chunked_writers_message_path_writes_the_mcap_packages_bytes(compression):
    """:class:`bag.mcap_writer.ChunkedWriter` packs each Message record at once; the file must be
    byte for byte what ``mcap.writer.Writer`` (the package's own field-by-field path) writes for the
    same calls: three channels, times out of order (statistics and chunk ranges take min / max),
    empty and 3 kB payloads, a 4 kB chunk size so that chunks roll over, and an attachment between."""
    import io

    from mcap.writer import CompressionType, Writer

    from obm_msgs_py.bag.mcap_writer import ChunkedWriter
    rng = np.random.default_rng(7)
    calls = [(int(rng.integers(1, 4)), int(rng.integers(0, 10**12)), rng.bytes(int(rng.choice([0, 3, 40, 3000]))),
              int(rng.integers(0, 10**12)), int(rng.integers(0, 2**32))) for _ in range(400)]
    comp = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD}[compression]
    files = []
    for cls in (Writer, ChunkedWriter):
        out = io.BytesIO()
        w = cls(out, chunk_size=4096, compression=comp)
        w.start(profile="ros2", library="test")
        sid = w.register_schema(name="std_msgs/msg/String", encoding="ros2msg", data=b"string data")
        for c in range(3):
            assert w.register_channel(topic=f"/t{c}", message_encoding="cdr", schema_id=sid) == c + 1
        for i, (ch, log_ns, data, pub_ns, seq) in enumerate(calls):
            w.add_message(channel_id=ch, log_time=log_ns, data=data, publish_time=pub_ns, sequence=seq)
            if i == 200:
                w.add_attachment(create_time=1, log_time=2, name="a", media_type="text/plain", data=b"x")
        w.finish()
        files.append(out.getvalue())
    assert len(files[0]) > 100_000 and files[1] == files[0]
    summary = make_reader(io.BytesIO(files[1])).get_summary()
    assert summary.statistics.message_count == 400 and len(summary.chunk_indexes) > 50
    assert summary.statistics.message_start_time == min(c[1] for c in calls)
    assert summary.statistics.message_end_time == max(c[1] for c in calls)


def test_a_polled_recorder_takes_every_message_in_the_order_received(tmp_path, ros_context):
    """``polled``: the recorder's node is never spun; :meth:`drain` takes what its subscriptions hold
    and writes it in the order the middleware received it, across topics: three topics published in
    turn with stamps that are not in publishing order, so neither the topic nor the log time could
    give the file's order; then a second batch, drained again. Without ``deferred`` it is refused."""
    base = f"/obm_polled_{os.getpid()}_{uuid.uuid4().hex[:8]}"
    names = [f"{base}/t{i}" for i in range(3)]
    pub_node = rclpy.create_node(f"obm_polled_pub_{uuid.uuid4().hex[:8]}", context=ros_context)
    reader = rclpy.create_node(f"obm_polled_reader_{uuid.uuid4().hex[:8]}", context=ros_context)
    w = bag.BagWriter(tmp_path / "polled.mcap")
    rec = None
    profile = qos.publisher_qos(topics.JOINT_STATES)
    stamps = [(7 * k) % 30 for k in range(30)]             # a permutation of 0..29 (7 is prime to 30)
    try:
        pubs = [pub_node.create_publisher(JointState, n, profile) for n in names]
        rec = bag.BagRecorder(reader, [(n, "sensor_msgs/msg/JointState") for n in names], w, canonicalize=True,
                              deferred=True, polled=True)
        deadline = time.monotonic() + 20
        while any(p.get_subscription_count() < 1 for p in pubs) and time.monotonic() < deadline:
            time.sleep(0.01)
        sent, drained = [], 0
        for batch in (stamps[:20], stamps[20:]):
            for k, s in enumerate(batch):
                i = (len(sent) + k) % 3
                pubs[i].publish(cv.make_joint_states(s * PERIOD, 0.0, 0.001 * s, 0.0))
            sent += [(names[(len(sent) + k) % 3], s * PERIOD) for k, s in enumerate(batch)]
            while drained < len(sent) and time.monotonic() < deadline:
                drained += rec.drain()
                time.sleep(0.005)
        assert drained == 30 and rec.drain() == 0, rec.counts
        assert rec.counts == {n: 10 for n in names} and rec.errors == {n: 0 for n in names}
    finally:
        if rec is not None:
            rec.stop()
        pub_node.destroy_node()
        reader.destroy_node()
        w.close()
    with bag.BagReader(tmp_path / "polled.mcap") as r:
        got = [(m.topic, m.log_time_ns) for m in r.messages(log_time_order=False)]
    assert got == sent
    with bag.BagWriter(tmp_path / "x.mcap") as w2, pytest.raises(ValueError, match="deferred"):
        bag.BagRecorder(_FakeNode(), [topics.CLOCK], w2, polled=True)


class _FakeHandle:
    """A subscription handle whose ``take_message`` hands out queued (bytes, received time)."""

    def __init__(self):
        self.queue = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def take_message(self, cls, raw):
        assert raw is True
        if not self.queue:
            return None
        data, received = self.queue.pop(0)
        return data, {"received_timestamp": received}


class _PolledFakeNode(_FakeNode):
    def create_subscription(self, cls, name, callback, profile, raw=False, callback_group=None):
        super().create_subscription(cls, name, callback, profile, raw, callback_group)
        sub = type("Sub", (), {"handle": _FakeHandle()})()
        self.subs[name] = (cls, callback, profile, sub)
        return sub


@pytest.mark.parametrize("free", [None, 900])
def test_a_polled_drain_records_what_the_callbacks_record(tmp_path, free):
    """The polled drain writes a batch at once (``BagWriter.write_many``); it must give what the
    deferred callbacks give message by message: the same file byte for byte, counts, receptions,
    errors, canonicalisation reports and tap feed. The messages include one with garbage in its
    padding (zeroed), one too short for a stamp (an error), a tap that raises once, and (``free``)
    a disk that fills in the middle of the drain."""
    msgs = []
    for k in range(12):
        raw = bytearray(serialize_message(cv.make_joint_states(k * PERIOD, 0.1 * k, 0.2, 0.3)))
        if k == 3:
            raw[17:20] = b"\xaa\xbb\xcc"
        msgs.append((topics.JOINT_STATES, bytes(raw)))
        msgs.append((topics.CLOCK, serialize_message(cv.make_clock(k * PERIOD + 5))))
        if k == 7:
            msgs.append((topics.CLOCK, b"\x00\x01\x00\x00\x01"))
    results = []
    for polled in (False, True):
        d = tmp_path / ("polled" if polled else "callbacks")
        d.mkdir()
        node = _PolledFakeNode() if polled else _FakeNode()
        w = bag.BagWriter(d / "b.mcap", chunk_size=500, compression="none")
        seen = []

        def tap(topic, data, log_ns, seen=seen):
            seen.append((topic, data, log_ns))
            if len(seen) == 5:
                raise RuntimeError("a relay that failed once")
        rec = bag.BagRecorder(node, [topics.JOINT_STATES, topics.CLOCK], w, canonicalize=True, deferred=True,
                              polled=polled, tap=tap)
        if free is not None:
            w.flush()
            w.limit_space(free)
        for i, (name, data) in enumerate(msgs):
            if polled:
                node.subs[name][3].handle.queue.append((data, i))
            else:
                node.subs[name][1](data)
        assert rec.drain() == len(msgs) and rec.drain() == 0
        w.close()
        results.append(((d / "b.mcap").read_bytes(), rec.counts, rec.received, rec.errors, rec.not_canonical,
                        rec.tap_errors, seen, w.refused_after_error))
    assert results[1] == results[0]
    file, counts, received, errors, not_canonical, tap_errors, seen, refused = results[0]
    assert received == {topics.JOINT_STATES: 12, topics.CLOCK: 13} and not_canonical == {topics.CLOCK: 1}
    assert tap_errors == {seen[4][0]: 1} and len(seen) == 24
    if free is None:
        assert counts == {topics.JOINT_STATES: 12, topics.CLOCK: 12} and errors == {topics.JOINT_STATES: 0, topics.CLOCK: 1}
    else:
        assert refused > 0 and sum(counts.values()) == 24 - refused and sum(errors.values()) == 1 + refused


def test_a_message_the_writer_raises_on_costs_only_itself(tmp_path):
    """A message whose write raises (not an I/O error: e.g. a field out of the MCAP record's range)
    in the middle of a polled drain is counted as an error; those before it are written once, those
    after it still written, nothing twice, in order."""
    node = _PolledFakeNode()
    w = bag.BagWriter(tmp_path / "b.mcap")
    rec = bag.BagRecorder(node, [topics.CLOCK], w, canonicalize=True, deferred=True, polled=True)
    add, calls = w._writer.add_message, []

    def add_message(channel_id, log_time, data, publish_time, sequence=0):
        calls.append(log_time)
        if log_time == 3 * PERIOD:
            raise struct.error("out of range")
        return add(channel_id, log_time, data, publish_time, sequence)
    w._writer.add_message = add_message
    for k in range(6):
        node.subs[topics.CLOCK][3].handle.queue.append((serialize_message(cv.make_clock(k * PERIOD)), k))
    assert rec.drain() == 6
    assert rec.counts == {topics.CLOCK: 5} and rec.errors == {topics.CLOCK: 1} and rec.received == {topics.CLOCK: 6}
    w.close()
    with bag.BagReader(tmp_path / "b.mcap") as r:
        assert [m.log_time_ns for m in r.messages(log_time_order=False)] == [k * PERIOD for k in (0, 1, 2, 4, 5)]
