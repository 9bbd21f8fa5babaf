"""The live view's cost to a realtime rig: command latency p99 and CPU with and without ``obm live``
and its WebSocket clients (issue: the live server adds <= 10 % to either and sustains the full rate).

    python -m obm_control.bench.live [--duration S] [--repeats N] [--clients K] [--realtime-priority P]
                                     [--subscriber live|bare] [--topics T,...] [--source relay|topics]
                                     [--latencies FILE.npz] [--quick] [--json]
    python -m obm_control.bench.live --pool FILE.npz [FILE.npz ...]

``bench(duration=10.0, repeats=3, clients=2, quick=False, subscriber="live", topics=None,
realtime_priority=0, source="relay", latencies=None) -> dict``:
alternating realtime 100 Hz runs of the default scenario (single process, this process), ``repeats``
without and ``repeats`` with the live server (its own process, the run waiting for its subscriptions
at start) and ``clients`` Foxglove-protocol clients (their own processes, subscribed to every channel
before the run). quick: one 3 s pair, one client. ``realtime_priority`` > 0: the rig runs SCHED_FIFO
(``obm rig --realtime-priority``, :class:`obm_control.graph.GraphOptions`), as a rig that must keep time
would; the live server and its clients stay SCHED_OTHER at niceness +10. ``source``: what the live
server reads, the run's recorder relay (``relay``, what ``obm rig --live`` does) or the rig's topics
(``topics``, what a standalone ``obm live`` does; :mod:`obm_control.graph.relay`).

``latencies``: a path; every run's per-sample command latencies [µs] are written there (NumPy
``.npz``, arrays ``without_<i>`` and ``with_<i>``, run i of each arm one alternation), so that
several bench processes can be pooled: ``--pool`` prints the pooled statistic below over the runs of
every file given (the alternations of all of them), :func:`pool_files`.

The control ``subscriber="bare"``: instead of the live server, a process (niced +10 like it) that
subscribes to the live server's topics with its QoS and drops the bytes (no WebSocket, no derived
channels, no clients): what one more DDS reader on the rig's topics costs by itself. ``topics``
(bare only): subscribe to these of them only (default all of
:data:`obm_control.live.channels.RAW_TOPICS`). The live server's and clients' keys are null then
(``live_clients`` 0).

* ``live_duration_s``: each run's length [s];
* ``live_repeats``: runs without and with the live server (as many each);
* ``live_clients``: WebSocket clients in each run with the live server;
* ``live_realtime_priority``: the rig's SCHED_FIFO priority (0: the default policy);
* ``live_latency_p99_overhead_pct``: 100 (median p99 with / median p99 without − 1) [%]; null (as
  the other figures below) when the runs measured no command latency;
* ``live_latency_p99_us_without``: command latency p99 of the runs without (dict: min, median, max) [µs];
* ``live_latency_p99_us_with``: the same with the live server and its clients [µs];
* ``live_latency_p99_pooled_overhead_pct``: 100 (p99 with / p99 without − 1) [%], each p99 that of every
  run's samples pooled (a 10 s run's own p99 is its tenth-worst sample and spreads several-fold between
  runs of one configuration; the pooled p99 of 15 runs is the 150th-worst of 15,000); null like the
  overhead above;
* ``live_latency_p99_pooled_overhead_ci90_pct``: a 90 % interval of that (dict: lo, hi) [%]: the runs of
  each arm resampled with replacement (a cluster bootstrap, 2000 draws, seed 0: between-run spread is
  most of the uncertainty, so runs, not samples, are the unit; one run per arm gives lo = hi); null likewise;
* ``live_latency_p99_pooled_overhead_ci90_paired_pct``: the same interval with the alternations resampled
  (run i without and run i with together: the host's speed, which drifts by up to 3× within minutes,
  moves both runs of a pair and leaves their ratio); null likewise;
* ``live_latency_p99_pooled_us_without``: the pooled p99 of the runs without [µs]; null likewise;
* ``live_latency_p99_pooled_us_with``: the pooled p99 of the runs with [µs]; null likewise;
* ``live_overruns_without``: overruns of the runs without (dict: min, median, max);
* ``live_overruns_with``: the same with;
* ``live_server_cpu_pct``: the live server's CPU time over the run's wall time (dict) [% of one core];
  null with the bare subscriber (as the three below);
* ``live_server_cpu_over_rig_pct``: that over the rig process's own CPU time in the same run (dict) [%];
  null likewise;
* ``live_client_cpu_pct``: each client's CPU time over the run's wall time (dict over every client of
  every run) [% of one core]; null likewise;
* ``live_client_rate_hz``: /obm/joint_states messages per second each client received, between its
  first and last (dict over every client of every run: min, median, max) [Hz]; null likewise;
* ``live_client_samples_fraction``: per client, messages received over the samples the bag recorded
  (dict: min, median, max); null likewise.
"""
from __future__ import annotations

import json
import os
import resource
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .common import missing_module, ros_domain, ros_graph_lock, section_main, all_null

PROG = "python -m obm_control.bench.live"


def _spread(values) -> dict | None:
    values = [v for v in values if v is not None]
    if not values:
        return None
    return {"min": min(values), "median": statistics.median(values), "max": max(values)}


def _cpu_s(pid: int) -> float:
    """utime + stime of a process [s] (/proc/<pid>/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _start_helper(args: list[str], ready: str, what: str) -> subprocess.Popen:
    """This module as a helper process (niced +10, like the live server) once it prints ``ready``."""
    p = subprocess.Popen([sys.executable, "-m", "obm_control.bench.live", *args],
                         stdout=subprocess.PIPE, text=True, preexec_fn=lambda: os.nice(10))
    line = p.stdout.readline()
    if not line.startswith(ready):
        p.kill()
        raise RuntimeError(f"{what} did not start: {line!r}")
    return p


def _start_client(url: str) -> subprocess.Popen:
    return _start_helper(["--client", url], "subscribed", "the WebSocket client")


def _stop_client(p: subprocess.Popen) -> dict:
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=30)
    return json.loads(out.strip().splitlines()[-1])


def _bare_topics(topics) -> list[str]:
    from ..live.channels import RAW_TOPICS
    if not topics:
        return list(RAW_TOPICS)
    unknown = [t for t in topics if t not in RAW_TOPICS]
    if unknown:
        from obm_msgs_py.errors import UsageError
        raise UsageError(f"--topics {','.join(unknown)}: not the live server's; allowed: {', '.join(RAW_TOPICS)}")
    return list(topics)


def bare_subscriber(domain: int, topics: list[str]) -> int:
    """The control: subscribe (raw, the live node's QoS) to ``topics``, print ``ready``, count until SIGINT
    and print the count as one JSON line."""
    import threading

    import rclpy
    from rclpy.node import Node

    from obm_msgs_py import qos
    from obm_msgs_py import topics as tp
    from obm_msgs_py.nodeutil import make_executor
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = Node("bench_bare_subscriber", context=ctx)
    n = [0]
    subs = [node.create_subscription(tp.TOPICS[t].msg_class, t, lambda _d: n.__setitem__(0, n[0] + 1),
                                     qos.subscription_qos(t), raw=True) for t in topics]
    executor = make_executor("events", ctx)
    executor.add_node(node)
    print("ready", flush=True)
    try:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.2)
    finally:
        executor.shutdown()
        for sub in subs:
            node.destroy_subscription(sub)
        node.destroy_node()
        ctx.try_shutdown()
    print(json.dumps({"messages": n[0]}), flush=True)
    return 0


def _start_bare(domain: int, topics: list[str]) -> subprocess.Popen:
    return _start_helper(["--bare-subscriber", str(domain), ",".join(topics)], "ready", "the bare subscriber")


def pooled_p99_overhead(without, with_, *, draws: int = 2000, seed: int = 0) -> dict | None:
    """The p99 of each arm's pooled per-sample latencies (``without``, ``with_``: one array per run [µs]),
    the overhead 100 (p99 with / p99 without − 1) [%] and its 90 % cluster-bootstrap interval ``ci90_pct``
    {lo, hi} (runs resampled with replacement within each arm); with as many runs in each arm (run i of
    each arm one alternation), also ``ci90_paired_pct``: the interval with the alternations resampled (pair
    i's two runs together). None when an arm has no sample."""
    import numpy as np
    without = [np.asarray(v, float) for v in without if len(v)]
    with_ = [np.asarray(v, float) for v in with_ if len(v)]
    if not (without and with_):
        return None
    p99 = lambda runs: float(np.percentile(np.concatenate(runs), 99))     # noqa: E731
    p0, p1 = p99(without), p99(with_)
    rng = np.random.default_rng(seed)
    boot = [100.0 * (p99([with_[i] for i in rng.integers(len(with_), size=len(with_))])
                     / p99([without[i] for i in rng.integers(len(without), size=len(without))]) - 1.0)
            for _ in range(draws)]
    lo, hi = np.percentile(boot, [5, 95])
    out = {"without": p0, "with": p1, "overhead_pct": 100.0 * (p1 / p0 - 1.0), "ci90_pct": {"lo": float(lo), "hi": float(hi)}}
    if len(without) == len(with_):
        # the runs alternate (without, with): resample *pairs*, so that a drift of the host's speed, which
        # moves both runs of a pair, stays out of the ratio (between-pair spread is most of the other one)
        n = len(without)
        idx = [rng.integers(n, size=n) for _ in range(draws)]
        paired = [100.0 * (p99([with_[i] for i in ix]) / p99([without[i] for i in ix]) - 1.0) for ix in idx]
        lo, hi = np.percentile(paired, [5, 95])
        out["ci90_paired_pct"] = {"lo": float(lo), "hi": float(hi)}
    return out


def save_latencies(path, without, with_) -> None:
    """Every run's latencies (one array per run [µs]) as ``without_<i>`` / ``with_<i>`` in an .npz."""
    import numpy as np
    arrays = {f"without_{i}": np.asarray(v, float) for i, v in enumerate(without)}
    arrays.update({f"with_{i}": np.asarray(v, float) for i, v in enumerate(with_)})
    np.savez_compressed(path, **arrays)


def pool_files(paths) -> dict | None:
    """:func:`pooled_p99_overhead` over the runs of several ``--latencies`` files together (each
    file's alternations kept as pairs), with ``runs`` the runs per arm."""
    import numpy as np
    without, with_ = [], []
    for path in paths:
        with np.load(path) as z:
            n = sum(1 for k in z.files if k.startswith("without_"))
            if n != sum(1 for k in z.files if k.startswith("with_")):
                raise ValueError(f"{path}: the arms have different run counts, not a --latencies file")
            without += [z[f"without_{i}"] for i in range(n)]
            with_ += [z[f"with_{i}"] for i in range(n)]
    out = pooled_p99_overhead(without, with_)
    if out is not None:
        out["runs"] = len(without)
    return out


def one_run(tmp: Path, name: str, duration: float, live: bool, clients: int, bare: list[str] | None = None,
            realtime_priority: int = 0, source: str = "relay") -> dict:
    """One realtime run (this process), with or without the live server and ``clients`` clients (or,
    ``bare``: with the bare subscriber to these topics instead); ``latencies``: every answered sample's
    command latency [µs] (the plant's ``latency_trace``)."""
    import numpy as np
    from ..graph import run_graph
    from ..live.launch import LiveProcess
    from ..live.server import start_conditions
    domain = int(ros_domain())
    proc, cl, extra, sub = None, [], {}, None
    try:
        if live and bare is not None:
            sub = _start_bare(domain, bare)
            subs, _ = start_conditions(1, "realtime")
            extra = {"require_subscribers": {t: n for t, n in subs.items() if t in bare}}
        elif live:
            proc = LiveProcess(domain_id=domain, port=0, http_port=None, echo=None, source=source)
            url = proc.lines[0].split()[2]
            cl = [_start_client(url) for _ in range(clients)]
            extra = proc.graph_options(mode="realtime")
            cpu0 = _cpu_s(proc.proc.pid)
            client_cpu0 = [_cpu_s(c.pid) for c in cl]
        r0 = resource.getrusage(resource.RUSAGE_SELF)
        w0 = time.monotonic()
        trace = tmp / f"{name}-latency.npy"
        node_params = {**extra.pop("node_params", {})}
        node_params["plant_node"] = {**node_params.get("plant_node", {}), "latency_trace": str(trace)}
        with ros_graph_lock():
            m = run_graph(mode="realtime", duration=duration, bag=str(tmp / f"{name}.mcap"), domain_id=domain,
                          node_params=node_params, realtime_priority=realtime_priority, **extra)
        wall = time.monotonic() - w0
        r1 = resource.getrusage(resource.RUSAGE_SELF)
        out = {"p99": m["latency_us"]["p99"], "overruns": m["overruns"], "recorded": m["message_counts"]["/obm/joint_states"],
               "rig_cpu_s": (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), "wall_s": wall,
               "latencies": np.load(trace) if trace.is_file() else np.zeros(0)}
        if sub is not None:
            sub.send_signal(signal.SIGINT)
            last = (sub.communicate(timeout=30)[0] or "").strip().splitlines()[-1:]
            if not (last and last[0].startswith("{") and json.loads(last[0])["messages"] > 0):
                raise RuntimeError("the bare subscriber received no message")   # it would have measured nothing
        if live and bare is None:
            out["live_cpu_s"] = _cpu_s(proc.proc.pid) - cpu0
            out["client_cpu_s"] = [_cpu_s(c.pid) - c0 for c, c0 in zip(cl, client_cpu0)]
            out["clients"] = [_stop_client(c) for c in cl]
            cl = []
        return out
    finally:
        for c in cl:
            c.kill()
        if proc is not None:
            proc.stop()
        if sub is not None and sub.poll() is None:
            sub.kill()
            sub.wait()


def bench(duration: float = 10.0, repeats: int = 3, clients: int = 2, quick: bool = False,
          subscriber: str = "live", topics=None, realtime_priority: int = 0, source: str = "relay",
          latencies=None) -> dict:
    reason = missing_module("rclpy", "foxglove", "websockets")
    if reason:
        return all_null(__doc__, reason)
    if subscriber not in ("live", "bare"):
        from obm_msgs_py.errors import UsageError
        raise UsageError(f"--subscriber {subscriber}: allowed: live, bare")
    if source not in ("relay", "topics"):
        from obm_msgs_py.errors import UsageError
        raise UsageError(f"--source {source}: allowed: relay, topics")
    if not 0 <= int(realtime_priority) <= 98:
        from obm_msgs_py.errors import UsageError
        raise UsageError(f"--realtime-priority {realtime_priority}: allowed: 0 (the default policy) .. 98")
    bare = _bare_topics(topics) if subscriber == "bare" else None
    if quick:
        duration, repeats, clients = 3.0, 1, 1
    if bare is not None:
        clients = 0
    without, with_ = [], []
    with tempfile.TemporaryDirectory(prefix="obm-bench-live-") as d:
        for i in range(repeats):
            without.append(one_run(Path(d), f"without-{i}", duration, False, clients, None, realtime_priority))
            with_.append(one_run(Path(d), f"with-{i}", duration, True, clients, bare, realtime_priority, source))
    p_without = _spread(r["p99"] for r in without)
    p_with = _spread(r["p99"] for r in with_)
    overhead = None if not (p_without and p_with) else 100.0 * (p_with["median"] / p_without["median"] - 1.0)
    pooled = pooled_p99_overhead([r["latencies"] for r in without], [r["latencies"] for r in with_])
    if latencies:
        save_latencies(latencies, [r["latencies"] for r in without], [r["latencies"] for r in with_])
    rates, fractions = [], []
    for r in with_:
        for c in r.get("clients", ()):
            rates.append(c["rate_hz"])
            fractions.append(c["counts"].get("/obm/joint_states", 0) / r["recorded"])
    out = {"live_duration_s": duration, "live_repeats": repeats, "live_clients": clients,
            "live_realtime_priority": realtime_priority,
            "live_latency_p99_overhead_pct": overhead,
            "live_latency_p99_us_without": p_without, "live_latency_p99_us_with": p_with,
            "live_latency_p99_pooled_overhead_pct": pooled and pooled["overhead_pct"],
            "live_latency_p99_pooled_overhead_ci90_pct": pooled and pooled["ci90_pct"],
            "live_latency_p99_pooled_overhead_ci90_paired_pct": pooled and pooled.get("ci90_paired_pct"),
            "live_latency_p99_pooled_us_without": pooled and pooled["without"],
            "live_latency_p99_pooled_us_with": pooled and pooled["with"],
            "live_overruns_without": _spread(r["overruns"] for r in without),
            "live_overruns_with": _spread(r["overruns"] for r in with_),
            "live_server_cpu_pct": _spread(100.0 * r["live_cpu_s"] / r["wall_s"] for r in with_ if "live_cpu_s" in r),
            "live_server_cpu_over_rig_pct": _spread(100.0 * r["live_cpu_s"] / r["rig_cpu_s"] for r in with_
                                                    if "live_cpu_s" in r),
            "live_client_cpu_pct": _spread(100.0 * c / r["wall_s"] for r in with_ for c in r.get("client_cpu_s", ())),
            "live_client_rate_hz": _spread(rates), "live_client_samples_fraction": _spread(fractions)}
    reasons = {k: ("the bare-subscriber control has no live server or client" if bare is not None and
                   (k.startswith("live_server") or k.startswith("live_client")) else
                   "no run measured it (no command answered its own sample, or no client message)")
               for k, v in out.items() if v is None}
    if reasons:
        out["null_reasons"] = reasons
    return out


def client(url: str) -> int:
    """A Foxglove-protocol client subscribed to every channel; prints ``subscribed`` once the server has
    handled the subscription (a service round trip), and after SIGINT, once 0.2 s pass without a message
    (a client that lags still reads what is queued for it), one JSON line: the messages per topic and the
    /obm/joint_states rate between its first and last message."""
    import struct

    from websockets.sync.client import connect
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    counts, topic_of, first_last = {}, {}, [None, None]
    with connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        channels, services = {}, {}
        while not (channels and "/obm/live/record" in services):
            m = json.loads(ws.recv(timeout=30))
            if m["op"] == "advertise":
                channels.update({c["id"]: c["topic"] for c in m["channels"]})
            elif m["op"] == "advertiseServices":
                services.update({s["name"]: s["id"] for s in m["services"]})
        topic_of.update(channels)
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": i, "channelId": i} for i in channels]}))
        ws.send(struct.pack("<BIII", 2, services["/obm/live/record"], 1, 4) + b'json{"action": "status"}')
        answered = False
        while True:
            try:
                m = ws.recv(timeout=0.2)
            except TimeoutError:
                if stop:            # stopped (after the run) and 0.2 s without a message: all delivered
                    break
                continue
            if isinstance(m, str):
                continue
            if m[0] == 3 and not answered:
                answered = True
                print("subscribed", flush=True)
            elif m[0] == 1:
                topic = topic_of.get(struct.unpack_from("<I", m, 1)[0])
                counts[topic] = counts.get(topic, 0) + 1
                if topic == "/obm/joint_states":
                    now = time.monotonic()
                    first_last[0] = first_last[0] or now
                    first_last[1] = now
    n = counts.get("/obm/joint_states", 0)
    rate = (n - 1) / (first_last[1] - first_last[0]) if n > 1 and first_last[1] > first_last[0] else None
    print(json.dumps({"counts": counts, "rate_hz": rate}), flush=True)
    return 0


def _arguments(ap) -> None:
    ap.add_argument("--duration", type=float, default=10.0, help="each realtime run [s] (default 10)")
    ap.add_argument("--repeats", type=int, default=3, help="runs without and with the live server (default 3)")
    ap.add_argument("--clients", type=int, default=2, help="WebSocket clients in the runs with (default 2)")
    ap.add_argument("--subscriber", choices=("live", "bare"), default="live",
                    help="what listens in the runs with: the live server (default) or the bare-subscriber control")
    ap.add_argument("--topics", metavar="T,...", help="--subscriber bare: these of the live server's topics only")
    ap.add_argument("--realtime-priority", type=int, default=0, metavar="P",
                    help="the rig's SCHED_FIFO priority 1..98 (default 0: the default policy)")
    ap.add_argument("--source", choices=("relay", "topics"), default="relay",
                    help="what the live server reads: the recorder's relay (default, as obm rig --live) or the rig's topics")
    ap.add_argument("--latencies", metavar="FILE.npz", help="write every run's command latencies there (for --pool)")
    ap.add_argument("--client", metavar="URL", help=argparse_suppress())


def argparse_suppress():
    import argparse
    return argparse.SUPPRESS


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--client"]:
        return client(argv[1])
    if argv[:1] == ["--bare-subscriber"]:
        return bare_subscriber(int(argv[1]), argv[2].split(","))
    if argv[:1] == ["--pool"]:
        if len(argv) < 2:
            print(f"{PROG} --pool: give one or more --latencies files", file=sys.stderr)
            return 2
        try:
            print(json.dumps(pool_files(argv[1:]), indent=1))
        except (OSError, ValueError, KeyError) as exc:      # a missing or foreign file: one line, no traceback
            print(f"{PROG} --pool: {exc}", file=sys.stderr)
            return 2
        return 0
    from ..cli.args import run_main
    return run_main(lambda a: section_main(PROG, __doc__, bench, a, _arguments, _kwargs), argv, prog=PROG)


def _kwargs(a) -> dict:
    return {"duration": a.duration, "repeats": a.repeats, "clients": a.clients, "subscriber": a.subscriber,
            "topics": a.topics.split(",") if a.topics else None, "realtime_priority": a.realtime_priority,
            "source": a.source, "latencies": a.latencies}


if __name__ == "__main__":
    sys.exit(main())
