"""Closed network by default: every OBM entry point discovers only participants on this host.

ROS 2 Jazzy discovers the whole subnet when ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is unset. The rig's
entry points call :func:`closed_by_default` before ``rclpy.init``: the variable is set to
``LOCALHOST`` unless the user set it explicitly (the environment wins) or asked for
``--network subnet`` (multi-host runs; then ``ROS_STATIC_PEERS`` may name the other hosts).
"""
from __future__ import annotations

import os

ENV = "ROS_AUTOMATIC_DISCOVERY_RANGE"
NETWORKS = ("localhost", "subnet")


def closed_by_default(network: str | None = None) -> str:
    """Set the discovery range for this process and its children; returns the value in force.

    ``network``: None (keep an explicit environment setting, else LOCALHOST), 'localhost' or
    'subnet' (both override the environment).
    """
    if network is not None:
        if network not in NETWORKS:
            raise ValueError(f"network {network!r} is unknown; allowed: {', '.join(NETWORKS)}")
        os.environ[ENV] = network.upper()
    elif not os.environ.get(ENV):
        os.environ[ENV] = "LOCALHOST"
    return os.environ[ENV]
