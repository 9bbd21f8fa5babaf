#!/usr/bin/env python3
"""Republish recorded topics with their recorded timing, and /clock, e.g. to re-run a node on them.

    scripts/replay_bag.py BAG [--rate X|max] [--topics T ...] [--domain-id N] [--no-clock]
                          [--subscribers N] [--match-timeout S]

Messages are published as the serialized bytes recorded (no re-encoding) with the publisher QoS of
the graph; /clock carries each message's log time, so nodes with use_sim_time follow the bag.
Nothing is published before every topic has a matched subscriber, and the run ends only when every
subscriber has acknowledged every reliable message (else a one-line error, exit status 2).
"""
from __future__ import annotations

import argparse
import os
import sys
import time


class ReplayError(RuntimeError):
    """A replay that cannot deliver (no subscriber matched, messages not acknowledged)."""


ACK_WINDOW = 100     # as-fast-as-possible replay: wait for the acknowledgements every this many messages


def replay(bag_path, *, rate: float | None = 1.0, topic_names=None, domain_id=None, clock: bool = True,
           context=None, subscribers: int = 1, match_timeout: float = 10.0, ack_timeout: float = 10.0,
           stats: dict | None = None) -> dict:
    """Replay a bag; returns messages published per topic.

    Handshakes instead of sleeps: before the first message every replayed topic must have
    ``subscribers`` matched subscriptions (else :class:`ReplayError` after ``match_timeout``); at the
    end (and every :data:`ACK_WINDOW` messages when ``rate`` is None, i.e. as fast as possible) every
    reliable publisher waits until all matched subscribers have acknowledged what it sent
    (``wait_for_all_acked``), so a message is either delivered to the subscribers' queues or the
    replay fails naming the topic. ``stats`` (a dict) receives ``published``, ``delivered`` and
    ``subscribers`` per topic.
    """
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import ReliabilityPolicy

    from obm_msgs_py import convert, topics
    from obm_msgs_py.bag import BagReader
    from obm_msgs_py.qos import publisher_qos

    if rate is not None and not rate > 0:
        raise ValueError("--rate must be positive (or 'max')")
    own = context is None
    ctx = context or rclpy.Context()
    if own:
        from obm_msgs_py.network import closed_by_default
        closed_by_default()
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
            reliable = [n for n in names if n not in topics.TOPICS
                        or publisher_qos(n).reliability == ReliabilityPolicy.RELIABLE]
            clock_pub = node.create_publisher(topics.message_class(topics.TOPICS[topics.CLOCK].type), topics.CLOCK,
                                              publisher_qos(topics.CLOCK)) if clock else None
            _wait_matched(pubs, subscribers, match_timeout)

            def acked(wait: float) -> None:
                for n in reliable:
                    if counts.get(n) and not pubs[n].wait_for_all_acked(Duration(seconds=wait)):
                        raise ReplayError(f"{n}: the subscribers did not acknowledge {counts[n]} messages "
                                          f"within {wait} s")
            t_bag0 = wall0 = None
            sent = 0
            for rec in bag.messages(names, decode=False):
                if rate is not None:
                    if t_bag0 is None:
                        t_bag0, wall0 = rec.log_time_ns, time.monotonic()
                    delay = wall0 + (rec.log_time_ns - t_bag0) * 1e-9 / rate - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)                    # pacing to the recorded timing, not a handshake
                elif sent and sent % ACK_WINDOW == 0:
                    acked(ack_timeout)
                if clock_pub is not None:
                    clock_pub.publish(convert.make_clock(rec.log_time_ns))
                pubs[rec.topic].publish(bytes(rec.data))
                counts[rec.topic] = counts.get(rec.topic, 0) + 1
                sent += 1
            acked(ack_timeout)
            if stats is not None:
                stats.update(published=dict(counts), subscribers={n: p.get_subscription_count() for n, p in pubs.items()},
                             delivered={n: counts.get(n, 0) for n in reliable})
    finally:
        node.destroy_node()
        if own:
            ctx.try_shutdown()
    return counts


def _wait_matched(pubs: dict, subscribers: int, timeout: float) -> None:
    """Block until every publisher has ``subscribers`` matched subscriptions (discovery handshake)."""
    deadline = time.monotonic() + timeout
    while True:
        short = {n: p.get_subscription_count() for n, p in pubs.items() if p.get_subscription_count() < subscribers}
        if not short:
            return
        if time.monotonic() > deadline:
            raise ReplayError("no matched subscriber after %.1f s on %s (need %d each; is the consumer running "
                              "in domain %s?)" % (timeout, ", ".join(f"{n} ({c})" for n, c in short.items()),
                                                  subscribers, os.environ.get("ROS_DOMAIN_ID", "0")))
        time.sleep(0.01)                                     # polling the match count, not a fixed wait


def _rate(text: str):
    if text == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--rate {text!r}: a positive number or 'max'") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"--rate {text!r}: a positive number or 'max'")
    return value


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bag")
    ap.add_argument("--rate", type=_rate, default=1.0, help="speed factor (2 = twice as fast) or 'max'")
    ap.add_argument("--subscribers", type=int, default=1, help="matched subscribers to wait for per topic")
    ap.add_argument("--match-timeout", type=float, default=10.0, help="wait for the subscribers at most S s")
    ap.add_argument("--topics", nargs="*", help="topics to replay (default: all but /clock)")
    ap.add_argument("--domain-id", type=int)
    ap.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    args = ap.parse_args(argv)
    try:
        stats: dict = {}
        counts = replay(args.bag, rate=args.rate, topic_names=args.topics, domain_id=args.domain_id,
                        clock=not args.no_clock, subscribers=args.subscribers, match_timeout=args.match_timeout,
                        stats=stats)
    except (OSError, ValueError, ReplayError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    print("published " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    print("delivered " + ", ".join(f"{k} {v}" for k, v in stats.get("delivered", {}).items())
          + "  (acknowledged by every matched subscriber)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
