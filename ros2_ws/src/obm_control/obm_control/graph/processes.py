"""Multi-process layout: one child process per node; kill and restart for fault injection
(``scripts/fault_study.py``) and the rebind handshake (a restarted plant or controller gets the
run's command key again)."""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time

from obm_msgs_py.command_auth import KEY_ENV
from obm_plant.paths import config_dir

from .options import NODE_MODULES

START_ORDER = ("estimator_node", "controller_node", "plant_node")


def child_env(domain_id: int) -> dict:
    """The children's environment: the run's domain, LOCALHOST discovery unless set, the config dir."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("OBM_CONFIG_DIR", str(config_dir()))
    return env


def node_command(name: str, params_file) -> list[str]:
    """Argument list of node ``name``'s process; its parameters are in a ROS parameter file
    (values written as YAML, so nothing is quoted by hand)."""
    return [sys.executable, "-m", NODE_MODULES[name], "--ros-args", "--params-file", str(params_file)]


@contextlib.contextmanager
def child_priority(prio: int):
    """SCHED_FIFO ``prio`` (> 0) for this thread while a child is started, so that the child (and
    every thread it creates) inherits it and this process does not: the graph's recorder is not on
    the loop's path, and at the loop's priority its DDS threads took a CPU from the loop's."""
    if prio <= 0:
        yield
        return
    old = (os.sched_getscheduler(0), os.sched_getparam(0))
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    try:
        yield
    finally:
        os.sched_setscheduler(0, *old)


def stop_processes(procs: dict) -> None:
    """SIGINT every live child, then wait up to 5 s in all before SIGKILL."""
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + 5.0
    for p in procs.values():
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


class ProcessControl:
    """Methods of :class:`~obm_control.graph.run.RigGraph` that start, kill and restart node
    processes; they use the graph's ``procs``, ``killed``, ``node_params``, ``command_key``,
    ``files``, ``_child_env`` and ``child_priority``."""

    def _start_processes(self) -> None:
        self._child_env = child_env(self.domain_id)
        for name in START_ORDER:
            self.start_process(name)

    def start_process(self, name: str, env: dict | None = None) -> subprocess.Popen:
        """Start (or restart: the rebind handshake) node ``name`` as a child process; only the plant
        and the controller receive the run's command key."""
        env = dict(self._child_env if env is None else env)
        env.pop(KEY_ENV, None)
        if name in ("plant_node", "controller_node") and self.command_key:
            env[KEY_ENV] = self.command_key
        args = node_command(name, self.files.params_file(name, self.node_params[name]))
        with child_priority(self.child_priority):
            self.procs[name] = subprocess.Popen(args, env=env, stdin=subprocess.DEVNULL)
        return self.procs[name]

    def kill_process(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Fault injection: kill node process ``name`` (multi-process layout); the run goes on."""
        self.killed.add(name)
        self.kill_counts[name] = self.kill_counts.get(name, 0) + 1
        self.procs[name].send_signal(sig)
        self.procs[name].wait()

    def restart_process(self, name: str) -> subprocess.Popen:
        """Restart a killed node process; the plant and the controller get the run's key again (the
        rebind handshake: a process the graph did not start is never bound)."""
        p = self.start_process(name)
        self.killed.discard(name)
        return p

    def _stop_processes(self) -> None:
        stop_processes(self.procs)
