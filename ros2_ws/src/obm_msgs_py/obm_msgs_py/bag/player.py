"""Replay a bag's topics with their recorded timing (``obm bag play``, as ``ros2 bag play``).

Two parts:

* :func:`playback` — ROS-free: the order and the due times of what a replay publishes (messages in
  log-time order, /clock ticks, loops) for a speed factor; plain arithmetic on the recorded log
  times, so it is tested without ROS and without a clock.
* :func:`play` — rclpy publishers that send each event when it is due: messages as the recorded
  serialized bytes (no re-encoding) with the graph's publisher QoS (the recorded offered QoS for
  other topics), and /clock (``rosgraph_msgs/msg/Clock``, the ROS clock QoS) only when asked.

Handshakes instead of sleeps: nothing is published before every replayed topic (and /clock, when
published) has ``subscribers`` matched subscriptions, and each loop ends only when every matched
subscriber has acknowledged every reliable message (``wait_for_all_acked``), else
:class:`PlaybackError` names the topic.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator

from ..errors import RunFailed, UsageError

__all__ = ["ACK_WINDOW", "ClockEvent", "MessageEvent", "PlaybackError", "check_rate", "play", "playback"]

ACK_WINDOW = 100      # as fast as possible: wait for the acknowledgements every this many messages
_STEP = 0.1           # s: longest single sleep while pacing (a stop request is seen within it)


class PlaybackError(RunFailed):
    """A replay that cannot deliver (no matched subscriber, messages not acknowledged)."""


@dataclass(frozen=True)
class MessageEvent:
    due: float | None       # s after the start of the replay (None: as fast as possible)
    loop: int               # 0, 1, ... (``loops`` > 1)
    stamp_ns: int           # the message's log time
    message: Any            # what the message source yielded (a BagMessage)


@dataclass(frozen=True)
class ClockEvent:
    due: float | None
    loop: int
    stamp_ns: int           # the /clock value: the playback time


def playback(messages: Callable[[], Iterable[Any]], *, rate: float | None = 1.0, loops: int | None = 1,
             clock: bool | float = False) -> Iterator[MessageEvent | ClockEvent]:
    """What a replay publishes, in order, with the time each event is due.

    Parameters
    ----------
    messages
        Called once per loop; returns the messages in log-time order (objects with ``log_time_ns``).
    rate
        Speed factor: a message logged ``dt`` s after the first is due ``dt / rate`` s after the
        start of its loop; None = as fast as possible (every ``due`` is None).
    loops
        Passes over the bag (None = until the caller stops). A loop starts when the previous one
        ends: loop ``k`` is due ``k * D / rate`` s after the start, D = last minus first log time.
    clock
        False: no /clock. True: a /clock tick carrying a message's log time right before the first
        message of each new log time (a node on sim time never sees data from its future). A
        frequency ``hz`` [1/s]: ticks every ``rate / hz`` s of bag time (``hz`` per second of
        wall time, as ``ros2 bag play --clock hz``; every ``1 / hz`` s of bag time when ``rate`` is
        None) from the first log time up to the last, each before the messages logged at or after it.
    """
    check_rate(rate)
    if clock is not True and clock is not False and not clock > 0:
        raise UsageError(f"--clock {clock:g}: a positive frequency [Hz]")
    period_ns = None
    if clock is not True and clock is not False:
        period_ns = max(1, round((rate if rate is not None else 1.0) / float(clock) * 1e9))
    return _events(messages, rate, loops, clock is True, period_ns)


def check_rate(rate: float | None) -> None:
    if rate is not None and not rate > 0:
        raise UsageError(f"--rate {rate:g}: a positive speed factor or 'max'")


def _events(messages, rate, loops, clock_per_message: bool, period_ns: int | None):
    offset = 0.0          # s: when the current loop starts
    loop = 0
    while loops is None or loop < loops:
        t0 = last = tick = None
        for msg in messages():
            t = int(msg.log_time_ns)
            if t0 is None:
                t0 = tick = t
            elif t < last:
                raise ValueError(f"messages are not in log-time order ({t} ns after {last} ns)")
            due = None if rate is None else offset + (t - t0) * 1e-9 / rate
            if clock_per_message and t != last:
                yield ClockEvent(due, loop, t)
            elif period_ns is not None:
                while tick <= t:
                    yield ClockEvent(None if rate is None else offset + (tick - t0) * 1e-9 / rate, loop, tick)
                    tick += period_ns
            yield MessageEvent(due, loop, t, msg)
            last = t
        if t0 is None:              # nothing to play (an empty bag, or no message on the topics)
            return
        if rate is not None:
            offset += (last - t0) * 1e-9 / rate
        loop += 1


def play(*, bag, rate: float | None = 1.0, topics: Iterable[str] | None = None, clock: bool | float = False,
         loops: int | None = 1, subscribers: int = 1, match_timeout: float = 10.0, ack_timeout: float = 10.0,
         node=None, context=None, domain_id: int | None = None,
         should_stop: Callable[[], bool] | None = None) -> dict:
    """Replay the bag at ``bag`` into the ROS graph; returns what was sent.

    Parameters
    ----------
    bag
        The .mcap file.
    rate, loops, clock
        As :func:`playback`.
    topics
        Topics to replay (default: every recorded topic but /clock).
    subscribers
        Matched subscriptions every replayed topic (and /clock with ``clock``) needs before the
        first message (0: do not wait, acknowledgements included).
    match_timeout, ack_timeout
        Seconds to wait for the subscribers, and for their acknowledgements, before
        :class:`PlaybackError`.
    node, context, domain_id
        Publish from ``node``; else from a new node in ``context``; else in a new Context on
        ``domain_id`` (default ``ROS_DOMAIN_ID``, LOCALHOST discovery unless the environment says
        otherwise), shut down at the end.
    should_stop
        Polled between messages and while pacing; True ends the replay early (``stopped``).

    Returns
    -------
    dict
        ``published`` {topic: messages}, ``clock`` (/clock messages), ``delivered`` {reliable
        topic: messages acknowledged by every matched subscriber}, ``subscribers`` {topic: matched
        subscriptions at the start}, ``loops`` (passes completed), ``stopped`` (bool).
    """
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from .. import convert
    from .. import topics as obm_topics
    from ..qos import publisher_qos, qos_profiles_from_yaml
    from .reader import BagReader

    stop = should_stop or (lambda: False)
    check_rate(rate)
    if loops is not None and loops < 1:
        raise UsageError(f"loops = {loops}: at least one pass (None = until stopped)")
    if subscribers < 0:
        raise UsageError(f"--subscribers {subscribers}: a count of matched subscriptions (0 = do not wait)")
    own_ctx = node is None and context is None
    ctx = node.context if node is not None else context
    if own_ctx:
        from ..network import closed_by_default
        closed_by_default()
        ctx = rclpy.Context()
        did = domain_id if domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
        rclpy.init(context=ctx, domain_id=did)
    own_node = node is None
    result = {"published": {}, "clock": 0, "delivered": {}, "subscribers": {}, "loops": 0, "stopped": False}
    try:
        if own_node:
            node = rclpy.create_node(f"obm_bag_play_{os.getpid()}", context=ctx)
        with BagReader(bag) as reader:
            info = reader.topics
            names = list(topics) if topics else [n for n in info if n != obm_topics.CLOCK]
            missing = [n for n in names if n not in info]
            if missing:
                raise UsageError(f"topics not in {bag}: {', '.join(missing)}; recorded: {', '.join(info) or 'none'}")
            events = playback(lambda: reader.messages(names, decode=False), rate=rate, loops=loops, clock=clock)
            if clock is not False and obm_topics.CLOCK in names:
                raise UsageError("--clock publishes /clock; leave the recorded /clock out of --topics")
            pubs, reliable = {}, []
            for n in names:
                if n in obm_topics.TOPICS:
                    qos = publisher_qos(n)
                else:
                    try:
                        recorded = qos_profiles_from_yaml(info[n].offered_qos_profiles)
                    except (ValueError, KeyError, TypeError):
                        recorded = []
                    qos = recorded[0] if recorded else QoSProfile(depth=10)
                try:
                    cls = obm_topics.message_class(info[n].type)
                except LookupError as exc:
                    raise UsageError(f"{n}: {exc}") from None
                pubs[n] = node.create_publisher(cls, n, qos)
                if qos.reliability == ReliabilityPolicy.RELIABLE:
                    reliable.append(n)
            clock_pub = None
            if clock is not False:
                spec = obm_topics.TOPICS[obm_topics.CLOCK]
                clock_pub = node.create_publisher(spec.msg_class, obm_topics.CLOCK, publisher_qos(obm_topics.CLOCK))
            waited = dict(pubs, **({obm_topics.CLOCK: clock_pub} if clock_pub is not None else {}))
            _wait_matched(waited, subscribers, match_timeout, stop, ctx.get_domain_id())
            result["subscribers"] = {n: p.get_subscription_count() for n, p in waited.items()}
            published = result["published"]

            def acked() -> None:
                if subscribers == 0:
                    return
                for n in reliable:
                    if published.get(n) and not pubs[n].wait_for_all_acked(Duration(seconds=ack_timeout)):
                        raise PlaybackError(f"{n}: the subscribers did not acknowledge {published[n]} messages "
                                            f"within {ack_timeout:g} s")

            start = time.monotonic()
            sent, loop = 0, 0
            for ev in events:
                if ev.loop != loop:                   # a loop ended: everything of it delivered
                    acked()
                    loop, result["loops"] = ev.loop, ev.loop
                if ev.due is not None and not _wait_until(start + ev.due, stop):
                    result["stopped"] = True
                    break
                if stop():
                    result["stopped"] = True
                    break
                if isinstance(ev, ClockEvent):
                    clock_pub.publish(convert.make_clock(ev.stamp_ns))
                    result["clock"] += 1
                    continue
                if rate is None and sent and sent % ACK_WINDOW == 0:
                    acked()
                pubs[ev.message.topic].publish(ev.message.data)
                published[ev.message.topic] = published.get(ev.message.topic, 0) + 1
                sent += 1
            if sent and not result["stopped"]:
                result["loops"] = loop + 1
            acked()
            result["delivered"] = {n: published.get(n, 0) for n in reliable} if subscribers else {}
    finally:
        if own_node and node is not None:
            node.destroy_node()
        if own_ctx:
            ctx.try_shutdown()
    return result


def _wait_until(deadline: float, stop: Callable[[], bool]) -> bool:
    """Sleep until ``time.monotonic()`` reaches ``deadline`` (pacing to the recorded timing, not a
    handshake); False if ``stop()`` became true meanwhile."""
    while True:
        if stop():
            return False
        left = deadline - time.monotonic()
        if left <= 0:
            return True
        time.sleep(min(left, _STEP))


def _wait_matched(pubs: dict, subscribers: int, timeout: float, stop: Callable[[], bool], domain: int) -> None:
    """Block until every publisher has ``subscribers`` matched subscriptions (discovery handshake)."""
    deadline = time.monotonic() + timeout
    while True:
        short = {n: p.get_subscription_count() for n, p in pubs.items() if p.get_subscription_count() < subscribers}
        if not short or stop():
            return
        if time.monotonic() > deadline:
            raise PlaybackError(f"no matched subscriber after {timeout:g} s on "
                                + ", ".join(f"{n} ({c})" for n, c in short.items())
                                + f" (need {subscribers} each; is the consumer running in domain {domain}?)")
        time.sleep(0.01)                          # polling the match count, not a fixed wait
