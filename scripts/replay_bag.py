#!/usr/bin/env python3
"""Republish recorded topics with their recorded timing, and /clock, e.g. to re-run a node on them.

    scripts/replay_bag.py BAG [--rate X] [--topics T ...] [--domain-id N] [--no-clock]

Messages are published as the serialized bytes recorded (no re-encoding) with the publisher QoS of
the graph; /clock carries each message's log time, so nodes with use_sim_time follow the bag.
"""
from __future__ import annotations

import argparse
import os
import sys
import time


def replay(bag_path, *, rate: float = 1.0, topic_names=None, domain_id=None, clock: bool = True,
           context=None, settle: float = 0.5) -> dict:
    """Replay a bag; returns messages published per topic."""
    import rclpy

    from obm_msgs_py import convert, topics
    from obm_msgs_py.bag import BagReader
    from obm_msgs_py.qos import publisher_qos

    if rate <= 0:
        raise ValueError("--rate must be positive")
    own = context is None
    ctx = context or rclpy.Context()
    if own:
        rclpy.init(context=ctx, domain_id=domain_id if domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "0")))
    node = rclpy.create_node(f"replay_bag_{os.getpid()}", context=ctx)
    counts: dict[str, int] = {}
    try:
        with BagReader(bag_path) as bag:
            info = bag.topics
            names = list(topic_names) if topic_names else [n for n in info if n != topics.CLOCK]
            missing = [n for n in names if n not in info]
            if missing:
                raise ValueError(f"topics not in the bag: {', '.join(missing)}; recorded: {', '.join(info)}")
            pubs = {n: node.create_publisher(topics.message_class(info[n].type), n,
                                             publisher_qos(n) if n in topics.TOPICS else 10) for n in names}
            clock_pub = node.create_publisher(topics.message_class(topics.TOPICS[topics.CLOCK].type), topics.CLOCK,
                                              publisher_qos(topics.CLOCK)) if clock else None
            time.sleep(settle)                               # discovery
            t_bag0 = wall0 = None
            for rec in bag.messages(names, decode=False):
                if t_bag0 is None:
                    t_bag0, wall0 = rec.log_time_ns, time.monotonic()
                delay = wall0 + (rec.log_time_ns - t_bag0) * 1e-9 / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                if clock_pub is not None:
                    clock_pub.publish(convert.make_clock(rec.log_time_ns))
                pubs[rec.topic].publish(bytes(rec.data))
                counts[rec.topic] = counts.get(rec.topic, 0) + 1
    finally:
        node.destroy_node()
        if own:
            ctx.try_shutdown()
    return counts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bag")
    ap.add_argument("--rate", type=float, default=1.0, help="speed factor (2 = twice as fast)")
    ap.add_argument("--topics", nargs="*", help="topics to replay (default: all but /clock)")
    ap.add_argument("--domain-id", type=int)
    ap.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    args = ap.parse_args(argv)
    try:
        counts = replay(args.bag, rate=args.rate, topic_names=args.topics, domain_id=args.domain_id,
                        clock=not args.no_clock)
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    print("replayed " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
