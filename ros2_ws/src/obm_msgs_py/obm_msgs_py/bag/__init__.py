"""rosbag2-compatible MCAP bags: writing, rosbag2 metadata, reading (without rclpy), recording.

* :mod:`.writer`   — :class:`BagWriter` (the file layout of rosbag2's MCAP storage plugin, Jazzy)
* :mod:`.metadata` — the rosbag2 ``BagMetadata`` (version 9) and its YAML (PyYAML)
* :mod:`.reader`   — :class:`BagReader` (no ROS import; also reads killed-writer files)
* :mod:`.recorder` — :class:`BagRecorder` (rclpy raw subscriptions feeding a BagWriter)
* :mod:`.recovery` — :func:`recover` (a killed writer's file rewritten as a finalised bag)
* :mod:`.player`   — :func:`playback` (ROS-free timing of a replay) and :func:`play` (rclpy publishers)

Every public name is importable from here (``from obm_msgs_py.bag import BagWriter, BagReader``);
the submodules are imported on first use, so ``from obm_msgs_py.bag import BagReader`` does not
load rclpy. See docs/bags.md.
"""
from __future__ import annotations

from importlib import import_module

_WHERE = {
    "BAG_METADATA_VERSION": "metadata", "ROSBAG2_METADATA_NAME": "metadata", "bag_metadata": "metadata",
    "dump_metadata_yaml": "metadata", "load_metadata_yaml": "metadata",
    "BagWriter": "writer",
    "BagReader": "reader", "BagMessage": "reader", "BagRecord": "reader", "TopicInfo": "reader",
    "BagFileError": "reader", "flushed_count": "reader",
    "BagRecorder": "recorder",
    "recover": "recovery",
    "playback": "player", "play": "player", "PlaybackError": "player",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    mod = _WHERE.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.{mod}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_WHERE))
