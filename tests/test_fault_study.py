"""The fault campaign (scripts/fault_study.py) as integration tests: every fault injected into a
running lockstep graph (two in the multi-process layout, one killing run_rig.py itself), each row
asserting the safe behaviour and the message counts (see the row's ``ok`` conditions)."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

FAULTS = ("none (clean run)", "commands dropped", "commands duplicated", "commands delayed", "torque spike",
          "gyro dropout", "gyro NaN", "encoder stuck", "controller SIGKILL", "estimator SIGKILL", "recorder",
          "disk full", "host clock jump")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    import fault_study
    base, span = int(os.environ.get("OBM_TEST_DOMAIN_BASE", "20")), int(os.environ.get("OBM_TEST_DOMAIN_SPAN", "70"))
    did = base + (os.getpid() * 13 + 7) % span
    os.environ["ROS_DOMAIN_ID"] = str(did)
    return list(fault_study.rows(tmp_path_factory.mktemp("faults"), did, duration=6.0))


@pytest.mark.parametrize("fault", FAULTS)
def test_fault_row(study, fault):
    row = next(r for r in study if r["fault"].startswith(fault))
    assert row["ok"], row
    assert row["bag_readable"]


def test_every_fault_ran(study):
    assert len(study) == len(FAULTS)
    counted = {r["fault"].split(" (")[0]: r.get("injected") for r in study}
    assert all(v > 0 for k, v in counted.items() if v is not None)      # every injected fault was counted
