"""One rig graph per ROS domain on this machine at a time.

Two graphs in one domain (two test sessions, or a CI run beside an engineer's, whose domain ids
collide) do not fail cleanly: each controller answers the other plant's samples, the plants count
the other controller's commands as foreign, a restarted controller's subscriber gate is satisfied by
the other graph's subscribers, and the recorders record the mixture (a foreign
``controller_node`` or ``intruder`` in a fault-study run's domain makes its judgement meaningless).
:func:`domain_lock` is an exclusive advisory lock (``flock``) on ``/tmp/obm-ros-domain-<id>.lock``
(``OBM_DOMAIN_LOCK_DIR`` overrides the directory), held by :class:`~obm_control.graph.run.RigGraph`
for its run: a second graph on the same domain waits until the first has finished. The kernel
drops the lock when the holding process exits, however it exits; the node processes a graph
starts do not inherit it. Participants that are not rig graphs (a bare ``intruder.py``, the CLI
verbs) take no lock.
"""
from __future__ import annotations

import fcntl
import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path

WAIT_S = 900.0      # longest wait for another graph's run on the same domain


def lock_path(domain_id: int) -> Path:
    return Path(os.environ.get("OBM_DOMAIN_LOCK_DIR", "/tmp")) / f"obm-ros-domain-{int(domain_id)}.lock"


@contextmanager
def domain_lock(domain_id: int, timeout: float = WAIT_S, poll: float = 0.2):
    """Hold ROS domain ``domain_id`` for this process (waiting for another holder, up to ``timeout``
    seconds; RuntimeError after). If the lock file cannot be opened the run goes on unlocked,
    with a warning."""
    path = lock_path(domain_id)
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        print(f"warning: cannot lock ROS domain {domain_id} ({path}: {exc.strerror}); another rig graph on "
              "this machine may share it", file=sys.stderr)
        yield
        return
    try:
        deadline = time.monotonic() + timeout
        noted = False
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if not noted:
                    noted = True
                    print(f"note: ROS domain {domain_id} is in use by another rig graph on this machine "
                          f"({_holder(path)}); waiting for it to finish", file=sys.stderr, flush=True)
                if time.monotonic() > deadline:
                    raise RuntimeError(f"ROS domain {domain_id} stayed in use by another rig graph on this machine "
                                       f"({_holder(path)}) for {timeout:.0f} s; choose another --domain-id") from None
                time.sleep(poll)             # polling the lock, not standing in for a handshake
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()}\n".encode())
        yield
    finally:
        os.close(fd)                         # releases the lock


def _holder(path: Path) -> str:
    try:
        return path.read_text().strip() or "pid unknown"
    except OSError:
        return "pid unknown"
