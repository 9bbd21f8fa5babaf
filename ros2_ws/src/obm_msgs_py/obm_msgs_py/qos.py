"""QoS profiles per topic, and QoSProfile <-> rosbag2 ``offered_qos_profiles`` YAML.

Every function returns a FRESH :class:`rclpy.qos.QoSProfile` (QoSProfile objects are mutable, so
the module keeps no profile instances around).

Classes (see :data:`obm_msgs_py.topics.TopicSpec.qos`):

``sample``       the lockstep data path (joint states, gyro, ground truth, command, base estimate,
                 reference): RELIABLE, KEEP_LAST depth :data:`SAMPLE_DEPTH` (1000); the writer
                 TRANSIENT_LOCAL, the loop's readers VOLATILE, the recorder's TRANSIENT_LOCAL.  In
                 lockstep at most one or two samples per topic are in flight, so the control loop
                 never needs the depth; it is there so that a lagging subscriber that does not gate
                 the loop (the recorder) can fall up to 100 periods behind before reliable
                 keep-last overwrites anything it has not acknowledged.  Durability: a VOLATILE
                 reader gets only what a writer sends after the *reader* has paired with it, which
                 the writer cannot observe (its matched count is its own side of the pairing); a
                 restarted controller's first commands could reach the plant and not the recorder.
                 A TRANSIENT_LOCAL writer keeps its history for late readers, so the recorder's
                 TRANSIENT_LOCAL reader gets every sample the writer holds whenever it pairs, while
                 the loop's VOLATILE readers (compatible: a writer may offer more than is asked)
                 never see a writer's past (a restarted controller answers no stale sample).
``diagnostics``  RELIABLE, VOLATILE, KEEP_LAST 10.
``clock``        ROS convention (rclcpp ``ClockQoS``, rclpy ``TimeSource``): BEST_EFFORT, VOLATILE,
                 KEEP_LAST 1.  Samples carry their own stamps, so nothing depends on every /clock
                 message arriving.

Subscriptions use :func:`subscription_qos` (same reliability as the publisher, VOLATILE: they
always match); the recorder uses :func:`recorder_qos` (the publisher's durability, deeper queue);
the readers of the commands (the plant, the arm-aided estimator) use :func:`command_reader_qos`
(TRANSIENT_LOCAL: a restarted controller's first command reaches them even when their reader pairs
with its writer after the send, which the controller's own matched count cannot show).

YAML: :func:`qos_profiles_to_yaml` writes the string rosbag2 Jazzy stores in an MCAP channel's
``offered_qos_profiles`` metadata (``rosbag2_storage::serialize_rclcpp_qos_vector``, metadata
version 9: policy names as strings, durations as {sec, nsec}); :func:`qos_profiles_to_list` gives
the same content as plain data for the version-9 ``metadata.yaml``/``serialized_metadata``.
"""
from __future__ import annotations

from typing import Any, Iterable, Mapping

import yaml
from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from .topics import TOPICS, topic as _topic

__all__ = [
    "SAMPLE_DEPTH", "DIAGNOSTICS_DEPTH", "RECORDER_DEPTH",
    "qos_for_class", "publisher_qos", "subscription_qos", "command_reader_qos", "recorder_qos",
    "qos_profile_to_dict", "qos_profile_from_dict", "qos_profiles_to_list",
    "qos_profiles_to_yaml", "qos_profiles_from_yaml", "dump_rosbag2_yaml",
]

SAMPLE_DEPTH = 1000     # 10 s at 100 Hz: a node that lags (JIT warm-up, a busy core) loses nothing
DIAGNOSTICS_DEPTH = 10
RECORDER_DEPTH = 2000


def qos_for_class(qos_class: str) -> QoSProfile:
    """A fresh profile for a QoS class name ('sample', 'diagnostics', 'clock')."""
    if qos_class == "sample":
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SAMPLE_DEPTH,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    if qos_class == "diagnostics":
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DIAGNOSTICS_DEPTH,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    if qos_class == "clock":
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                          reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
    raise ValueError(f"unknown QoS class {qos_class!r}")


def publisher_qos(topic_name: str) -> QoSProfile:
    """Profile a publisher of one of our topics must use."""
    return qos_for_class(_topic(topic_name).qos)


def subscription_qos(topic_name: str) -> QoSProfile:
    """Profile a (loop) subscriber uses: the publisher's policies but VOLATILE (a late reader gets
    nothing the writer sent before the pairing)."""
    p = qos_for_class(_topic(topic_name).qos)
    p.durability = DurabilityPolicy.VOLATILE
    return p


def command_reader_qos(topic_name: str) -> QoSProfile:
    """Profile a reader of the commands subscribes with: the publisher's, TRANSIENT_LOCAL included.

    A controller answers once its writer has paired with the plant's reader (its matched count), but
    the plant's reader may pair with that writer a moment later and, VOLATILE, drop what came in
    between: a restarted controller's first command reached the recorder (TRANSIENT_LOCAL) and not the
    plant once, which then missed that period. A TRANSIENT_LOCAL reader asks a late-paired writer for
    the history it holds. That history is only ever the writer's own commands, for samples the reader
    has reached or passed (a controller answers the samples it is sent); the plant counts one it has
    passed as stale. A cost: a VOLATILE writer (a tool's default QoS) does not pair with it, as
    with the recorder."""
    return publisher_qos(topic_name)


def recorder_qos(topic_name: str) -> QoSProfile:
    """Profile the recorder subscribes with: the publisher's policies (TRANSIENT_LOCAL on the sample
    topics: it gets the history a writer holds when the two pair late), deep KEEP_LAST queue.

    Unknown (non-OBM) topics get RELIABLE/VOLATILE, which matches reliable publishers only;
    pass an explicit profile to the recorder for anything else.
    """
    if topic_name in TOPICS:
        p = publisher_qos(topic_name)
    else:
        p = qos_for_class("sample")
        p.durability = DurabilityPolicy.VOLATILE
    p.history = HistoryPolicy.KEEP_LAST
    p.depth = max(p.depth, RECORDER_DEPTH)
    return p


# ---- rosbag2 YAML ---------------------------------------------------------------------------

def _policy_str(value: Any) -> str:
    # rmw_qos_*_policy_to_str spelling == lower-case enum member names in rclpy
    # (system_default, keep_last, keep_all, reliable, best_effort, volatile, transient_local,
    #  automatic, manual_by_topic, best_available); rosbag2 writes 'unknown' for UNKNOWN.
    return value.name.lower()


def _duration_dict(d: Duration) -> dict[str, int]:
    ns = int(d.nanoseconds)
    if ns < 0:
        raise ValueError(f"negative QoS duration {ns} ns")
    sec, nsec = divmod(ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _duration_from(node: Mapping[str, Any]) -> Duration:
    sec, nsec = int(node["sec"]), int(node["nsec"])
    # rosbag2 maps the old Foxy "infinite" spellings to RMW_DURATION_INFINITE on read
    if (sec, nsec) in ((0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)):
        return Duration(nanoseconds=0x7FFFFFFFFFFFFFFF)
    ns = sec * 1_000_000_000 + nsec
    return Duration(nanoseconds=min(ns, 0x7FFFFFFFFFFFFFFF))


def qos_profile_to_dict(profile: QoSProfile) -> dict[str, Any]:
    """One profile as rosbag2 (``convert<Rosbag2QoS>::encode``, version 9) writes it, key order kept."""
    return {
        "history": _policy_str(profile.history),
        "depth": int(profile.depth),
        "reliability": _policy_str(profile.reliability),
        "durability": _policy_str(profile.durability),
        "deadline": _duration_dict(profile.deadline),
        "lifespan": _duration_dict(profile.lifespan),
        "liveliness": _policy_str(profile.liveliness),
        "liveliness_lease_duration": _duration_dict(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def _policy_from(enum_cls: Any, value: Any) -> Any:
    if isinstance(value, bool):
        raise ValueError(f"bad QoS policy value {value!r}")
    if isinstance(value, int):          # metadata versions <= 8 stored the enum integers
        return enum_cls(value)
    return enum_cls[str(value).upper()]


def qos_profile_from_dict(node: Mapping[str, Any]) -> QoSProfile:
    """Inverse of :func:`qos_profile_to_dict` (also accepts the integer policies of version <= 8)."""
    history = _policy_from(HistoryPolicy, node["history"])
    depth = int(node.get("depth", 0))
    kwargs: dict[str, Any] = dict(
        history=history,
        reliability=_policy_from(ReliabilityPolicy, node["reliability"]),
        durability=_policy_from(DurabilityPolicy, node["durability"]),
        deadline=_duration_from(node["deadline"]),
        lifespan=_duration_from(node["lifespan"]),
        liveliness=_policy_from(LivelinessPolicy, node["liveliness"]),
        liveliness_lease_duration=_duration_from(node["liveliness_lease_duration"]),
        avoid_ros_namespace_conventions=bool(node["avoid_ros_namespace_conventions"]),
    )
    if history == HistoryPolicy.KEEP_LAST or depth:
        kwargs["depth"] = depth
    return QoSProfile(**kwargs)


def qos_profiles_to_list(profiles: QoSProfile | Iterable[QoSProfile]) -> list[dict[str, Any]]:
    if isinstance(profiles, QoSProfile):
        profiles = [profiles]
    return [qos_profile_to_dict(p) for p in profiles]


def qos_profiles_to_yaml(profiles: QoSProfile | Iterable[QoSProfile]) -> str:
    """The ``offered_qos_profiles`` channel-metadata string rosbag2 Jazzy writes.

    Same layout as yaml-cpp's ``YAML::Dump`` of the profile sequence (block style, no trailing
    newline, ``[]`` for no profiles)::

        - history: keep_last
          depth: 100
          reliability: reliable
          ...
          avoid_ros_namespace_conventions: false
    """
    return dump_rosbag2_yaml(qos_profiles_to_list(profiles))


def qos_profiles_from_yaml(text: str) -> list[QoSProfile]:
    """Parse an ``offered_qos_profiles`` string (or an already-loaded list) back into profiles."""
    if text is None or (isinstance(text, str) and text.strip() == ""):
        return []
    data = yaml.safe_load(text) if isinstance(text, str) else text
    if data is None:
        return []
    if not isinstance(data, list):
        raise ValueError("offered_qos_profiles must be a YAML sequence")
    return [qos_profile_from_dict(d) for d in data]


# ---- a tiny yaml-cpp-like emitter --------------------------------------------------------------

def _needs_escape(ch: str) -> bool:
    """Characters YAML does not allow (or reads as line breaks) inside a scalar: C0/C1 controls,
    DEL, NEL U+0085, U+2028/U+2029, BOM, surrogates, U+FFFE/U+FFFF."""
    o = ord(ch)
    return (o < 0x20 and ch not in "\t") or 0x7F <= o <= 0x9F or o in (0x2028, 0x2029, 0xFEFF, 0xFFFE, 0xFFFF) \
        or 0xD800 <= o <= 0xDFFF


def _scalar(value: Any) -> str:
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    s = str(value)
    # plain scalar when it reads back as the same string, needs no escaping and is one line
    plain_ok = (
        s != "" and s == s.strip() and not any(_needs_escape(ch) for ch in s) and "\n" not in s
        and ": " not in s and " #" not in s and s[0] not in "!&*-?{}[],#|>@`\"'%:" and not s.endswith(":")
    )
    if plain_ok:
        try:
            plain_ok = yaml.safe_load(s) == s
        except yaml.YAMLError:
            plain_ok = False
    if plain_ok:
        return s
    # double-quoted, JSON-compatible escaping (valid YAML)
    out = ['"']
    for ch in s:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ch == "\r":
            out.append("\\r")
        elif _needs_escape(ch):
            out.append(f"\\x{ord(ch):02x}" if ord(ch) <= 0xFF else f"\\u{ord(ch):04x}" if ord(ch) <= 0xFFFF
                       else f"\\U{ord(ch):08x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _is_block(value: Any) -> bool:
    return isinstance(value, (dict, list, tuple)) and len(value) > 0


def _empty(value: Any) -> str:
    return "[]" if isinstance(value, (list, tuple)) else "~"   # yaml-cpp: empty map node is Null


def _emit(value: Any, indent: int, lines: list[str], prefix: str) -> None:
    """Append block YAML for ``value``; ``prefix`` goes in front of the first emitted line."""
    pad = " " * indent
    if isinstance(value, dict):
        first = True
        for k, v in value.items():
            lead = prefix if first else pad
            first = False
            key = _scalar(str(k))
            if _is_block(v):
                lines.append(f"{lead}{key}:")
                _emit(v, indent + 2, lines, " " * (indent + 2))
            elif isinstance(v, (dict, list, tuple)):
                lines.append(f"{lead}{key}: {_empty(v)}")
            else:
                lines.append(f"{lead}{key}: {_scalar(v)}")
    elif isinstance(value, (list, tuple)):
        first = True
        for item in value:
            lead = prefix if first else pad
            first = False
            if _is_block(item):
                _emit(item, indent + 2, lines, lead + "- ")
            elif isinstance(item, (dict, list, tuple)):
                lines.append(f"{lead}- {_empty(item)}")
            else:
                lines.append(f"{lead}- {_scalar(item)}")
    else:
        lines.append(prefix + _scalar(value))


def dump_rosbag2_yaml(value: Any) -> str:
    """Block-style YAML the way yaml-cpp's ``YAML::Dump`` lays out rosbag2's nodes.

    Maps keep insertion order, nested sequences are indented by two spaces under their key
    (``key:\\n  - item``), empty sequences are ``[]``, empty maps ``~``, ``None`` is ``~``, empty
    strings ``""``; no trailing newline.  Output always round-trips through ``yaml.safe_load``.
    """
    if not _is_block(value):
        return _empty(value) if isinstance(value, (dict, list, tuple)) else _scalar(value)
    lines: list[str] = []
    _emit(value, 0, lines, "")
    return "\n".join(lines)

