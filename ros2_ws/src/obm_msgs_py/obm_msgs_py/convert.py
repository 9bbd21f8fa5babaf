"""Message <-> plain Python/NumPy converters for every OBM topic (layouts in :mod:`.topics`).

* ``make_*`` build a ROS message from numbers; times are int64 nanoseconds passed in by the caller
  (nothing here reads a clock), so the same inputs always give the same bytes.
* :func:`serialize` is ``rclpy.serialization.serialize_message`` with the CDR alignment padding
  zeroed (:class:`CdrCanonicalizer`): Fast DDS's serializer leaves padding bytes uninitialised, so
  the same message otherwise serializes to different bytes from run to run.
* ``parse_*`` turn a message into a small frozen dataclass with read-only NumPy arrays.  They are
  duck-typed: they accept rclpy message objects and the dynamic objects decoded by
  ``mcap_ros2`` from a bag alike.  A message whose layout does not match raises
  :class:`MessageLayoutError` (a ``ValueError``) with a clear message; nodes catch it and count.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from importlib import import_module
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from .topics import (
    BASE_ESTIMATE_NAMES,
    COMMAND_NAMES,
    CONTROLLER_STATE_NAMES,
    GROUND_TRUTH_NAMES,
    JOINT_STATE_NAMES,
    REFERENCE_JOINT_NAMES,
)

__all__ = [
    "MessageLayoutError", "NS_PER_S", "ns_to_stamp", "stamp_to_ns", "s_to_ns", "ns_to_s",
    "JointSample", "GyroSample", "GroundTruth", "Command", "BaseEstimate", "Reference",
    "DiagnosticStatusData", "LEVELS",
    "make_joint_states", "parse_joint_states", "make_gyro", "parse_gyro",
    "make_ground_truth", "parse_ground_truth", "make_command", "parse_command",
    "make_base_estimate", "parse_base_estimate", "make_reference", "parse_reference",
    "ControllerState", "make_controller_state", "parse_controller_state",
    "make_diagnostics", "make_diagnostic_array", "parse_diagnostics", "make_clock", "parse_clock",
    "message_stamp_ns", "cdr_stamp_ns", "has_leading_stamp",
    "CdrCanonicalizer", "CdrLayoutError", "serialize",
]

NS_PER_S = 1_000_000_000
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1


class MessageLayoutError(ValueError):
    """A message does not have the layout documented in :mod:`obm_msgs_py.topics`."""


# ---- time ------------------------------------------------------------------------------------

def ns_to_stamp(t_ns: int) -> Time:
    """int64 ns -> builtin_interfaces/Time (sec may be negative, 0 <= nanosec < 1e9)."""
    t_ns = int(t_ns)
    sec, nanosec = divmod(t_ns, NS_PER_S)
    if not _INT32_MIN <= sec <= _INT32_MAX:
        raise ValueError(f"time {t_ns} ns does not fit a builtin_interfaces/Time")
    return Time(sec=sec, nanosec=nanosec)


def stamp_to_ns(stamp: Any) -> int:
    """builtin_interfaces/Time (or anything with .sec/.nanosec) -> int64 ns."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def s_to_ns(t_s: float) -> int:
    """Seconds (float) -> int ns, rounded to the nearest nanosecond."""
    if not math.isfinite(t_s):
        raise ValueError(f"non-finite time {t_s!r}")
    return int(round(float(t_s) * NS_PER_S))


def ns_to_s(t_ns: int) -> float:
    return int(t_ns) / NS_PER_S


def message_stamp_ns(msg: Any) -> int:
    """Stamp of a message with a header (or of a Clock) in ns."""
    if hasattr(msg, "header"):
        return stamp_to_ns(msg.header.stamp)
    if hasattr(msg, "clock"):
        return stamp_to_ns(msg.clock)
    raise MessageLayoutError(f"{type(msg).__name__} has no header stamp")


def has_leading_stamp(msg_class: type) -> bool:
    """True when the first field is std_msgs/Header or builtin_interfaces/Time (see cdr_stamp_ns)."""
    fields = msg_class.get_fields_and_field_types()
    if not fields:
        return False
    first = next(iter(fields.values()))
    return first in ("std_msgs/Header", "builtin_interfaces/Time")


def cdr_stamp_ns(data: bytes | bytearray | memoryview) -> int:
    """Read the leading stamp of a serialized (CDR) message without deserializing it.

    Valid for types where :func:`has_leading_stamp` is true: after the 4-byte encapsulation header
    come int32 sec, uint32 nanosec, in the byte order the encapsulation names.
    """
    buf = bytes(data[:12])
    if len(buf) < 12:
        raise MessageLayoutError("serialized message too short to hold a stamp")
    kind = buf[1]
    if buf[0] != 0 or kind not in (0, 1, 2, 3):
        raise MessageLayoutError(f"unknown CDR encapsulation {buf[:4].hex()}")
    order = "<" if kind & 1 else ">"
    sec, nanosec = struct.unpack_from(order + "iI", buf, 4)
    return sec * NS_PER_S + nanosec


# ---- helpers ---------------------------------------------------------------------------------

def _ro(values: Iterable[float], n: int | None = None, what: str = "") -> np.ndarray:
    a = np.array(values, dtype=np.float64).reshape(-1)
    if n is not None and a.size != n:
        raise MessageLayoutError(f"{what}: expected {n} values, got {a.size}")
    a.flags.writeable = False
    return a


def _floats(values: Any, n: int, what: str) -> list[float]:
    a = np.asarray(values, dtype=np.float64).reshape(-1)
    if a.size != n:
        raise ValueError(f"{what}: expected {n} values, got {a.size}")
    return [float(v) for v in a]


def _header(msg: Any, t_ns: int, frame_id: str) -> None:
    msg.header.stamp = ns_to_stamp(t_ns)
    msg.header.frame_id = frame_id


def _names(msg: Any) -> tuple[str, ...]:
    return tuple(str(n) for n in msg.name)


def _check_names(msg: Any, expected: Sequence[str], what: str) -> None:
    got = _names(msg)
    if got != tuple(expected):
        raise MessageLayoutError(f"{what}: joint names {list(got)}, expected {list(expected)}")


def _array(msg: Any, fieldname: str, n: int, what: str, *, allow_empty: bool = False) -> np.ndarray | None:
    values = getattr(msg, fieldname)
    if allow_empty and len(values) == 0:
        return None
    return _ro(values, n, f"{what}.{fieldname}")


# ---- dataclasses -----------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class JointSample:
    """/obm/joint_states: encoder angles at t_ns."""

    t_ns: int
    qb: float
    q1: float
    q2: float

    @property
    def q(self) -> np.ndarray:
        return _ro((self.q1, self.q2))


@dataclass(frozen=True, eq=False)
class GyroSample:
    """/obm/gyro: base rate reading at t_ns (rad/s)."""

    t_ns: int
    rate: float


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """/obm/ground_truth: true state at t_ns; ``tau`` = torque applied over the step (NaN unknown)."""

    t_ns: int
    q: np.ndarray
    dq: np.ndarray
    qb: float
    dqb: float
    ddqb: float
    tau: np.ndarray


@dataclass(frozen=True, eq=False)
class Command:
    """/obm/joint_command: torque answering the sample stamped t_ns."""

    t_ns: int
    tau: np.ndarray


@dataclass(frozen=True, eq=False)
class BaseEstimate:
    """/obm/base_estimate: estimated base angle and rate for the sample stamped t_ns."""

    t_ns: int
    qb: float
    dqb: float


@dataclass(frozen=True, eq=False)
class Reference:
    """/obm/reference: joint references (and derivatives when known) plus the global goals."""

    t_ns: int
    r: np.ndarray
    dr: np.ndarray | None
    ddr: np.ndarray | None
    goals: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class ControllerState:
    """/obm/controller_state: base angle/rate the law used and its unsaturated torque."""

    t_ns: int
    qb: float
    dqb: float
    tau_raw: np.ndarray


LEVELS: Mapping[str, int] = {"OK": 0, "WARN": 1, "ERROR": 2, "STALE": 3}


@dataclass(frozen=True)
class DiagnosticStatusData:
    """One diagnostic_msgs/DiagnosticStatus as plain data (values are strings, order kept)."""

    name: str
    level: int
    message: str
    values: tuple[tuple[str, str], ...] = ()
    hardware_id: str = ""

    @property
    def as_dict(self) -> dict[str, str]:
        return dict(self.values)


# ---- joint states ----------------------------------------------------------------------------

def make_joint_states(t_ns: int, qb: float, q1: float, q2: float, *, frame_id: str = "") -> JointState:
    msg = JointState()
    _header(msg, t_ns, frame_id)
    msg.name = list(JOINT_STATE_NAMES)
    msg.position = [float(qb), float(q1), float(q2)]
    return msg


def parse_joint_states(msg: Any) -> JointSample:
    _check_names(msg, JOINT_STATE_NAMES, "joint_states")
    p = _array(msg, "position", 3, "joint_states")
    return JointSample(message_stamp_ns(msg), float(p[0]), float(p[1]), float(p[2]))


# ---- gyro ------------------------------------------------------------------------------------

def make_gyro(t_ns: int, rate: float, *, sigma: float | None = None, frame_id: str = "base") -> Imu:
    """Imu with angular_velocity.z = rate; orientation and linear acceleration marked unavailable."""
    msg = Imu()
    _header(msg, t_ns, frame_id)
    msg.angular_velocity.z = float(rate)
    msg.orientation_covariance[0] = -1.0
    msg.linear_acceleration_covariance[0] = -1.0
    if sigma is not None:
        msg.angular_velocity_covariance[8] = float(sigma) ** 2
    return msg


def parse_gyro(msg: Any) -> GyroSample:
    return GyroSample(message_stamp_ns(msg), float(msg.angular_velocity.z))


# ---- ground truth ----------------------------------------------------------------------------

def make_ground_truth(t_ns: int, q: Sequence[float], dq: Sequence[float], qb: float, dqb: float,
                      ddqb: float, tau: Sequence[float] | None = None, *, frame_id: str = "") -> JointState:
    q_, dq_ = _floats(q, 2, "q"), _floats(dq, 2, "dq")
    tau_ = [math.nan, math.nan] if tau is None else _floats(tau, 2, "tau")
    msg = JointState()
    _header(msg, t_ns, frame_id)
    msg.name = list(GROUND_TRUTH_NAMES)
    msg.position = [q_[0], q_[1], float(qb)]
    msg.velocity = [dq_[0], dq_[1], float(dqb)]
    msg.effort = [tau_[0], tau_[1], float(ddqb)]
    return msg


def parse_ground_truth(msg: Any) -> GroundTruth:
    _check_names(msg, GROUND_TRUTH_NAMES, "ground_truth")
    p = _array(msg, "position", 3, "ground_truth")
    v = _array(msg, "velocity", 3, "ground_truth")
    e = _array(msg, "effort", 3, "ground_truth")
    return GroundTruth(t_ns=message_stamp_ns(msg), q=_ro(p[:2]), dq=_ro(v[:2]), qb=float(p[2]),
                       dqb=float(v[2]), ddqb=float(e[2]), tau=_ro(e[:2]))


# ---- command ---------------------------------------------------------------------------------

def make_command(t_ns: int, tau: Sequence[float], *, frame_id: str = "") -> JointState:
    """Torque command; ``t_ns`` is the stamp of the /obm/joint_states sample it answers."""
    msg = JointState()
    _header(msg, t_ns, frame_id)
    msg.name = list(COMMAND_NAMES)
    msg.effort = _floats(tau, 2, "tau")
    return msg


def parse_command(msg: Any) -> Command:
    _check_names(msg, COMMAND_NAMES, "joint_command")
    return Command(message_stamp_ns(msg), _array(msg, "effort", 2, "joint_command"))


# ---- base estimate ---------------------------------------------------------------------------

def make_base_estimate(t_ns: int, qb: float, dqb: float, *, frame_id: str = "") -> JointState:
    msg = JointState()
    _header(msg, t_ns, frame_id)
    msg.name = list(BASE_ESTIMATE_NAMES)
    msg.position = [float(qb)]
    msg.velocity = [float(dqb)]
    return msg


def parse_base_estimate(msg: Any) -> BaseEstimate:
    _check_names(msg, BASE_ESTIMATE_NAMES, "base_estimate")
    p = _array(msg, "position", 1, "base_estimate")
    v = _array(msg, "velocity", 1, "base_estimate")
    return BaseEstimate(message_stamp_ns(msg), float(p[0]), float(v[0]))


# ---- reference -------------------------------------------------------------------------------

def make_reference(t_ns: int, r: Sequence[float], dr: Sequence[float] | None = None,
                   ddr: Sequence[float] | None = None, goals: Mapping[str, float] | None = None,
                   *, frame_id: str = "") -> JointState:
    """Joint references r1, r2 (+ derivatives) and the problem's global goals (name -> value)."""
    goals = dict(goals or {})
    for g in goals:
        if g in REFERENCE_JOINT_NAMES:
            raise ValueError(f"goal name {g!r} clashes with the joint reference names")
    nan_tail = [math.nan] * len(goals)
    msg = JointState()
    _header(msg, t_ns, frame_id)
    msg.name = list(REFERENCE_JOINT_NAMES) + list(goals)
    msg.position = _floats(r, 2, "r") + [float(v) for v in goals.values()]
    if dr is not None:
        msg.velocity = _floats(dr, 2, "dr") + nan_tail
    if ddr is not None:
        msg.effort = _floats(ddr, 2, "ddr") + nan_tail
    return msg


def parse_reference(msg: Any) -> Reference:
    names = _names(msg)
    if names[:2] != REFERENCE_JOINT_NAMES:
        raise MessageLayoutError(f"reference: names {list(names)} do not start with r1, r2")
    n = len(names)
    p = _array(msg, "position", n, "reference")
    v = _array(msg, "velocity", n, "reference", allow_empty=True)
    e = _array(msg, "effort", n, "reference", allow_empty=True)
    goals = {name: float(val) for name, val in zip(names[2:], p[2:])}
    return Reference(t_ns=message_stamp_ns(msg), r=_ro(p[:2]),
                     dr=None if v is None else _ro(v[:2]),
                     ddr=None if e is None else _ro(e[:2]), goals=goals)


# ---- controller state ------------------------------------------------------------------------

def make_controller_state(t_ns: int, qb: float, dqb: float, tau_raw: Sequence[float], *,
                          frame_id: str = "") -> JointState:
    """What the controller used (qb, q̇b) and computed (unsaturated τ) for the sample t_ns."""
    tau_ = _floats(tau_raw, 2, "tau_raw")
    msg = JointState()
    _header(msg, t_ns, frame_id)
    msg.name = list(CONTROLLER_STATE_NAMES)
    msg.position = [math.nan, math.nan, float(qb)]
    msg.velocity = [math.nan, math.nan, float(dqb)]
    msg.effort = [tau_[0], tau_[1], math.nan]
    return msg


def parse_controller_state(msg: Any) -> ControllerState:
    _check_names(msg, CONTROLLER_STATE_NAMES, "controller_state")
    p = _array(msg, "position", 3, "controller_state")
    v = _array(msg, "velocity", 3, "controller_state")
    e = _array(msg, "effort", 3, "controller_state")
    return ControllerState(message_stamp_ns(msg), float(p[2]), float(v[2]), _ro(e[:2]))


# ---- diagnostics -----------------------------------------------------------------------------

def _level(level: int | str | bytes) -> int:
    if isinstance(level, str):
        try:
            return LEVELS[level.upper()]
        except KeyError:
            raise ValueError(f"unknown diagnostic level {level!r}") from None
    if isinstance(level, (bytes, bytearray)):
        level = level[0]
    level = int(level)
    if level not in LEVELS.values():
        raise ValueError(f"unknown diagnostic level {level!r}")
    return level


def _value_str(v: Any) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return str(v)


def _status(s: DiagnosticStatusData) -> DiagnosticStatus:
    st = DiagnosticStatus()
    st.level = bytes([_level(s.level)])
    st.name = s.name
    st.message = s.message
    st.hardware_id = s.hardware_id
    st.values = [KeyValue(key=k, value=v) for k, v in s.values]
    return st


def make_diagnostic_array(t_ns: int, statuses: Iterable[DiagnosticStatusData]) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = ns_to_stamp(t_ns)
    msg.status = [_status(s) for s in statuses]
    return msg


def make_diagnostics(t_ns: int, name: str, level: int | str, message: str,
                     values: Mapping[str, Any] | Iterable[tuple[str, Any]] | None = None,
                     *, hardware_id: str = "") -> DiagnosticArray:
    """A DiagnosticArray with one status; values are formatted deterministically
    (floats with repr, bools as true/false)."""
    items = values.items() if isinstance(values, Mapping) else (values or ())
    status = DiagnosticStatusData(name=name, level=_level(level), message=message,
                                  values=tuple((str(k), _value_str(v)) for k, v in items),
                                  hardware_id=hardware_id)
    return make_diagnostic_array(t_ns, [status])


def parse_diagnostics(msg: Any) -> tuple[int, tuple[DiagnosticStatusData, ...]]:
    out = []
    for st in msg.status:
        out.append(DiagnosticStatusData(
            name=str(st.name), level=_level(st.level), message=str(st.message),
            values=tuple((str(kv.key), str(kv.value)) for kv in st.values),
            hardware_id=str(st.hardware_id)))
    return message_stamp_ns(msg), tuple(out)


# ---- clock -----------------------------------------------------------------------------------

def make_clock(t_ns: int) -> Clock:
    return Clock(clock=ns_to_stamp(t_ns))


def parse_clock(msg: Any) -> int:
    return stamp_to_ns(msg.clock)


# ---- canonical CDR -------------------------------------------------------------------------

class CdrLayoutError(ValueError):
    """Serialized bytes do not match the message type's CDR layout."""


_BASIC_SIZES = {
    "boolean": 1, "octet": 1, "char": 1, "uint8": 1, "int8": 1, "int16": 2, "uint16": 2,
    "int32": 4, "uint32": 4, "int64": 8, "uint64": 8, "float": 4, "double": 8,
}


class CdrCanonicalizer:
    """Zero the alignment padding of classic-CDR (XCDR1) messages as rmw_fastrtps produces them.

    Walks the bytes with the message class's ``SLOT_TYPES`` using Fast CDR's layout: alignment
    relative to the end of the 4-byte encapsulation header, primitives aligned to their size (max
    8), strings = uint32 length (incl. NUL) + bytes, sequences = uint32 length + elements (no
    alignment for an empty sequence).  ``rclpy.serialization.serialize_message`` returns a buffer
    sized by rmw_fastrtps's worst-case estimate, so a message may end in slack bytes after the last
    field (e.g. 4 per empty float64 sequence); they are dropped, which gives exactly the bytes a
    subscriber receives over the wire.  Only padding changes and slack goes, so the result
    deserializes exactly like the input.
    Wide strings are not supported (:class:`CdrLayoutError`).

    Fast path: the walk's control flow depends only on the length fields it reads, so the padding
    ranges found for one message are cached per (class, size) together with those length fields;
    a later message of the same class and size whose length fields are equal has exactly the same
    padding, and only needs the cached ranges zeroed (a few µs instead of a full walk).
    """

    def __init__(self) -> None:
        from rosidl_parser import definition as d   # part of the ROS Python runtime
        self._d = d
        self._classes: dict[tuple[str, ...], type] = {}
        self._plans: dict[tuple[type, int], tuple] = {}
        self._pads: list = []
        self._reads: list = []
        self.failures = 0                       # lenient calls that returned the bytes unchanged
        self.last_failure: str | None = None

    def _nested_class(self, t: Any) -> type:
        key = tuple(t.namespaces) + (t.name,)
        cls = self._classes.get(key)
        if cls is None:
            cls = getattr(import_module(".".join(t.namespaces)), t.name)
            self._classes[key] = cls
        return cls

    def canonicalize(self, data: bytes | bytearray | memoryview, msg_class: type, *,
                     strict: bool = False) -> bytes:
        """Copy of ``data`` with padding zeroed.  If the bytes do not walk cleanly, raise
        :class:`CdrLayoutError` when ``strict``; otherwise return them unchanged, counted in
        ``failures`` with the reason in ``last_failure``."""
        key = (msg_class, len(data), bytes(data[:2]))
        plan = self._plans.get(key)
        if plan is not None:
            read_fields, read_values, pad_fields, zeros, pads, end = plan
            if read_fields.unpack_from(data) == read_values:    # the same layout as the cached walk
                if pad_fields.unpack_from(data) == zeros and end == len(data):
                    return data if type(data) is bytes else bytes(data)     # canonical already
                buf = bytearray(data)
                for a, b in pads:
                    buf[a:b] = bytes(b - a)
                return bytes(buf[:end])
        buf = bytearray(data)
        self._pads, self._reads = [], []
        try:
            if len(buf) < 4 or buf[0] != 0 or buf[1] not in (0, 1):
                raise CdrLayoutError(f"not a classic CDR encapsulation: {bytes(buf[:4]).hex()}")
            order = "<" if buf[1] == 1 else ">"
            end = self._walk_struct(msg_class, buf, 4, order)
        except (CdrLayoutError, struct.error, IndexError, ImportError, AttributeError) as exc:
            if strict:
                raise CdrLayoutError(str(exc)) from exc
            self.failures += 1
            self.last_failure = f"{msg_class.__name__}: {type(exc).__name__}: {exc}"
            return bytes(data)
        if len(self._plans) < 4096:             # bounded cache
            self._plans[key] = self._plan(order, end)
        return bytes(buf[:end])                 # drop serializer slack after the last field

    def _plan(self, order: str, end: int) -> tuple:
        """The walk just done as two :class:`struct.Struct` reads: its length fields (equal values
        mean the same layout) and its padding bytes (all zero: the bytes are canonical as they are)."""
        reads, pads = sorted(self._reads), sorted(self._pads)
        fmt, at = order, 0
        for p, _ in reads:
            fmt, at = fmt + f"{p - at}xI", p + 4
        pad_fmt, at = order, 0
        for a, b in pads:
            pad_fmt, at = pad_fmt + f"{a - at}x{b - a}s", b
        return (struct.Struct(fmt), tuple(v for _, v in reads), struct.Struct(pad_fmt),
                tuple(bytes(b - a) for a, b in pads), tuple(pads), end)

    def _align(self, buf: bytearray, pos: int, n: int) -> int:
        pad = (-(pos - 4)) % n
        if pos + pad > len(buf):
            raise CdrLayoutError("message ends inside alignment padding")
        if pad:
            buf[pos:pos + pad] = bytes(pad)
            self._pads.append((pos, pos + pad))
        return pos + pad

    def _u32(self, buf: bytearray, pos: int, order: str) -> tuple[int, int]:
        pos = self._align(buf, pos, 4)
        if pos + 4 > len(buf):
            raise CdrLayoutError("message ends inside a length field")
        value = struct.unpack_from(order + "I", buf, pos)[0]
        self._reads.append((pos, value))
        return value, pos + 4

    def _walk_struct(self, cls: type, buf: bytearray, pos: int, order: str) -> int:
        for t in cls.SLOT_TYPES:
            pos = self._walk(t, buf, pos, order)
        return pos

    def _walk(self, t: Any, buf: bytearray, pos: int, order: str) -> int:
        d = self._d
        if isinstance(t, d.BasicType):
            size = _BASIC_SIZES.get(t.typename)
            if size is None:
                raise CdrLayoutError(f"unsupported basic type {t.typename}")
            pos = self._align(buf, pos, size) + size
        elif isinstance(t, d.AbstractWString):
            raise CdrLayoutError("wstring is not supported")
        elif isinstance(t, d.AbstractString):
            n, pos = self._u32(buf, pos, order)
            pos += n
        elif isinstance(t, d.NamespacedType):
            pos = self._walk_struct(self._nested_class(t), buf, pos, order)
        elif isinstance(t, (d.Array, d.AbstractSequence)):
            if isinstance(t, d.Array):
                count = t.size
            else:
                count, pos = self._u32(buf, pos, order)
            vt = t.value_type
            if isinstance(vt, d.BasicType):
                size = _BASIC_SIZES.get(vt.typename)
                if size is None:
                    raise CdrLayoutError(f"unsupported basic type {vt.typename}")
                if count:
                    pos = self._align(buf, pos, size) + size * count
            else:
                for _ in range(count):
                    pos = self._walk(vt, buf, pos, order)
        else:
            raise CdrLayoutError(f"unsupported field type {type(t).__name__}")
        if pos > len(buf):
            raise CdrLayoutError("message shorter than its layout")
        return pos


def serialize(msg: Any, canonicalizer: CdrCanonicalizer | None = None) -> bytes:
    """rclpy CDR serialization with zeroed padding: equal messages give equal bytes."""
    from rclpy.serialization import serialize_message

    c = canonicalizer if canonicalizer is not None else CdrCanonicalizer()
    return c.canonicalize(serialize_message(msg), type(msg), strict=True)
