"""obm_msgs_py.topics and obm_msgs_py.qos: the topic table, QoS profiles, rosbag2 QoS YAML."""
import pytest
import yaml
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from obm_msgs_py import qos, topics


def test_table_names_types_and_classes():
    expected = {
        "/obm/joint_states": "sensor_msgs/msg/JointState",
        "/obm/gyro": "sensor_msgs/msg/Imu",
        "/obm/ground_truth": "sensor_msgs/msg/JointState",
        "/obm/joint_command": "sensor_msgs/msg/JointState",
        "/obm/base_estimate": "sensor_msgs/msg/JointState",
        "/obm/reference": "sensor_msgs/msg/JointState",
        "/obm/controller_state": "sensor_msgs/msg/JointState",
        "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
        "/clock": "rosgraph_msgs/msg/Clock",
    }
    assert {n: s.type for n, s in topics.TOPICS.items()} == expected
    assert topics.RECORDED_TOPICS == tuple(expected)
    for name, spec in topics.TOPICS.items():
        assert spec.name == name
        cls = spec.msg_class
        pkg, _, typ = spec.type.split("/")
        assert cls.__name__ == typ and cls.__module__.startswith(pkg + ".msg")
    # the constants are the table's keys
    assert {topics.JOINT_STATES, topics.GYRO, topics.GROUND_TRUTH, topics.JOINT_COMMAND,
            topics.BASE_ESTIMATE, topics.REFERENCE, topics.CONTROLLER_STATE, topics.DIAGNOSTICS,
            topics.CLOCK} == set(expected)


def test_table_is_read_only_and_lookup_errors():
    with pytest.raises(TypeError):
        topics.TOPICS["/x"] = topics.TOPICS["/clock"]  # type: ignore[index]
    import dataclasses
    with pytest.raises(dataclasses.FrozenInstanceError):
        topics.TOPICS["/clock"].name = "/y"
    with pytest.raises(KeyError, match="unknown OBM topic"):
        topics.topic("/obm/nope")
    assert topics.topic("/obm/gyro").type == "sensor_msgs/msg/Imu"


@pytest.mark.parametrize("given,expected", [
    ("sensor_msgs/JointState", "sensor_msgs/msg/JointState"),
    ("sensor_msgs/msg/JointState", "sensor_msgs/msg/JointState"),
    (" std_msgs/Header ", "std_msgs/msg/Header"),
])
def test_normalize_type(given, expected):
    assert topics.normalize_type(given) == expected


@pytest.mark.parametrize("bad", ["JointState", "a/b/c/d", "/x", "a//b", ""])
def test_normalize_type_rejects(bad):
    with pytest.raises(ValueError):
        topics.normalize_type(bad)


def test_message_class_unknown():
    with pytest.raises(LookupError):
        topics.message_class("sensor_msgs/msg/NoSuchType")


def test_layout_names_are_what_the_messages_carry():
    """The converters put each value in the slot its layout name says (distinct values per slot)."""
    from obm_msgs_py import convert as cv
    js = cv.make_joint_states(5, qb=0.1, q1=0.2, q2=0.3)
    assert dict(zip(js.name, js.position)) == {"qb": 0.1, "q1": 0.2, "q2": 0.3}
    assert tuple(js.name) == topics.JOINT_STATE_NAMES
    gt = cv.make_ground_truth(5, (0.2, 0.3), (2.0, 3.0), 0.1, 1.0, 0.5)
    assert dict(zip(gt.name, gt.position)) == {"q1": 0.2, "q2": 0.3, "qb": 0.1}
    assert tuple(gt.name) == topics.GROUND_TRUTH_NAMES
    cmd = cv.make_command(5, (0.01, 0.02))
    assert dict(zip(cmd.name, cmd.effort)) == {"q1": 0.01, "q2": 0.02} and tuple(cmd.name) == topics.COMMAND_NAMES
    be = cv.make_base_estimate(5, 0.1, 1.0)
    assert dict(zip(be.name, be.position)) == {"qb": 0.1} and tuple(be.name) == topics.BASE_ESTIMATE_NAMES


# ---- QoS ----------------------------------------------------------------------------------------

def test_sample_topics_reliable_keep_last():
    for name, spec in topics.TOPICS.items():
        p = qos.publisher_qos(name)
        assert isinstance(p, QoSProfile)
        assert p.history == HistoryPolicy.KEEP_LAST
        # the sample writers keep their history for a late recorder; the rest are volatile
        assert p.durability == (DurabilityPolicy.TRANSIENT_LOCAL if spec.qos == "sample"
                                else DurabilityPolicy.VOLATILE)
        if name == topics.CLOCK:
            assert p.reliability == ReliabilityPolicy.BEST_EFFORT and p.depth == 1
        else:
            assert p.reliability == ReliabilityPolicy.RELIABLE
            assert p.depth >= 10
    assert qos.publisher_qos(topics.JOINT_STATES).depth == qos.SAMPLE_DEPTH


def test_subscriptions_and_recorder_match_publishers():
    for name in topics.TOPICS:
        pub, sub, rec = qos.publisher_qos(name), qos.subscription_qos(name), qos.recorder_qos(name)
        for p in (sub, rec):
            # a RELIABLE subscription would not match a BEST_EFFORT publisher, nor a TRANSIENT_LOCAL
            # one a VOLATILE publisher
            assert not (p.reliability == ReliabilityPolicy.RELIABLE
                        and pub.reliability == ReliabilityPolicy.BEST_EFFORT)
            assert not (p.durability == DurabilityPolicy.TRANSIENT_LOCAL
                        and pub.durability == DurabilityPolicy.VOLATILE)
        assert sub.durability == DurabilityPolicy.VOLATILE      # a loop reader never sees a writer's past
        assert rec.durability == pub.durability                 # the recorder gets what a writer holds
        assert rec.depth >= qos.RECORDER_DEPTH


def test_profiles_are_fresh_objects():
    a = qos.publisher_qos(topics.JOINT_STATES)
    a.depth = 3
    assert qos.publisher_qos(topics.JOINT_STATES).depth == qos.SAMPLE_DEPTH
    with pytest.raises(ValueError):
        qos.qos_for_class("nonsense")
    with pytest.raises(KeyError):
        qos.publisher_qos("/not/ours")


GOLDEN_SAMPLE_YAML = """\
- history: keep_last
  depth: 1000
  reliability: reliable
  durability: transient_local
  deadline:
    sec: 0
    nsec: 0
  lifespan:
    sec: 0
    nsec: 0
  liveliness: system_default
  liveliness_lease_duration:
    sec: 0
    nsec: 0
  avoid_ros_namespace_conventions: false"""


def test_qos_yaml_exact_rosbag2_layout():
    assert qos.qos_profiles_to_yaml(qos.publisher_qos(topics.JOINT_STATES)) == GOLDEN_SAMPLE_YAML
    assert qos.qos_profiles_to_yaml([]) == "[]"
    two = qos.qos_profiles_to_yaml([qos.publisher_qos(topics.CLOCK), qos.publisher_qos(topics.GYRO)])
    data = yaml.safe_load(two)
    assert [d["reliability"] for d in data] == ["best_effort", "reliable"]
    assert list(data[0]) == ["history", "depth", "reliability", "durability", "deadline", "lifespan",
                             "liveliness", "liveliness_lease_duration",
                             "avoid_ros_namespace_conventions"]


def test_qos_yaml_round_trip_non_default_values():
    p = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.BEST_EFFORT,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL,
                   deadline=Duration(seconds=1, nanoseconds=250),
                   lifespan=Duration(nanoseconds=3_000_000_007),
                   liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
                   liveliness_lease_duration=Duration(seconds=2),
                   avoid_ros_namespace_conventions=True)
    text = qos.qos_profiles_to_yaml(p)
    d = yaml.safe_load(text)[0]
    assert d["history"] == "keep_all" and d["durability"] == "transient_local"
    assert d["liveliness"] == "manual_by_topic"
    assert d["deadline"] == {"sec": 1, "nsec": 250}
    assert d["lifespan"] == {"sec": 3, "nsec": 7}
    assert d["avoid_ros_namespace_conventions"] is True
    (back,) = qos.qos_profiles_from_yaml(text)
    assert back == p


def test_qos_from_yaml_legacy_and_infinite():
    # version <= 8 stored enum integers; Foxy Fast DDS stored 'infinite' as {0x7FFFFFFF, 0xFFFFFFFF}
    legacy = [{"history": 1, "depth": 5, "reliability": 1, "durability": 2,
               "deadline": {"sec": 2147483647, "nsec": 4294967295},
               "lifespan": {"sec": 9223372036, "nsec": 854775807},
               "liveliness": 1, "liveliness_lease_duration": {"sec": 0, "nsec": 0},
               "avoid_ros_namespace_conventions": False}]
    (p,) = qos.qos_profiles_from_yaml(yaml.safe_dump(legacy))
    assert p.history == HistoryPolicy.KEEP_LAST and p.depth == 5
    assert p.reliability == ReliabilityPolicy.RELIABLE
    assert p.deadline.nanoseconds == 2**63 - 1
    assert p.lifespan.nanoseconds == 2**63 - 1
    assert qos.qos_profiles_from_yaml("") == []
    with pytest.raises(ValueError):
        qos.qos_profiles_from_yaml("a: 1")


@pytest.mark.parametrize("value", [
    "", "plain", "true", "no", "123", "1.5", "~", "null", "a: b", "- x", "#c", "x #y", "[1]",
    "{a}", "multi\nline", 'quo"te', "back\\slash", "tab\there", " lead", "trail ", "é ü ∞",
    "key:", "*ref", "&anchor", "!tag", "%x", "@x", "`x", "'single'", "RIHS01_abc",
])
def test_yaml_emitter_round_trips_strings(value):
    doc = {"k": value, "seq": [value, {"inner": value}], "empty_list": [], "empty_map": {},
           "none": None, "n": 7, "f": 0.25, "b": False}
    text = qos.dump_rosbag2_yaml(doc)
    back = yaml.safe_load(text)
    assert back == {**doc, "empty_map": None}   # yaml-cpp writes an empty map node as ~
    assert not text.endswith("\n")


def test_yaml_emitter_layout_like_yaml_cpp():
    text = qos.dump_rosbag2_yaml({"a": [{"b": {"c": 1}, "d": ""}], "e": ["x"]})
    assert text == 'a:\n  - b:\n      c: 1\n    d: ""\ne:\n  - x'
