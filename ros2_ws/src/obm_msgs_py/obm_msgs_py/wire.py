"""Hot-path wire format: the per-sample messages as CDR bytes, written and read without rclpy
message objects.

The rig publishes and reads a handful of messages per sample; building an rclpy message object
(``JointState()``, its ``Header`` and ``Time``, the name and value lists), serialising it in
rclpy and, on the subscriber side, deserialising into a new object costs tens of µs per message
in Python. The functions here produce the bytes directly with :mod:`struct` (classic CDR, XCDR1,
little endian, the encapsulation rmw_fastrtps uses), exactly the canonical bytes
:func:`obm_msgs_py.convert.serialize` gives for the message the matching ``convert.make_*``
builds (padding zeroed, no slack: the bytes a subscriber receives), and read received bytes with
:func:`decode_joint_state`. ``Publisher.publish(bytes)`` and ``create_subscription(..., raw=True)``
carry them. Layouts as in :class:`~obm_msgs_py.convert.CdrCanonicalizer`: alignment relative to
the end of the 4-byte encapsulation header, strings = uint32 length (with the NUL) + bytes + NUL,
sequences = uint32 count + elements (an empty one is not aligned).
"""
from __future__ import annotations

import math
import struct
from typing import Mapping, Sequence

from .convert import NS_PER_S, BaseEstimate, GyroSample, JointSample, MessageLayoutError
from .topics import (
    BASE_ESTIMATE_NAMES,
    COMMAND_NAMES,
    CONTROLLER_STATE_NAMES,
    GROUND_TRUTH_NAMES,
    JOINT_STATE_NAMES,
    REFERENCE_JOINT_NAMES,
)

__all__ = ["clock_bytes", "joint_state_bytes", "joint_states_bytes", "gyro_bytes", "ground_truth_bytes",
           "command_bytes", "reference_bytes", "controller_state_bytes", "base_estimate_bytes",
           "decode_joint_state", "parse_joint_states", "parse_base_estimate", "parse_command", "parse_gyro"]

_LE = b"\x00\x01\x00\x00"            # CDR_LE encapsulation, options 0
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1
_u32 = struct.Struct("<I").pack
_double = struct.Struct("<d").pack
_stamp = struct.Struct("<iI").pack
_names_cache: dict[tuple[str, ...], bytes] = {}


def _sec_nanosec(t_ns: int) -> tuple[int, int]:
    """builtin_interfaces/Time of ``t_ns``; ValueError beyond int32 seconds."""
    sec, nanosec = divmod(int(t_ns), NS_PER_S)
    if not _INT32_MIN <= sec <= _INT32_MAX:
        raise ValueError(f"time {t_ns} ns does not fit a builtin_interfaces/Time")
    return sec, nanosec


def _stamp_bytes(t_ns: int) -> bytes:
    return _stamp(*_sec_nanosec(t_ns))


def _string(s: str) -> bytes:
    """A CDR string at a 4-aligned position, followed by padding to the next 4-aligned one."""
    b = s.encode()
    body = _u32(len(b) + 1) + b + b"\x00"
    return body + b"\x00" * ((-len(body)) % 4)


def _names(names: tuple[str, ...]) -> bytes:
    """sequence<string> at a 4-aligned position (its strings too: position independent)."""
    out = _names_cache.get(names)
    if out is None:
        out = _u32(len(names)) + b"".join(_string(n) for n in names)
        if len(_names_cache) < 256:
            _names_cache[names] = out
    return out


class _Layout:
    """One JointState layout (the frame id's byte length, the names, the three sequences' lengths)
    as one :class:`struct.Struct`: encapsulation, stamp, frame id (length, bytes, NUL and padding),
    the names' block, and each sequence's count (4-aligned) and doubles (8-aligned), the padding as
    ``x`` (zero) bytes. Packing it gives the bytes the field-by-field walk gives; reading it back
    is checked against the layout's constant parts."""

    def __init__(self, frame_len: int, names: tuple[str, ...], counts: tuple[int, int, int]):
        self.names, self.counts, self.frame_len = names, counts, frame_len
        self.names_block = _names(names)
        frame_room = frame_len + 1 + (-(frame_len + 1)) % 4
        fmt = f"<4siII{frame_room}s{len(self.names_block)}s"
        pos = 4 + 8 + 4 + frame_room + len(self.names_block)      # the block ends 4-aligned
        for n in counts:
            fmt += "I"
            pos += 4
            if n:
                pad = (-(pos - 4)) % 8
                fmt += f"{pad}x{n}d"
                pos += pad + 8 * n
        self.struct = struct.Struct(fmt)

    def pack(self, sec: int, nanosec: int, frame: bytes, position, velocity, effort) -> bytes:
        n1, n2, n3 = self.counts
        return self.struct.pack(_LE, sec, nanosec, self.frame_len + 1, frame, self.names_block,
                                n1, *position, n2, *velocity, n3, *effort)

    def read(self, data):
        """(stamp [ns], frame_id, names, position, velocity, effort) of little-endian bytes in this
        layout, or None when the bytes' constant parts are not this layout's."""
        v = self.struct.unpack_from(data)
        n1, n2, n3 = self.counts
        i1 = 6 + 1
        i2 = i1 + n1 + 1
        i3 = i2 + n2 + 1
        if v[0] != _LE or v[3] != self.frame_len + 1 or v[5] != self.names_block \
                or v[6] != n1 or v[i2 - 1] != n2 or v[i3 - 1] != n3:
            return None
        try:
            frame = v[4][:self.frame_len].decode()
        except UnicodeDecodeError:
            return None                             # the walk says what is wrong
        return (v[1] * NS_PER_S + v[2], frame, self.names, v[i1:i1 + n1], v[i2:i2 + n2], v[i3:i3 + n3])


_layouts: dict[tuple, _Layout] = {}          # builders: (frame id length, names, counts) -> layout
_read_layouts: dict[tuple, _Layout] = {}     # readers: (byte length, frame id length field) -> layout


def _layout(frame_len: int, names: tuple[str, ...], counts: tuple[int, int, int]) -> _Layout:
    key = (frame_len, names, counts)
    lay = _layouts.get(key)
    if lay is None:
        lay = _Layout(frame_len, names, counts)
        if len(_layouts) < 256:
            _layouts[key] = lay
    return lay


def joint_state_bytes(t_ns: int, names: tuple[str, ...], position: Sequence[float] = (),
                      velocity: Sequence[float] = (), effort: Sequence[float] = (), frame_id: str = "") -> bytes:
    """sensor_msgs/JointState as canonical CDR bytes (values must already be floats)."""
    sec, nanosec = _sec_nanosec(t_ns)
    frame = frame_id.encode()
    lay = _layout(len(frame), tuple(names), (len(position), len(velocity), len(effort)))
    return lay.pack(sec, nanosec, frame, position, velocity, effort)


def clock_bytes(t_ns: int) -> bytes:
    """rosgraph_msgs/Clock (as ``convert.make_clock``)."""
    return _LE + _stamp_bytes(t_ns)


def joint_states_bytes(t_ns: int, qb: float, q1: float, q2: float) -> bytes:
    """/obm/joint_states (as ``convert.make_joint_states``)."""
    return joint_state_bytes(t_ns, JOINT_STATE_NAMES, (float(qb), float(q1), float(q2)))


def _floats(values, n: int, what: str) -> list[float]:
    out = values.reshape(-1).tolist() if hasattr(values, "reshape") else [float(v) for v in values]
    if len(out) != n:
        raise ValueError(f"{what}: expected {n} values, got {len(out)}")
    return out


_IMU_TAIL = struct.Struct("<4d9d3d9d3d9d")


_gyro_parts: dict[tuple, tuple[bytes, bytes]] = {}     # (frame id, sigma) -> the bytes around the rate


def gyro_bytes(t_ns: int, rate: float, *, sigma: float | None = None, frame_id: str = "base") -> bytes:
    """sensor_msgs/Imu with angular_velocity.z = rate (as ``convert.make_gyro``)."""
    key = (frame_id, sigma)
    parts = _gyro_parts.get(key)
    if parts is None:                   # everything but the stamp and the rate is fixed per (frame, sigma)
        buf = bytearray(_LE)
        buf += _stamp_bytes(0)
        buf += _string(frame_id)
        buf += b"\x00" * ((-(len(buf) - 4)) % 8)
        cov = [0.0] * 9
        if sigma is not None:
            cov[8] = float(sigma) ** 2
        body = _IMU_TAIL.pack(0.0, 0.0, 0.0, 1.0, -1.0, *([0.0] * 8), 0.0, 0.0, 0.0, *cov,
                              0.0, 0.0, 0.0, -1.0, *([0.0] * 8))
        at = len(buf) - 12 + 8 * _IMU_RATE_Z          # the rate's offset after the stamp
        rest = bytes(buf[12:]) + body
        parts = (rest[:at], rest[at + 8:])
        if len(_gyro_parts) < 64:
            _gyro_parts[key] = parts
    return b"".join((_LE, _stamp_bytes(t_ns), parts[0], _double(float(rate)), parts[1]))


def ground_truth_bytes(t_ns: int, q, dq, qb: float, dqb: float, ddqb: float, tau=None) -> bytes:
    """/obm/ground_truth (as ``convert.make_ground_truth``)."""
    q_, dq_ = _floats(q, 2, "q"), _floats(dq, 2, "dq")
    tau_ = [math.nan, math.nan] if tau is None else _floats(tau, 2, "tau")
    return joint_state_bytes(t_ns, GROUND_TRUTH_NAMES, (q_[0], q_[1], float(qb)), (dq_[0], dq_[1], float(dqb)),
                             (tau_[0], tau_[1], float(ddqb)))


def command_bytes(t_ns: int, tau, *, frame_id: str = "") -> bytes:
    """/obm/joint_command (as ``convert.make_command``)."""
    return joint_state_bytes(t_ns, COMMAND_NAMES, (), (), _floats(tau, 2, "tau"), frame_id)


def reference_bytes(t_ns: int, r, dr=None, ddr=None, goals: Mapping[str, float] | None = None) -> bytes:
    """/obm/reference (as ``convert.make_reference``)."""
    goals = dict(goals or {})
    for g in goals:
        if g in REFERENCE_JOINT_NAMES:
            raise ValueError(f"goal name {g!r} clashes with the joint reference names")
    tail = [math.nan] * len(goals)
    names = REFERENCE_JOINT_NAMES + tuple(goals)
    pos = _floats(r, 2, "r") + [float(v) for v in goals.values()]
    vel = _floats(dr, 2, "dr") + tail if dr is not None else ()
    eff = _floats(ddr, 2, "ddr") + tail if ddr is not None else ()
    return joint_state_bytes(t_ns, names, pos, vel, eff)


def controller_state_bytes(t_ns: int, qb: float, dqb: float, tau_raw) -> bytes:
    """/obm/controller_state (as ``convert.make_controller_state``)."""
    tau_ = _floats(tau_raw, 2, "tau_raw")
    return joint_state_bytes(t_ns, CONTROLLER_STATE_NAMES, (math.nan, math.nan, float(qb)),
                             (math.nan, math.nan, float(dqb)), (tau_[0], tau_[1], math.nan))


def base_estimate_bytes(t_ns: int, qb: float, dqb: float) -> bytes:
    """/obm/base_estimate (as ``convert.make_base_estimate``)."""
    return joint_state_bytes(t_ns, BASE_ESTIMATE_NAMES, (float(qb),), (float(dqb),))


# ---- reading -------------------------------------------------------------------------------

def _as_bytes(data, what: str):
    """Received bytes as they are; a message object (a direct call, e.g. in a test) serialised."""
    if isinstance(data, (bytes, bytearray, memoryview)):
        return data
    from rclpy.serialization import serialize_message
    try:
        return serialize_message(data)
    except (TypeError, AttributeError) as exc:
        raise MessageLayoutError(f"not a {what}: {exc}") from None


_FRAME_AT = 16                             # header.frame_id's bytes: after the encapsulation, the stamp, its length


def _header(data) -> tuple[str, int, int]:
    """(struct byte order, header.stamp [ns], header.frame_id's length with its NUL) of CDR bytes that
    begin with a std_msgs/Header. Raises MessageLayoutError on an unknown encapsulation (struct.error
    or IndexError on bytes too short: the callers turn them into MessageLayoutError)."""
    if data[0] != 0 or data[1] not in (0, 1):
        raise MessageLayoutError(f"unknown CDR encapsulation {bytes(data[:4]).hex()}")
    o = "<" if data[1] == 1 else ">"
    sec, nanosec, n = struct.unpack_from(o + "iII", data, 4)
    return o, sec * NS_PER_S + nanosec, n


_IMU_DOUBLES = 4 + 9 + 3 + 9 + 3 + 9       # orientation, its covariance, angular velocity, ..., the last covariance
_IMU_RATE_Z = 4 + 9 + 2                    # index of angular_velocity.z among them


def parse_gyro(data: bytes) -> GyroSample:
    """/obm/gyro bytes (sensor_msgs/Imu) -> GyroSample with angular_velocity.z (as
    ``convert.parse_gyro``). Raises :class:`~obm_msgs_py.convert.MessageLayoutError` on bytes that
    do not hold an Imu."""
    data = _as_bytes(data, "Imu")
    try:
        o, t_ns, n = _header(data)
        pos = _FRAME_AT + n                           # after header.frame_id (its length counts the NUL)
        pos += (-(pos - 4)) % 8                       # the doubles are 8-aligned
        if len(data) < pos + 8 * _IMU_DOUBLES:
            raise MessageLayoutError(f"not an Imu: {len(data)} bytes, its layout needs {pos + 8 * _IMU_DOUBLES}")
        (rate,) = struct.unpack_from(o + "d", data, pos + 8 * _IMU_RATE_Z)
    except (struct.error, IndexError) as exc:
        raise MessageLayoutError(f"not an Imu: {exc}") from None
    return GyroSample(t_ns, rate)


def decode_joint_state(data: bytes) -> tuple[int, str, tuple[str, ...], tuple, tuple, tuple]:
    """CDR bytes of a sensor_msgs/JointState -> (stamp [ns], frame_id, names, position, velocity,
    effort). Raises :class:`~obm_msgs_py.convert.MessageLayoutError` on bytes that do not hold one.
    A JointState message object (a direct call, e.g. in a test) is serialised first."""
    data = _as_bytes(data, "JointState")
    if len(data) >= 16 and data[1] == 1:              # little endian (every message of this rig)
        lay = _read_layouts.get((len(data), bytes(data[12:16])))
        if lay is not None:
            got = lay.read(data)
            if got is not None:
                return got
    out = _decode_walk(data)
    t_ns, frame, names, p, v, e = out
    if data[1] == 1 and len(_read_layouts) < 256:      # the next message of this layout: one unpack
        lay = _Layout(len(frame.encode()), names, (len(p), len(v), len(e)))
        if lay.struct.size <= len(data) and _same(lay.read(data), out):
            _read_layouts[(len(data), bytes(data[12:16]))] = lay
    return out


def _same(a, b) -> bool:
    """Two decoded JointStates equal, NaN equal to NaN."""
    return a is not None and a[:3] == b[:3] and all(
        len(x) == len(y) and all(u == v or (u != u and v != v) for u, v in zip(x, y)) for x, y in zip(a[3:], b[3:]))


def _decode_walk(data) -> tuple[int, str, tuple[str, ...], tuple, tuple, tuple]:
    """:func:`decode_joint_state` field by field (any byte order, any layout)."""
    try:
        o, t_ns, n = _header(data)
        pos = _FRAME_AT
        frame = bytes(data[pos:pos + n - 1]).decode()
        pos += n
        pos += (-(pos - 4)) % 4
        (count,) = struct.unpack_from(o + "I", data, pos)
        pos += 4
        names = []
        for _ in range(count):
            pos += (-(pos - 4)) % 4
            (n,) = struct.unpack_from(o + "I", data, pos)
            pos += 4
            names.append(bytes(data[pos:pos + n - 1]).decode())
            pos += n
        seqs = []
        for _ in range(3):
            pos += (-(pos - 4)) % 4
            (n,) = struct.unpack_from(o + "I", data, pos)
            pos += 4
            if n:
                pos += (-(pos - 4)) % 8
                seqs.append(struct.unpack_from(f"{o}{n}d", data, pos))
                pos += 8 * n
            else:
                seqs.append(())
    except (struct.error, IndexError, UnicodeDecodeError) as exc:
        raise MessageLayoutError(f"not a JointState: {exc}") from None
    return t_ns, frame, tuple(names), seqs[0], seqs[1], seqs[2]


def _check(names, expected, what):
    if names != tuple(expected):
        raise MessageLayoutError(f"{what}: joint names {list(names)}, expected {list(expected)}")


def _n(values, n, what):
    if len(values) != n:
        raise MessageLayoutError(f"{what}: expected {n} values, got {len(values)}")
    return values


def parse_joint_states(data: bytes) -> JointSample:
    """/obm/joint_states bytes -> JointSample (as ``convert.parse_joint_states``)."""
    t_ns, _, names, p, _, _ = decode_joint_state(data)
    _check(names, JOINT_STATE_NAMES, "joint_states")
    p = _n(p, 3, "joint_states.position")
    return JointSample(t_ns, p[0], p[1], p[2])


def parse_base_estimate(data: bytes) -> BaseEstimate:
    """/obm/base_estimate bytes -> BaseEstimate (as ``convert.parse_base_estimate``)."""
    t_ns, _, names, p, v, _ = decode_joint_state(data)
    _check(names, BASE_ESTIMATE_NAMES, "base_estimate")
    return BaseEstimate(t_ns, _n(p, 1, "base_estimate.position")[0], _n(v, 1, "base_estimate.velocity")[0])


def parse_command(data: bytes) -> tuple[int, str, tuple, bool]:
    """/obm/joint_command bytes -> (stamp [ns], frame_id, effort as sent, well_formed): well formed
    when the names are the command's and there are two torques (``convert.parse_command`` accepts
    exactly those)."""
    t_ns, frame, names, _, _, effort = decode_joint_state(data)
    return t_ns, frame, effort, names == COMMAND_NAMES and len(effort) == 2
