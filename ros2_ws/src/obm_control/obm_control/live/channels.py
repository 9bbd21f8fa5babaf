"""The live view's WebSocket channels (Foxglove WebSocket protocol, ``foxglove-sdk``).

Raw channels: the rig's topics as recorded (:data:`RAW_TOPICS`), message encoding ``cdr``, schema
encoding ``ros2msg`` with the complete message definition rosbag2 stores
(:func:`obm_msgs_py.schema.message_definition`), so Foxglove, Lichtblick or any ros2msg decoder reads
them. Derived channels (:data:`DERIVED`), JSON with a JSON schema: what :mod:`.derived` computes.
The dashboard page reads the derived channels; the raw ones are for ROS tools.
"""
from __future__ import annotations

import json
import math

from obm_msgs_py import topics

#: the rig's topics republished as they are (CDR bytes, not re-serialised)
RAW_TOPICS: tuple[str, ...] = (topics.JOINT_STATES, topics.GYRO, topics.GROUND_TRUTH, topics.JOINT_COMMAND,
                               topics.BASE_ESTIMATE, topics.REFERENCE, topics.CONTROLLER_STATE, topics.DIAGNOSTICS)

ARM, ERRORS, TORQUE, HEALTH, STATUS = ("/obm/live/arm", "/obm/live/errors", "/obm/live/torque",
                                      "/obm/live/health", "/obm/live/status")
_NUM = {"type": "number"}
_XY = {"type": "array", "items": _NUM, "minItems": 2, "maxItems": 2}
_POINTS = {"type": "object", "properties": {"root": _XY, "elbow": _XY, "payload": _XY}}
_T = {"t": {"type": "number", "description": "sample time [s] (the header stamp)"}}
#: derived channel -> JSON schema
DERIVED: dict[str, dict] = {
    ARM: {"type": "object", "title": "obm.live.Arm", "properties": {
        **_T, "qb": _NUM, "qb_estimate": {"type": ["number", "null"]}, "global": _POINTS, "base": _POINTS}},
    ERRORS: {"type": "object", "title": "obm.live.LinkErrors", "properties": {
        **_T, "problem": {"type": "string"}, "e1": {"type": ["number", "null"]}, "e2": {"type": ["number", "null"]},
        "e_deg": {"type": ["array", "null"], "items": _NUM}, "distance": {"type": ["number", "null"]}}},
    TORQUE: {"type": "object", "title": "obm.live.TorqueFractions", "properties": {
        **_T, "tau": {"type": "array", "items": _NUM}, "tau_max": {"type": "array", "items": _NUM},
        "fraction": {"type": "array", "items": _NUM}}},
    HEALTH: {"type": "object", "title": "obm.live.Health", "properties": {**_T}},
    STATUS: {"type": "object", "title": "obm.live.Status", "properties": {
        "mode": {"type": "string"}, "scenario": {"type": "string"}, "recording": {"type": ["string", "null"]}}},
}


def topic_types(names=RAW_TOPICS) -> dict[str, str]:
    """{topic: 'pkg/msg/Type'} of the raw channels."""
    return {n: topics.TOPICS[n].type for n in names}


class Channels:
    """The raw and derived channels on one ``foxglove.Context``; ``raw(topic, cdr, t_ns)``,
    ``derived(name, dict, t_ns)``."""

    def __init__(self, context, types: dict[str, str] | None = None) -> None:
        import foxglove
        from obm_msgs_py.schema import message_definition
        self._raw = {}
        for name, type_str in (types or topic_types()).items():
            schema = foxglove.Schema(name=type_str, encoding="ros2msg", data=message_definition(type_str).encode())
            self._raw[name] = foxglove.Channel(name, schema=schema, message_encoding="cdr", context=context)
        self._derived = {name: foxglove.Channel(name, schema=schema, context=context)
                         for name, schema in DERIVED.items()}

    def raw(self, topic: str, data: bytes, t_ns: int | None = None) -> None:
        ch = self._raw.get(topic)
        if ch is not None:
            ch.log(bytes(data), log_time=t_ns)

    def derived(self, name: str, msg: dict, t_ns: int | None = None) -> None:
        self._derived[name].log(json.dumps(clean(msg), allow_nan=False).encode(), log_time=t_ns)

    def close(self) -> None:
        for ch in (*self._raw.values(), *self._derived.values()):
            ch.close()


def clean(v):
    """JSON-ready: non-finite floats become null (JSON has no NaN), NumPy scalars plain numbers."""
    t = type(v)
    if t is float:
        return v if math.isfinite(v) else None
    if t is dict:
        return {k: clean(x) for k, x in v.items()}
    if t is list or t is tuple:
        return [clean(x) for x in v]
    if v is None or t in (str, int, bool):
        return v
    f = float(v)
    return f if math.isfinite(f) else None
