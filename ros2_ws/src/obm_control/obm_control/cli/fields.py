"""ROS messages as plain data: nested dicts/lists for YAML (``topic echo``), flat columns
(``bag export``), and field selection by path (``--field header.stamp.sec``, ``position.1``).

Works on any rclpy message (``get_fields_and_field_types``); arrays (``array.array``, NumPy) become
lists of Python numbers, so the YAML is what ``ros2 topic echo`` prints.
"""
from __future__ import annotations

import array
import math

import numpy as np
import yaml

from obm_msgs_py.errors import UsageError


def to_plain(value):
    """Message -> dict in field order, sequences -> lists, NumPy scalars -> Python numbers."""
    fields = getattr(type(value), "get_fields_and_field_types", None)
    if fields is not None:
        return {name: _octet(getattr(value, name)) if ftype == "octet" else to_plain(getattr(value, name))
                for name, ftype in fields().items()}
    if isinstance(value, (list, tuple, array.array, np.ndarray)):
        return [to_plain(v) for v in value]
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def _octet(value) -> int:
    """A ``byte`` field (rclpy: bytes of length 1) as the integer ros2 topic echo shows."""
    return value[0] if isinstance(value, (bytes, bytearray)) else int(value)


def select(plain, path: str | None):
    """The part of ``plain`` at a dotted ``path`` (integer parts index sequences)."""
    if not path:
        return plain
    value = plain
    for i, part in enumerate(path.split(".")):
        where = ".".join(path.split(".")[:i]) or "the message"
        if isinstance(value, dict):
            if part not in value:
                raise UsageError(f"field {part!r} is not in {where}; fields: {', '.join(value)}")
            value = value[part]
        elif isinstance(value, list) and part.lstrip("-").isdigit():
            if not -len(value) <= int(part) < len(value):
                raise UsageError(f"index {part} is out of range for {where} (length {len(value)})")
            value = value[int(part)]
        else:
            raise UsageError(f"field path {path!r}: {where} has no field {part!r}")
    return value


def to_yaml(plain) -> str:
    """Block-style YAML, field order kept (as ``ros2 topic echo`` prints)."""
    if not isinstance(plain, (dict, list)):
        return yaml.safe_dump(plain, default_flow_style=False).removesuffix("...\n")
    return yaml.safe_dump(plain, default_flow_style=False, sort_keys=False, allow_unicode=True, width=1 << 30)


def flatten(plain, prefix: str = "") -> list[tuple[str, object]]:
    """(column, value) pairs: nested fields joined by '.', sequence items as ``name[i]``."""
    out: list[tuple[str, object]] = []
    if isinstance(plain, dict):
        for k, v in plain.items():
            out += flatten(v, f"{prefix}.{k}" if prefix else k)
    elif isinstance(plain, list):
        for i, v in enumerate(plain):
            out += flatten(v, f"{prefix}[{i}]")
    else:
        out.append((prefix, plain))
    return out


def csv_text(value) -> str:
    """A cell of a CSV file: floats with repr (exact round trip), nan/inf as Python spells them."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)
