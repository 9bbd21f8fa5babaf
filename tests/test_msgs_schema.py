"""obm_msgs_py.schema: rosbag2-style ros2msg complete definitions, share-dir lookup, type hashes."""
import re
from pathlib import Path

import pytest
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message

from obm_msgs_py import convert as cv
from obm_msgs_py import schema, topics

SEP = "\n" + "=" * 80 + "\n"


def msg_text(pkg, name):
    return (schema.find_share_dir(pkg) / "msg" / f"{name}.msg").read_text()


def msg_headers(text):
    return re.findall(r"^MSG: (\S+)$", text, flags=re.M)


def test_clock_definition_exact():
    expected = (msg_text("rosgraph_msgs", "Clock") + SEP + "MSG: builtin_interfaces/Time\n"
                + msg_text("builtin_interfaces", "Time"))
    assert schema.message_definition("rosgraph_msgs/msg/Clock") == expected
    # 'pkg/Type' spelling resolves to the same text
    assert schema.message_definition("rosgraph_msgs/Clock") == expected


def test_joint_state_definition_exact():
    expected = (msg_text("sensor_msgs", "JointState")
                + SEP + "MSG: std_msgs/Header\n" + msg_text("std_msgs", "Header")
                + SEP + "MSG: builtin_interfaces/Time\n" + msg_text("builtin_interfaces", "Time"))
    assert schema.message_definition("sensor_msgs/msg/JointState") == expected


def test_diagnostic_array_depth_first_sorted_each_once():
    text = schema.message_definition("diagnostic_msgs/msg/DiagnosticArray")
    assert text.startswith(msg_text("diagnostic_msgs", "DiagnosticArray"))
    # std::set order at each level, depth first: DiagnosticStatus (then its KeyValue) before Header
    assert msg_headers(text) == ["diagnostic_msgs/DiagnosticStatus", "diagnostic_msgs/KeyValue",
                                 "std_msgs/Header", "builtin_interfaces/Time"]


def test_imu_each_nested_type_once():
    heads = msg_headers(schema.message_definition("sensor_msgs/msg/Imu"))
    assert sorted(heads) == sorted(set(heads))
    assert set(heads) == {"geometry_msgs/Quaternion", "geometry_msgs/Vector3", "std_msgs/Header",
                          "builtin_interfaces/Time"}


def test_dependency_regex_like_rosbag2():
    text = ("# comment Foo bar\nHeader header\nfloat64[9] cov # c\nstring<=5 s\n"
            "other_pkg/Thing[<=3] things\nThing[] t2\nbyte OK=0\n  Indented ind\n")
    assert schema.msg_dependencies(text, "my_pkg") == [
        "my_pkg/Header", "my_pkg/Indented", "my_pkg/Thing", "other_pkg/Thing"]


def test_custom_share_dir_and_recursion(tmp_path):
    for pkg, name, body in [
        ("fake_msgs", "Root", "# root\nfake_msgs/Mid a\nZed z\nfloat64 x\n"),
        ("fake_msgs", "Mid", "Leaf leaf\n"),
        ("fake_msgs", "Zed", "Leaf leaf2\nint8 v\n"),
        ("fake_msgs", "Leaf", "uint8 u\n"),
    ]:
        d = tmp_path / pkg / "msg"
        d.mkdir(parents=True, exist_ok=True)
        (d / f"{name}.msg").write_text(body)
    cache = schema.MessageDefinitionCache(share_dir=lambda pkg: tmp_path / pkg)
    text = cache.full_text("fake_msgs/msg/Root")
    assert text == ("# root\nfake_msgs/Mid a\nZed z\nfloat64 x\n"
                    # Root's deps sorted (Mid < Zed), depth first: Leaf right after Mid, once
                    + SEP + "MSG: fake_msgs/Mid\nLeaf leaf\n"
                    + SEP + "MSG: fake_msgs/Leaf\nuint8 u\n"
                    + SEP + "MSG: fake_msgs/Zed\nLeaf leaf2\nint8 v\n")
    with pytest.raises(LookupError):
        cache.full_text("fake_msgs/msg/Missing")
    assert cache.type_hash("fake_msgs/msg/Root") == ""


def test_share_dir_without_ament_prefix(monkeypatch):
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    d = schema.find_share_dir("sensor_msgs")
    assert (d / "msg" / "JointState.msg").is_file()
    with pytest.raises(LookupError):
        schema.find_share_dir("no_such_pkg_xyz")


def test_share_dir_from_ament_prefix(monkeypatch, tmp_path):
    (tmp_path / "share" / "prefixed_msgs" / "msg").mkdir(parents=True)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert schema.find_share_dir("prefixed_msgs") == tmp_path / "share" / "prefixed_msgs"


def test_type_hash():
    h = schema.type_hash("sensor_msgs/msg/JointState")
    assert re.fullmatch(r"RIHS01_[0-9a-f]{64}", h)
    assert h != schema.type_hash("sensor_msgs/msg/Imu")
    assert schema.type_hash("sensor_msgs/msg/NoSuch") == ""


SAMPLES = {
    topics.JOINT_STATES: cv.make_joint_states(10_000_000, 0.1, 0.2, 0.3),
    topics.GYRO: cv.make_gyro(10_000_000, 0.4, sigma=0.14),
    topics.GROUND_TRUTH: cv.make_ground_truth(10_000_000, [1, 2], [3, 4], 5, 6, 7, [8, 9]),
    topics.JOINT_COMMAND: cv.make_command(10_000_000, [0.5, -0.5]),
    topics.BASE_ESTIMATE: cv.make_base_estimate(10_000_000, 0.01, 0.02),
    topics.REFERENCE: cv.make_reference(10_000_000, [0.1, 0.2], [0, 0], [0, 0], {"rx": 0.1}),
    topics.CONTROLLER_STATE: cv.make_controller_state(10_000_000, 0.1, 0.2, [3.0, 4.0]),
    topics.DIAGNOSTICS: cv.make_diagnostics(10_000_000, "plant", "OK", "fine", {"k": 1}),
    topics.CLOCK: cv.make_clock(10_000_000),
}


@pytest.mark.parametrize("name", list(topics.TOPICS))
def test_schema_decodes_rclpy_cdr(name):
    """mcap_ros2 parses our schema text and decodes the bytes rclpy produced."""
    spec = topics.TOPICS[name]
    text = schema.message_definition(spec.type)
    dec = DecoderFactory().decoder_for("cdr", Schema(id=1, name=spec.type, encoding="ros2msg",
                                                     data=text.encode()))
    msg = SAMPLES[name]
    out = dec(serialize_message(msg))
    assert cv.message_stamp_ns(out) == 10_000_000
    parse = {
        topics.JOINT_STATES: cv.parse_joint_states, topics.GYRO: cv.parse_gyro,
        topics.GROUND_TRUTH: cv.parse_ground_truth, topics.JOINT_COMMAND: cv.parse_command,
        topics.BASE_ESTIMATE: cv.parse_base_estimate, topics.REFERENCE: cv.parse_reference,
        topics.CONTROLLER_STATE: cv.parse_controller_state,
        topics.DIAGNOSTICS: cv.parse_diagnostics, topics.CLOCK: cv.parse_clock,
    }[name]
    assert repr(parse(out)) == repr(parse(msg))   # same values from either object


def test_schema_text_differs_when_definition_differs():
    # a wrong schema must not silently decode: JointState bytes with the Clock schema
    text = schema.message_definition("rosgraph_msgs/msg/Clock")
    dec = DecoderFactory().decoder_for("cdr", Schema(id=1, name="rosgraph_msgs/msg/Clock",
                                                     encoding="ros2msg", data=text.encode()))
    out = dec(serialize_message(SAMPLES[topics.JOINT_STATES]))
    assert not hasattr(out, "position")
    share = Path(schema.find_share_dir("rosgraph_msgs"))
    assert (share / "msg" / "Clock.msg").read_text().strip().endswith("builtin_interfaces/Time clock")
