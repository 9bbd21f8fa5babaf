"""The rosbag2 bag metadata (``BagMetadata`` version 9) of a bag: as plain data, as the YAML
document rosbag2 stores in the ``rosbag2`` MCAP metadata record (``serialized_metadata``) and in a
bag directory's ``metadata.yaml``.

The YAML is written by PyYAML (``yaml.safe_dump``, block style, keys in rosbag2's order), so every
string round-trips through ``yaml.safe_load`` — including line and paragraph separators (U+2028,
U+2029) and NEL (U+0085), which PyYAML escapes. No ROS import.
"""
from __future__ import annotations

from typing import Any, Iterable

import yaml

__all__ = ["BAG_METADATA_VERSION", "ROSBAG2_METADATA_NAME", "NS_MAX", "bag_metadata", "dump_metadata_yaml",
           "load_metadata_yaml"]

BAG_METADATA_VERSION = 9
ROSBAG2_METADATA_NAME = "rosbag2"
NS_MAX = 2**63 - 1          # std::chrono::nanoseconds::max(): rosbag2's "no message yet" start


def bag_metadata(*, file_name: str, start_ns: int | None, end_ns: int | None, message_count: int,
                 topics: Iterable[tuple[dict, int]], custom_data: dict, ros_distro: str) -> dict[str, Any]:
    """The BagMetadata (version 9) of a single-file MCAP bag, in rosbag2's key order.

    ``topics``: (topic_metadata dict with name, type, serialization_format, offered_qos_profiles,
    type_description_hash; message count) pairs.
    """
    start = start_ns if start_ns is not None else NS_MAX
    duration = 0 if start_ns is None else end_ns - start_ns
    return {
        "version": BAG_METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": message_count,
        "topics_with_message_count": [{"topic_metadata": dict(md), "message_count": n} for md, n in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{
            "path": file_name,
            "starting_time": {"nanoseconds_since_epoch": start},
            "duration": {"nanoseconds": duration},
            "message_count": message_count,
        }],
        "custom_data": dict(custom_data),
        "ros_distro": ros_distro,
    }


def _empty_maps_null(value: Any) -> Any:
    """yaml-cpp (what rosbag2 uses) writes an empty map node as Null (``~``); so does this module."""
    if isinstance(value, dict):
        return {k: _empty_maps_null(v) for k, v in value.items()} if value else None
    if isinstance(value, (list, tuple)):
        return [_empty_maps_null(v) for v in value]
    return value


class _Dumper(yaml.SafeDumper):
    """SafeDumper that double-quotes strings holding a YAML line break or a character YAML does not
    allow raw: PyYAML's plain/single-quoted styles would fold NEL (U+0085) into a space, and only
    its double-quoted style escapes it (\\N, \\L, \\P, \\x..)."""


def _str(dumper: yaml.SafeDumper, s: str):
    odd = any(ord(c) < 0x20 or 0x7F <= ord(c) <= 0x9F or c in "\u2028\u2029\ufeff" for c in s.replace("\n", ""))
    return dumper.represent_scalar("tag:yaml.org,2002:str", s, style='"' if odd else None)


_Dumper.add_representer(str, _str)


def dump_metadata_yaml(doc: Any) -> str:
    """Block-style YAML of ``doc`` (keys in insertion order, empty maps as ``~`` like rosbag2's
    yaml-cpp, no trailing newline)."""
    return yaml.dump(_empty_maps_null(doc), Dumper=_Dumper, sort_keys=False, default_flow_style=False,
                     allow_unicode=True, width=2**31 - 1).rstrip("\n")


def load_metadata_yaml(text: str) -> Any:
    """Parse a metadata document; a malformed one raises ``ValueError`` with the reason."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f"rosbag2 metadata is not valid YAML: {str(exc).splitlines()[0]}") from None
