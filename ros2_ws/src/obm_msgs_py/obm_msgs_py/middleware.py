"""The DDS middleware's settings obm needs beyond the ROS QoS: Fast DDS (rmw_fastrtps_cpp, the
Jazzy default) reads a profile file named by ``FASTRTPS_DEFAULT_PROFILES_FILE`` when a process
creates its first participant. obm's (:data:`PROFILE`) sets a reliable writer's heartbeat period to
50 ms (Fast DDS: 3 s): a reader that lost messages in transit learns of it, and gets them again, on
the writer's next heartbeat, and a writer's readers acknowledge on it (see
:func:`obm_msgs_py.nodeutil.flush_publishers`).

:func:`configure` runs when :mod:`obm_msgs_py` is imported, so before any obm process (or a test, or
a child process, which inherits the environment) starts rclpy. A profile file the user names in the
environment wins: then the heartbeat is theirs. Other RMW implementations ignore the variable.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import MutableMapping

PROFILE = Path(__file__).with_name("fastdds_profile.xml")
ENV_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")   # Fast DDS 2.x, 3.x
HEARTBEAT_PERIOD_S = 0.05       # what PROFILE sets (tests/test_msgs_middleware.py reads it from the file)


def configure(environ: MutableMapping[str, str] = os.environ) -> str | None:
    """Name obm's profile file in ``environ`` unless a profile file is named there already; returns
    the file now in effect (None: the user's)."""
    if any(environ.get(v) for v in ENV_VARS):
        return None
    for v in ENV_VARS:
        environ[v] = str(PROFILE)
    return str(PROFILE)
