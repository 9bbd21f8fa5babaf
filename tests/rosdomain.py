"""ROS domain ids for tests: each reservation is a domain no other test process on this machine holds.

Two test sessions on one machine (two CI clones, or xdist workers) must never share a domain: each
graph would answer the other's samples. :func:`reserve` takes an exclusive advisory lock (``flock``)
on ``<tmp>/obm-test-domain-<id>.lock`` for the first free id in ``OBM_TEST_DOMAIN_BASE`` …
``+ OBM_TEST_DOMAIN_SPAN`` (default 20 … 89), starting from a hash of the caller's key; the conftest
releases what a test reserved after it and what a module's fixtures reserved after the module (a
module fixture may keep a graph running across its tests), and the kernel drops every lock when the
process exits.
The rig graph's own lock (``obm_control.graph.domain``) is another file, so a test that reserved a
domain can start a graph on it.
"""
from __future__ import annotations

import fcntl
import os
import tempfile
import zlib

_held: list[int] = []          # lock file descriptors
_ids: list[int] = []           # their domain ids


def reserve(key: str = "") -> int:
    """A free ROS domain id, held by this process until :func:`release_from` (or its exit)."""
    base = int(os.environ.get("OBM_TEST_DOMAIN_BASE", "20"))
    span = int(os.environ.get("OBM_TEST_DOMAIN_SPAN", "70"))
    lock_dir = os.environ.get("OBM_TEST_DOMAIN_LOCK_DIR", tempfile.gettempdir())
    start = zlib.crc32(f"{os.getpid()}:{key}:{len(_held)}".encode()) % span
    for i in range(span):
        did = base + (start + i) % span
        fd = os.open(os.path.join(lock_dir, f"obm-test-domain-{did}.lock"), os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        _held.append(fd)
        _ids.append(did)
        return did
    raise RuntimeError(f"no free ROS domain in {base}…{base + span - 1}: every one is held by a test process")


def held() -> int:
    """How many reservations this process holds (a mark for :func:`release_from`)."""
    return len(_held)


def release_from(mark: int) -> None:
    """Release the reservations made since ``held()`` returned ``mark``."""
    while len(_held) > mark:
        os.close(_held.pop())
        _ids.pop()


def _held_ids() -> list[int]:
    return list(_ids)


def release_all() -> None:
    release_from(0)


def destroy_nodes(context) -> None:
    """Destroy every node made on ``context``, before its shutdown (which does not destroy them: a node
    left to the garbage collector keeps its writers alive, and the transient-local ones hand the
    samples they hold to the next test's recorder on the same domain)."""
    import gc

    import rclpy.node
    gc.collect()                   # the test's nodes are unreachable now (callbacks hold them in cycles)
    for node in [o for o in gc.get_objects() if isinstance(o, rclpy.node.Node) and o.context is context]:
        try:
            node.destroy_node()
        except Exception:          # already destroyed by the test  # noqa: BLE001
            pass
