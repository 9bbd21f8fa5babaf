"""The test domain allocator (tests/rosdomain.py): reservations never overlap, within a process or
across processes, and are free again after release."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import rosdomain


def test_reservations_differ_and_skip_another_process(tmp_path, monkeypatch):
    monkeypatch.setenv("OBM_TEST_DOMAIN_LOCK_DIR", str(tmp_path))
    monkeypatch.setenv("OBM_TEST_DOMAIN_BASE", "40")
    monkeypatch.setenv("OBM_TEST_DOMAIN_SPAN", "3")
    # another process holds domain 41 until we close its stdin
    holder = subprocess.Popen([sys.executable, "-c", (
        "import fcntl, os, sys; fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT); "
        "fcntl.flock(fd, fcntl.LOCK_EX); print('held', flush=True); sys.stdin.read()"),
        str(tmp_path / "obm-test-domain-41.lock")], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    mark = rosdomain.held()
    try:
        assert holder.stdout.readline().strip() == "held"
        got = sorted(rosdomain.reserve("a") for _ in range(2))
        assert got == [40, 42]
        try:
            rosdomain.reserve("a")
            raise AssertionError("a fourth reservation of three domains succeeded")
        except RuntimeError as exc:
            assert "no free ROS domain in 40…42" in str(exc)
        rosdomain.release_from(mark)
        assert sorted(rosdomain.reserve("b") for _ in range(2)) == [40, 42]
    finally:
        rosdomain.release_from(mark)
        holder.stdin.close()
        holder.wait(timeout=30)
    assert Path(tmp_path / "obm-test-domain-41.lock").exists()


@pytest.fixture(scope="module")
def module_domain():
    """A module fixture's reservation (a graph kept running across the module's tests)."""
    return rosdomain.reserve("module fixture"), rosdomain.held()


@pytest.mark.parametrize("test", [1, 2])
def test_a_module_fixture_keeps_its_domain_across_tests(module_domain, test):
    did, count = module_domain
    assert rosdomain.held() >= count and did in rosdomain._held_ids()
