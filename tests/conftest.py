"""Shared test fixtures."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("OBM_CONFIG_DIR", str(ROOT / "config"))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("MPLBACKEND", "Agg")
sys.path.insert(0, str(ROOT / "scripts"))


@pytest.fixture(scope="session")
def nominal():
    from obm_plant.params import load_rig_params
    return load_rig_params()


@pytest.fixture
def node_ctx(monkeypatch, request):
    """One rclpy Context on a test-own ROS domain (OBM_TEST_DOMAIN_BASE/SPAN), LOCALHOST discovery;
    shut down after the test. For tests that drive a node's callbacks directly."""
    import zlib

    import rclpy
    base, span = int(os.environ.get("OBM_TEST_DOMAIN_BASE", "20")), int(os.environ.get("OBM_TEST_DOMAIN_SPAN", "70"))
    did = base + (os.getpid() * 11 + zlib.crc32(request.node.nodeid.encode())) % span
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    c = rclpy.Context()
    rclpy.init(context=c, domain_id=did)
    yield c
    c.try_shutdown()
