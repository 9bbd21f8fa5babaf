"""obm_msgs_py.wire against rclpy's own CDR (an independent serializer): the bytes the rig's nodes
publish equal ``convert.serialize(convert.make_*(...))`` for every hot-path message, and the fast
readers give the values ``convert.parse_*`` gives from rclpy-serialised messages, including the
malformed layouts the plant must count (wrong names, three torques)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from obm_msgs_py import convert as c
from obm_msgs_py import wire as w

STAMPS = (0, 10_000_000, 123_456_789_012, -5_000_000_001, 2**31 * 10**9 - 1)
TAGS = ("", "x", "obm-hmac:" + "ab" * 16)


@pytest.fixture(scope="module")
def canon():
    return c.CdrCanonicalizer()


def rclpy_bytes(msg, canon):
    return c.serialize(msg, canon)


@pytest.mark.parametrize("t", STAMPS)
def test_encoders_equal_rclpy_serialisation(t, canon):
    rng = np.random.default_rng(abs(t) % 1000)
    a, b, d = rng.normal(size=3)
    q, dq = rng.normal(size=2), rng.normal(size=2)
    assert w.clock_bytes(t) == rclpy_bytes(c.make_clock(t), canon)
    assert w.joint_states_bytes(t, a, b, d) == rclpy_bytes(c.make_joint_states(t, a, b, d), canon)
    for sigma in (None, 0.003):
        assert w.gyro_bytes(t, a, sigma=sigma) == rclpy_bytes(c.make_gyro(t, a, sigma=sigma), canon)
    for tau in (None, q * 0.1):
        assert w.ground_truth_bytes(t, q, dq, a, b, d, tau=tau) == \
            rclpy_bytes(c.make_ground_truth(t, q, dq, a, b, d, tau=tau), canon)
    for tag in TAGS:
        assert w.command_bytes(t, q, frame_id=tag) == rclpy_bytes(c.make_command(t, q, frame_id=tag), canon)
    for dr, ddr, goals in ((None, None, {}), (dq, q, {"g1": 0.3, "g2": -1.0}), (dq, None, {"g1": math.nan})):
        assert w.reference_bytes(t, q, dr, ddr, goals) == \
            rclpy_bytes(c.make_reference(t, q, dr, ddr, goals=goals), canon)
    assert w.controller_state_bytes(t, a, b, q) == rclpy_bytes(c.make_controller_state(t, a, b, q), canon)
    assert w.base_estimate_bytes(t, a, b) == rclpy_bytes(c.make_base_estimate(t, a, b), canon)


def test_encoders_reject_what_convert_rejects():
    with pytest.raises(ValueError):
        w.command_bytes(0, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        w.clock_bytes(2**31 * 10**9)          # sec beyond int32
    with pytest.raises(ValueError):
        w.reference_bytes(0, [0.0, 0.0], goals={"r1": 1.0})


@pytest.mark.parametrize("t", STAMPS)
def test_readers_equal_convert_parsers(t, canon):
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    js = c.make_joint_states(t, 0.1, -0.2, 0.3)
    be = c.make_base_estimate(t, 0.5, -0.25)
    for raw in (serialize_message(js), rclpy_bytes(js, canon)):      # with and without serializer slack
        got, ref = w.parse_joint_states(raw), c.parse_joint_states(js)
        assert (got.t_ns, got.qb, got.q1, got.q2) == (ref.t_ns, ref.qb, ref.q1, ref.q2)
    for raw in (serialize_message(be), rclpy_bytes(be, canon)):
        got, ref = w.parse_base_estimate(raw), c.parse_base_estimate(be)
        assert (got.t_ns, got.qb, got.dqb) == (ref.t_ns, ref.qb, ref.dqb)
    for tag in TAGS:
        cmd = c.make_command(t, [0.01, -0.02], frame_id=tag)
        for raw in (serialize_message(cmd), rclpy_bytes(cmd, canon)):
            assert w.parse_command(raw) == (t, tag, (0.01, -0.02), True)
        for names, effort in ((["joint1", "joint2"], [0.01, -0.02]), (["q1", "q2"], [0.1, 0.2, 0.3])):
            bad = JointState(name=names, effort=effort)
            bad.header = cmd.header
            stamp, frame, eff, ok = w.parse_command(rclpy_bytes(bad, canon))
            assert (stamp, frame, eff, ok) == (t, tag, tuple(effort), False)
            with pytest.raises(ValueError):
                c.parse_command(bad)             # convert rejects exactly these too
    for frame in ("base", "", "imu_link_x"):            # the frame's length moves the 8-aligned doubles
        imu = c.make_gyro(t, -0.0123, sigma=0.003, frame_id=frame)
        imu.angular_velocity.x, imu.angular_velocity.y = 7.0, 8.0      # neighbours of z, told apart
        for raw in (serialize_message(imu), rclpy_bytes(imu, canon)):
            got, ref = w.parse_gyro(raw), c.parse_gyro(imu)
            assert (got.t_ns, got.rate) == (ref.t_ns, ref.rate) == (t, -0.0123)
        with pytest.raises(ValueError):
            w.parse_gyro(rclpy_bytes(imu, canon)[:-9])                # cut inside the last covariance
    with pytest.raises(ValueError):
        w.parse_gyro(rclpy_bytes(c.make_joint_states(t, 0.1, 0.2, 0.3), canon))   # too short for an Imu
    with pytest.raises(ValueError):
        w.parse_joint_states(rclpy_bytes(c.make_joint_states(t, 0.1, 0.2, 0.3), canon)[:-3])
    with pytest.raises(ValueError):
        w.parse_joint_states(rclpy_bytes(c.make_command(t, [0.0, 0.0]), canon))   # names of a command


def test_a_message_object_is_read_too():
    """Direct calls of the nodes' callbacks (tests) pass message objects."""
    got = w.parse_joint_states(c.make_joint_states(5, 1.0, 2.0, 3.0))
    assert (got.t_ns, got.qb, got.q1, got.q2) == (5, 1.0, 2.0, 3.0)
    assert w.parse_command(c.make_command(7, [0.5, 0.25], frame_id="t")) == (7, "t", (0.5, 0.25), True)
    got = w.parse_gyro(c.make_gyro(9, 0.75))
    assert (got.t_ns, got.rate) == (9, 0.75)


# ---- every layout, not only the rig's shapes: the one-struct layouts against rclpy -----------------

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_text = st.text(alphabet="abcxyz_019é", max_size=9)
_values = st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=4)


@settings(max_examples=300, deadline=None)
@given(t=st.integers(-2**31 * 10**9, 2**31 * 10**9 - 1), frame=_text, names=st.lists(_text, max_size=5),
       position=_values, velocity=_values, effort=_values)
def test_any_joint_state_layout_is_rclpys_bytes_and_reads_back(t, frame, names, position, velocity, effort):
    """``joint_state_bytes`` for any frame id, names and sequence lengths (each moves the padding
    before the 8-aligned doubles) equals rclpy's canonical serialisation of the same JointState;
    ``decode_joint_state`` reads it back the same twice: once by the walk that learns its layout,
    once by the layout's one unpack."""
    from sensor_msgs.msg import JointState
    canon = c.CdrCanonicalizer()
    msg = JointState(name=names, position=position, velocity=velocity, effort=effort)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 10**9)
    msg.header.frame_id = frame
    data = w.joint_state_bytes(t, tuple(names), position, velocity, effort, frame)
    assert data == rclpy_bytes(msg, canon)
    first, second = w.decode_joint_state(data), w.decode_joint_state(data)
    for got in (first, second):
        assert got[:3] == (t, frame, tuple(names))
        for a, b in zip(got[3:], (position, velocity, effort)):
            assert np.array_equal(np.array(a, dtype=float), np.array(b, dtype=float), equal_nan=True)


def test_a_learnt_layout_is_not_taken_for_another_of_the_same_length(canon):
    """Two layouts with the same byte length and frame id length but other names, and a message
    with garbage in the names' padding: each read as the walk reads it, whichever was learnt last."""
    from sensor_msgs.msg import JointState
    a = w.joint_state_bytes(5, ("ab", "c"), (1.0, 2.0))
    b = w.joint_state_bytes(5, ("a", "bc"), (3.0, 4.0))
    assert len(a) == len(b)
    for data, names, pos in ((a, ("ab", "c"), (1.0, 2.0)), (b, ("a", "bc"), (3.0, 4.0))) * 3:
        assert w.decode_joint_state(data) == (5, "", names, pos, (), ())
    dirty = bytearray(a)
    dirty[31] = 0x7f                                  # the padding after "ab\0" (the names block)
    assert w.decode_joint_state(bytes(a))[2] == ("ab", "c")
    assert w.decode_joint_state(bytes(dirty)) == w._decode_walk(bytes(dirty)) == (5, "", ("ab", "c"), (1.0, 2.0), (), ())
    msg = JointState(name=["ab", "c"], position=[1.0, 2.0])
    msg.header.stamp.nanosec = 5
    assert rclpy_bytes(msg, canon) == a
