"""``obm live``: watch and drive the rig live, or replay a bag, in a browser or a Foxglove client.

    obm live [BAG] [--scenario S] [--host H] [--port P] [--http-port P] [--no-page] [--domain-id N]
             [--network localhost|subnet] [--source auto|topics|relay] [--rate X] [--paused]

Without BAG: a live node (its own process) subscribes to the running rig's topics and republishes
them on a Foxglove WebSocket server (foxglove-sdk; subprotocol ``foxglove.sdk.v1``) with their
ros2msg schemas, plus derived channels (arm points in the base and global frames, link errors,
torques as fractions of their limits, realtime health), and serves the dashboard page. With BAG:
the same channels and page replay the bag (play, pause, scrub, rate). LOCALHOST by default (the
WebSocket, the page and the DDS discovery); ``--host 0.0.0.0`` opts out. Ctrl-C stops.
``--source relay`` reads the run's recorder relay instead of the rig's topics (what ``obm rig --live``
starts: the view is then no reader of the loop's per-sample topics; ``obm_control.graph.relay``);
``auto`` (the default) takes the relay when the running rig's recorder offers one (an ``obm rig
--live`` run), else the topics.
"""
from __future__ import annotations

import os
import signal
import sys
import threading

from obm_msgs_py.errors import UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm live"


def ready_lines(view) -> list[str]:
    """What ``obm live`` prints once the server listens (tests and ``obm rig --live`` wait for it)."""
    lines = [f"live        websocket {view.ws_url} (foxglove.sdk.v1), scenario {view.scenario.name} "
             f"({view.scenario.problem})"]
    if view.page_url:
        lines.append(f"dashboard   {view.page_url}")
    return lines


def run(*, bag=None, scenario=None, host: str = "127.0.0.1", port: int = 8765, http_port: int | None = 8766,
        domain_id=None, network=None, rate: float = 1.0, paused: bool = False, stop: threading.Event | None = None,
        on_ready=None, nice: int = 0, source: str = "auto") -> dict:
    """Serve until ``stop`` is set (or SIGINT/SIGTERM when run from the command line); returns the
    message counts per topic. ``on_ready(view)`` is called once the server listens; ``nice``: raise
    this process's niceness by that much first (the command's default 10: under CPU contention the
    live view waits, not the rig); ``source``: ``topics`` or ``relay`` (:class:`LiveOptions`)."""
    if nice:
        os.nice(nice)
    from obm_control.live.server import LiveNode, LiveOptions
    if not rate > 0:
        raise UsageError(f"--rate {rate:g}: must be > 0")
    if source not in ("auto", "topics", "relay"):
        raise UsageError(f"--source {source!r}: allowed: auto, topics, relay")
    opts = LiveOptions(host=host, port=port, http_port=http_port, scenario=scenario, source=source)
    stop = stop or threading.Event()
    if bag is not None:
        from obm_control.live.replay import Replay
        player = Replay(bag, opts, rate=rate, start_paused=paused)
        try:
            if on_ready:
                on_ready(player.view)
            player.start()
            stop.wait()
        finally:
            player.close()
        return {"mode": "replay", "counts": dict(player.view.feed.counts)}
    import rclpy

    from obm_msgs_py.network import closed_by_default
    closed_by_default(network)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id if domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "0")))
    live = None
    try:
        live = LiveNode(ctx, opts)
        if on_ready:
            on_ready(live.view)
        live.spin(stop)
        return {"mode": "live", "counts": dict(live.view.feed.counts)}
    finally:
        if live is not None:
            live.close()
        ctx.try_shutdown()


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("bag", nargs="?", default=None, help="replay this MCAP bag instead of the running rig")
    ap.add_argument("--scenario", metavar="S", help="the running rig's scenario (its problem, payload, torque "
                    "limits for the derived channels; default: the one the running plant_node loaded, else "
                    "the default scenario); a bag carries its own")
    ap.add_argument("--host", default="127.0.0.1",
                    help="address to listen on (default 127.0.0.1; 0.0.0.0 opens it to the network)")
    ap.add_argument("--port", type=int, default=8765, help="WebSocket port (default 8765; 0: any free port)")
    ap.add_argument("--http-port", type=int, default=8766, help="dashboard page port (default 8766; 0: any free)")
    ap.add_argument("--no-page", action="store_true", help="no dashboard page, the WebSocket server only")
    flags.add_domain_id(ap)
    ap.add_argument("--network", choices=("localhost", "subnet"),
                    help="DDS discovery range (default: LOCALHOST unless ROS_AUTOMATIC_DISCOVERY_RANGE is set)")
    ap.add_argument("--source", choices=("auto", "topics", "relay"), default="auto",
                    help="relay: read the batches an 'obm rig --live' run's recorder relays (no reader on the "
                         "loop's topics); topics: subscribe to the rig's topics; auto (default): the relay if the "
                         "running rig's recorder offers one, else the topics")
    ap.add_argument("--rate", type=float, default=1.0, help="replay rate (x recorded time, default 1)")
    ap.add_argument("--paused", action="store_true", help="replay: start paused")
    ap.add_argument("--nice", type=int, default=10, metavar="N",
                    help="run at niceness +N (default 10: the rig's threads go first when the CPU is short; 0 = as is)")
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    flags.check_common(args)
    for flag, p in (("--port", args.port), ("--http-port", args.http_port)):
        if not 0 <= p <= 65535:
            raise UsageError(f"{flag} {p}: must be 0..65535")
    if not 0 <= args.nice <= 19:
        raise UsageError(f"--nice {args.nice}: must be 0..19")
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())

    def ready(view):
        print("\n".join(ready_lines(view)), flush=True)

    res = run(bag=args.bag, scenario=args.scenario, host=args.host, port=args.port,
              http_port=None if args.no_page else args.http_port, domain_id=args.domain_id, network=args.network,
              rate=args.rate, paused=args.paused, stop=stop, on_ready=ready, nice=args.nice, source=args.source)
    print("messages    " + (", ".join(f"{k} {v}" for k, v in sorted(res["counts"].items())) or "none"), flush=True)
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
