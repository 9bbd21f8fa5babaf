"""``obm rig --live``: the live server (``obm live``) in its own process beside the rig graph, and the
start conditions that make the rig wait until it listens: to the recorder's relay (:mod:`obm_control.graph.relay`, the
default) or to every topic (``source="topics"``, :func:`.server.start_conditions`)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys

from obm_msgs_py.errors import RunFailed

from .server import start_conditions


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the parent dies (a killed rig leaves no live server)."""
    try:
        import ctypes
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)     # PR_SET_PDEATHSIG
    except OSError:
        pass


class LiveProcess:
    """``python -m obm_control.apps.live`` started and waited for (its ready lines); ``stop()`` ends it
    (SIGINT, as Ctrl-C) and returns its last line (the message counts)."""

    def __init__(self, *, scenario=None, domain_id=None, host: str = "127.0.0.1", port: int = 8765,
                 http_port: int | None = 8766, network=None, echo=lambda line: print(line, flush=True),
                 source: str = "relay") -> None:
        self.source = source
        cmd = [sys.executable, "-m", "obm_control.apps.live", "--host", host, "--port", str(port), "--source", source]
        cmd += ["--no-page"] if http_port is None else ["--http-port", str(http_port)]
        cmd += ["--scenario", "" if scenario is None else str(scenario)]      # "": the default, no asking
        if domain_id is not None:
            cmd += ["--domain-id", str(domain_id)]
        if network is not None:
            cmd += ["--network", network]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=dict(os.environ),
                                     preexec_fn=_die_with_parent)
        self.lines: list[str] = []
        want = 1 if http_port is None else 2
        while len(self.lines) < want:
            line = self.proc.stdout.readline()
            if not line:
                code = self.proc.wait()
                raise RunFailed(f"the live server exited before listening (status {code})")
            self.lines.append(line.rstrip("\n"))
            if echo:
                echo(self.lines[-1])

    def graph_options(self, n_live: int = 1, mode: str = "lockstep") -> dict:
        """GraphOptions keywords: the rig waits at start for the live node's subscriptions (relay: the
        recorder relays to ``n_live`` views and waits for their readers)."""
        if self.source == "relay":
            return {"live_relay": n_live}
        subs, node_params = start_conditions(n_live, mode)
        return {"require_subscribers": subs, "node_params": node_params}

    def stop(self, timeout: float = 10.0) -> str:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            out, _ = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        rest = [line for line in (out or "").splitlines() if line.strip()]
        return rest[-1] if rest else ""
