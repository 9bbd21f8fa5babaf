"""obm_msgs_py.convert: converters round-trip through rclpy CDR serialization."""
import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, KeyValue
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String

from obm_msgs_py import convert as cv

STAMPS = [0, 1, 999_999_999, 1_000_000_000, 12_345_678_901, -1, -1_500_000_000,
          (2**31 - 1) * 10**9 + 999_999_999]


def rt(msg):
    """Serialize with rclpy and deserialize again (what crosses the wire / sits in a bag)."""
    return deserialize_message(serialize_message(msg), type(msg))


@pytest.mark.parametrize("t_ns", STAMPS)
def test_stamp_round_trip(t_ns):
    st = cv.ns_to_stamp(t_ns)
    assert 0 <= st.nanosec < 10**9
    assert cv.stamp_to_ns(st) == t_ns
    assert cv.stamp_to_ns(rt(cv.make_clock(t_ns)).clock) == t_ns


def test_stamp_specific_values_and_limits():
    st = cv.ns_to_stamp(-1)
    assert (st.sec, st.nanosec) == (-1, 999_999_999)
    st = cv.ns_to_stamp(1_700_000_000_123_456_789)
    assert (st.sec, st.nanosec) == (1_700_000_000, 123_456_789)
    with pytest.raises(ValueError):
        cv.ns_to_stamp(2**31 * 10**9)
    assert cv.s_to_ns(0.01) == 10_000_000
    assert cv.s_to_ns(20.0) == 20 * 10**9
    assert cv.ns_to_s(1_500_000_000) == 1.5
    with pytest.raises(ValueError):
        cv.s_to_ns(float("nan"))


def test_joint_states_round_trip():
    msg = rt(cv.make_joint_states(10_000_000, 0.125, -0.5, 1.25))
    assert list(msg.name) == ["qb", "q1", "q2"]
    assert list(msg.velocity) == [] and list(msg.effort) == []
    s = cv.parse_joint_states(msg)
    assert (s.t_ns, s.qb, s.q1, s.q2) == (10_000_000, 0.125, -0.5, 1.25)
    np.testing.assert_array_equal(s.q, [-0.5, 1.25])


def test_gyro_round_trip():
    msg = rt(cv.make_gyro(7, -0.75, sigma=0.1))
    assert msg.angular_velocity.z == -0.75
    assert msg.angular_velocity.x == 0.0 and msg.angular_velocity.y == 0.0
    assert msg.orientation_covariance[0] == -1.0
    assert msg.linear_acceleration_covariance[0] == -1.0
    assert msg.angular_velocity_covariance[8] == pytest.approx(0.01)
    g = cv.parse_gyro(msg)
    assert (g.t_ns, g.rate) == (7, -0.75)
    assert rt(cv.make_gyro(7, 1.0)).angular_velocity_covariance[8] == 0.0


def test_ground_truth_round_trip():
    msg = rt(cv.make_ground_truth(5, q=[0.1, 0.2], dq=[0.3, 0.4], qb=0.5, dqb=0.6, ddqb=0.7,
                                  tau=[1.5, -2.5]))
    assert list(msg.name) == ["q1", "q2", "qb"]
    assert list(msg.effort) == [1.5, -2.5, 0.7]
    gt = cv.parse_ground_truth(msg)
    assert gt.t_ns == 5 and (gt.qb, gt.dqb, gt.ddqb) == (0.5, 0.6, 0.7)
    np.testing.assert_array_equal(gt.q, [0.1, 0.2])
    np.testing.assert_array_equal(gt.dq, [0.3, 0.4])
    np.testing.assert_array_equal(gt.tau, [1.5, -2.5])
    with pytest.raises(ValueError):
        gt.q[0] = 1.0  # read-only arrays
    unknown = cv.parse_ground_truth(rt(cv.make_ground_truth(5, [0, 0], [0, 0], 0, 0, 0)))
    assert np.isnan(unknown.tau).all()


def test_command_round_trip_and_stamp_is_answered_sample():
    sample = rt(cv.make_joint_states(30_000_000, 0.0, 0.1, 0.2))
    cmd_msg = rt(cv.make_command(cv.stamp_to_ns(sample.header.stamp), np.array([0.25, -1.0])))
    assert list(cmd_msg.name) == ["q1", "q2"]
    assert list(cmd_msg.position) == [] and list(cmd_msg.velocity) == []
    cmd = cv.parse_command(cmd_msg)
    assert cmd.t_ns == cv.parse_joint_states(sample).t_ns == 30_000_000
    np.testing.assert_array_equal(cmd.tau, [0.25, -1.0])
    with pytest.raises(ValueError):
        cv.make_command(0, [1.0, 2.0, 3.0])


def test_base_estimate_round_trip():
    be = cv.parse_base_estimate(rt(cv.make_base_estimate(11, 0.05, -0.2)))
    assert (be.t_ns, be.qb, be.dqb) == (11, 0.05, -0.2)


def test_reference_round_trip_with_goals_and_derivatives():
    msg = rt(cv.make_reference(3, [0.1, 0.2], dr=[0.01, 0.02], ddr=[0.001, 0.002],
                               goals={"rx": 0.06, "ry": 0.13}))
    assert list(msg.name) == ["r1", "r2", "rx", "ry"]
    assert len(msg.position) == len(msg.velocity) == len(msg.effort) == 4   # JointState rule
    assert math.isnan(msg.velocity[2]) and math.isnan(msg.effort[3])
    ref = cv.parse_reference(msg)
    np.testing.assert_array_equal(ref.r, [0.1, 0.2])
    np.testing.assert_array_equal(ref.dr, [0.01, 0.02])
    np.testing.assert_array_equal(ref.ddr, [0.001, 0.002])
    assert ref.goals == {"rx": 0.06, "ry": 0.13}


def test_reference_without_derivatives_or_goals():
    ref = cv.parse_reference(rt(cv.make_reference(3, [0.5, 1.0])))
    assert ref.dr is None and ref.ddr is None and ref.goals == {}
    with pytest.raises(ValueError):
        cv.make_reference(0, [0, 0], goals={"r1": 1.0})


def test_controller_state_round_trip():
    msg = rt(cv.make_controller_state(13, 0.02, -0.03, [4.5, -6.0]))
    assert list(msg.name) == ["q1", "q2", "qb"]
    assert len(msg.position) == len(msg.velocity) == len(msg.effort) == 3
    assert math.isnan(msg.position[0]) and math.isnan(msg.effort[2])
    cs = cv.parse_controller_state(msg)
    assert (cs.t_ns, cs.qb, cs.dqb) == (13, 0.02, -0.03)
    np.testing.assert_array_equal(cs.tau_raw, [4.5, -6.0])
    with pytest.raises(cv.MessageLayoutError):
        cv.parse_controller_state(rt(cv.make_command(0, [1, 2])))


def test_diagnostics_round_trip():
    msg = rt(cv.make_diagnostics(42, "plant_node", "WARN", "2 deadline misses",
                                 {"misses": 2, "ratio": 0.25, "watchdog": False, "mode": "lockstep"},
                                 hardware_id="obm"))
    t, (st,) = cv.parse_diagnostics(msg)
    assert t == 42
    assert st.level == 1 and st.name == "plant_node" and st.message == "2 deadline misses"
    assert st.hardware_id == "obm"
    assert st.values == (("misses", "2"), ("ratio", "0.25"), ("watchdog", "false"),
                         ("mode", "lockstep"))
    assert st.as_dict["ratio"] == "0.25"
    arr = rt(cv.make_diagnostic_array(1, [
        cv.DiagnosticStatusData("a", 0, "ok"), cv.DiagnosticStatusData("b", "ERROR", "bad")]))
    assert [s.level for s in cv.parse_diagnostics(arr)[1]] == [0, 2]
    assert [s.level for s in arr.status] == [b"\x00", b"\x02"]
    for bad in ("LOUD", 7):
        with pytest.raises(ValueError):
            cv.make_diagnostics(0, "x", bad, "")


@pytest.mark.parametrize("maker,parser", [
    (lambda: cv.make_base_estimate(0, 1, 2), cv.parse_joint_states),
    (lambda: cv.make_joint_states(0, 1, 2, 3), cv.parse_command),
    (lambda: cv.make_joint_states(0, 1, 2, 3), cv.parse_ground_truth),
    (lambda: cv.make_command(0, [1, 2]), cv.parse_reference),
])
def test_wrong_layout_is_rejected_clearly(maker, parser):
    with pytest.raises(cv.MessageLayoutError):
        parser(rt(maker()))


def test_wrong_array_length_is_rejected():
    msg = cv.make_joint_states(0, 1, 2, 3)
    msg.position = [1.0, 2.0]
    with pytest.raises(cv.MessageLayoutError, match="expected 3"):
        cv.parse_joint_states(rt(msg))


def test_deterministic_bytes():
    a = serialize_message(cv.make_ground_truth(9, [1, 2], [3, 4], 5, 6, 7, [8, 9]))
    b = serialize_message(cv.make_ground_truth(9, [1, 2], [3, 4], 5, 6, 7, [8, 9]))
    assert a == b


@pytest.mark.parametrize("msg", [
    cv.make_joint_states(123_456_789_012, 0, 0, 0),
    cv.make_gyro(-1_500_000_000, 0.1),
    cv.make_diagnostics(5_000_000_001, "n", 0, "m"),
    cv.make_clock(2**31 * 10**9 - 1),
    cv.make_reference(77, [0, 0], goals={"rg1": 0.5}),
])
def test_cdr_stamp_peek_matches_header(msg):
    assert cv.has_leading_stamp(type(msg))
    assert cv.cdr_stamp_ns(serialize_message(msg)) == cv.message_stamp_ns(msg)


def test_has_leading_stamp_false_and_short_buffer():
    assert not cv.has_leading_stamp(String)
    assert not cv.has_leading_stamp(KeyValue)
    assert cv.has_leading_stamp(JointState) and cv.has_leading_stamp(Imu)
    assert cv.has_leading_stamp(DiagnosticArray) and cv.has_leading_stamp(Clock)
    with pytest.raises(cv.MessageLayoutError):
        cv.cdr_stamp_ns(b"\x00\x01\x00\x00\x01")
    with pytest.raises(cv.MessageLayoutError):
        cv.cdr_stamp_ns(b"\x07" * 12)
    big_endian = b"\x00\x00\x00\x00" + (3).to_bytes(4, "big") + (5).to_bytes(4, "big")
    assert cv.cdr_stamp_ns(big_endian) == 3 * 10**9 + 5
    assert isinstance(cv.ns_to_stamp(0), Time)


CANON_SAMPLES = [
    cv.make_clock(5),
    cv.make_joint_states(5, 1, 2, 3),
    cv.make_gyro(5, 0.3, sigma=0.1),
    cv.make_ground_truth(5, [1, 2], [3, 4], 5, 6, 7, [8, 9]),
    cv.make_ground_truth(5, [1, 2], [3, 4], 5, 6, 7),
    cv.make_command(5, [1, 2]),
    cv.make_base_estimate(5, 1, 2),
    cv.make_controller_state(5, 0.1, 0.2, [3, 4]),
    cv.make_reference(5, [1, 2], [0, 0], [0, 0], {"rx": 1.0, "ry": 2.0}),
    cv.make_reference(5, [1, 2]),
    cv.make_diagnostics(5, "a", "OK", "m", {"k": 1, "long_key_name": "v" * 13}),
    cv.make_diagnostics(5, "", 0, ""),
    JointState(),
    String(data="abc"),
]


@pytest.mark.parametrize("msg", CANON_SAMPLES, ids=lambda m: type(m).__name__)
def test_canonical_serialization_only_zeroes_padding(msg):
    canon = cv.CdrCanonicalizer()
    raws = [serialize_message(msg) for _ in range(20)]
    outs = {canon.canonicalize(r, type(msg), strict=True) for r in raws}
    assert len(outs) == 1                       # stable whatever garbage the padding held
    (out,) = outs
    assert out == cv.serialize(msg)
    for raw in raws:
        assert len(raw) - 8 <= len(out) <= len(raw)      # at most the estimate's slack dropped
        assert all(o == r or o == 0 for o, r in zip(out, raw))   # only padding changed
    back = deserialize_message(out, type(msg))
    assert repr(back) == repr(msg)              # repr: NaN-safe field comparison


def test_canonical_drops_estimate_slack():
    # JointState with two empty float64 sequences: 84 bytes on the wire, rclpy returns 92
    raw = serialize_message(cv.make_joint_states(5, 1, 2, 3))
    out = cv.serialize(cv.make_joint_states(5, 1, 2, 3))
    assert len(raw) == 92 and len(out) == 84
    assert all(o == r or o == 0 for o, r in zip(out, raw))
    assert repr(deserialize_message(out, JointState)) == repr(deserialize_message(raw, JointState))


def test_canonicalizer_rejects_bad_bytes():
    canon = cv.CdrCanonicalizer()
    good = serialize_message(cv.make_joint_states(5, 1, 2, 3))
    bad = good[:30]                             # truncated inside the name sequence
    assert canon.canonicalize(bad, JointState) == bad     # lenient: unchanged
    with pytest.raises(cv.CdrLayoutError):
        canon.canonicalize(bad, JointState, strict=True)
    with pytest.raises(cv.CdrLayoutError):
        canon.canonicalize(b"\x00\x07\x00\x00" + good[4:], JointState, strict=True)


def test_canonicalizer_cache_is_keyed_on_the_layout_and_zeroes_garbage():
    """The cached plan (one struct read of the length fields, one of the padding) against hand-placed
    bytes: frame_id "a" has two padding bytes at 18–19, where "abc" of the same message size has its
    'c' and NUL; a plan reused across them would zero that data."""
    canon = cv.CdrCanonicalizer()
    a = cv.serialize(cv.make_command(5, [1, 2], frame_id="a"))
    b = cv.serialize(cv.make_command(5, [1, 2], frame_id="abc"))
    assert len(a) == len(b) and a[12:20] == b"\x02\x00\x00\x00a\x00\x00\x00" and b[16:20] == b"abc\x00"
    dirty = bytearray(a)
    dirty[18:20] = b"\xee\xee"                  # garbage in the string's padding
    for _ in range(2):                          # the walk, then the cached plan
        assert canon.canonicalize(bytes(dirty), JointState, strict=True) == a
        assert canon.canonicalize(a, JointState, strict=True) == a
    assert canon.canonicalize(b, JointState, strict=True) == b          # same size, other length field
    slack = bytes(dirty) + b"\x01\x02\x03\x04"  # serializer slack after the last field: dropped
    assert canon.canonicalize(slack, JointState, strict=True) == a
    assert canon.canonicalize(slack, JointState, strict=True) == a
