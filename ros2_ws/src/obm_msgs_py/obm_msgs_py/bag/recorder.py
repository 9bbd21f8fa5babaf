"""Record ROS topics into a bag: raw (serialized) subscriptions on a node feeding a BagWriter."""
from __future__ import annotations

import collections
import functools
import struct
import threading
from typing import Any, Callable, Iterable, Mapping

from ..convert import CdrCanonicalizer, CdrLayoutError, cdr_stamp_ns, has_leading_stamp
from ..qos import recorder_qos
from ..topics import TOPICS, TopicSpec, message_class
from .writer import BagWriter

__all__ = ["BagRecorder"]

_LE_STAMP = struct.Struct("<iI")


def _stamp_ns(data: bytes) -> int:
    """:func:`cdr_stamp_ns` with the little-endian case (every message on this rig) inline."""
    if len(data) >= 12 and data[0] == 0 and data[1] == 1:
        sec, nanosec = _LE_STAMP.unpack_from(data, 4)
        return sec * 1_000_000_000 + nanosec
    return cdr_stamp_ns(data)


class BagRecorder:
    """Subscribe raw (serialized) to topics on ``node`` and write every message to ``writer``.

    :param topics: OBM topic names, :class:`TopicSpec` objects or ``(name, type)`` pairs.
    :param writer: an open :class:`BagWriter` (the recorder does not close it).
    :param clock: clock for ``log_time='clock'`` and for types without a leading stamp;
        default ``node.get_clock()`` (sim time when the node has ``use_sim_time``).
    :param log_time: ``'header'`` — the message's own stamp (header.stamp / Clock.clock), read
        from the CDR bytes; deterministic in lockstep.  ``'clock'`` — receive time on ``clock``
        (what ``ros2 bag record`` does).
    :param publish_time: ``'log'`` — same as the log time (deterministic); ``'source'`` — the
        middleware source timestamp of the sample (what rosbag2 stores as send time).
    :param qos: subscription QoS: None (:func:`recorder_qos`), a QoSProfile, or a callable
        ``name -> QoSProfile``.
    :param offered_qos: what the bag records as ``offered_qos_profiles``: None (the nominal
        publisher profile for OBM topics, ``[]`` for others) or a callable ``name -> QoS arg``.
    :param canonicalize: zero the CDR padding of received bytes before writing
        (:class:`.convert.CdrCanonicalizer`), so that equal messages give equal bags even when
        the publisher's serializer leaves garbage in the padding.  Off by default: bytes are
        written as received, like rosbag2.
    :param deferred: with ``publish_time='log'``, callbacks only queue the bytes and
        :meth:`drain` (called by the owner, e.g. from an idle-time timer) writes them, in arrival
        order; this keeps canonicalisation and writing off a control loop's critical path.
        With ``log_time='clock'`` the log time is still taken on arrival.
    :param polled: with ``deferred``, :meth:`drain` also takes the messages straight from the
        subscriptions (``take``), so that an executor need not dispatch each one (~4 µs a message
        in rclpy's EventsExecutor against ~1.2 µs a take, measured): give the recorder a ``node`` that
        no executor spins. What it takes in one drain is written in the order the middleware received
        it (its reception time stamps). A spun node still works: its callbacks queue as in deferred mode.
        The subscriptions' depth (:data:`obm_msgs_py.qos.RECORDER_DEPTH`) bounds what may wait between
        two drains, as it bounds what may wait for a busy executor.
    :param tap: called as ``tap(topic, data, log_time_ns)`` with every message handed to the writer
        (the bytes as written, also when the bag has stopped on a write error), after the write; a
        live view's relay (``obm_control.graph.relay``). An exception in it is counted in
        :attr:`tap_errors` and logged, never taken for a recording error.
    """

    def __init__(self, node: Any, topics: Iterable[str | TopicSpec | tuple[str, str]],
                 writer: BagWriter, *, clock: Any = None, log_time: str = "header",
                 publish_time: str = "log", qos: Any = None,
                 offered_qos: Callable[[str], Any] | None = None,
                 canonicalize: bool = False, callback_group: Any = None, deferred: bool = False,
                 polled: bool = False, tap: Callable[[str, bytes, int], None] | None = None) -> None:
        if deferred and publish_time != "log":
            raise ValueError("deferred recording needs publish_time='log'")
        if polled and not deferred:
            raise ValueError("polled recording needs deferred=True")
        self._deferred = deferred
        self._polled = polled
        self._tap = tap
        self._queue: collections.deque = collections.deque()
        if log_time not in ("header", "clock"):
            raise ValueError("log_time must be 'header' or 'clock'")
        if publish_time not in ("log", "source"):
            raise ValueError("publish_time must be 'log' or 'source'")
        self._node = node
        self._writer = writer
        self._clock = clock if clock is not None else node.get_clock()
        self._log_time = log_time
        self._publish_time = publish_time
        self._lock = threading.Lock()
        self._counts: dict[str, int] = {}
        self._received: dict[str, int] = {}
        self._errors: dict[str, int] = {}
        self._not_canonical: dict[str, int] = {}
        self.tap_errors: dict[str, int] = {}     # messages the tap raised on, per topic
        self._reasons: dict[str, str] = {}
        self._use_stamp: dict[str, bool] = {}
        self._classes: dict[str, type] = {}
        self._canon = CdrCanonicalizer() if canonicalize else None
        self._subs: list[Any] = []
        self.stop_errors: list[str] = []          # subscriptions that could not be destroyed, and why
        self._sub_by_topic: dict[str, Any] = {}
        for item in topics:
            if isinstance(item, TopicSpec):
                name, type_str = item.name, item.type
            elif isinstance(item, str):
                spec = TOPICS.get(item)
                if spec is None:
                    raise KeyError(f"{item!r} is not an OBM topic; pass (name, type)")
                name, type_str = spec.name, spec.type
            else:
                name, type_str = item
            if name in self._counts:
                continue
            cls = message_class(type_str)
            writer.add_topic(name, type_str, offered_qos(name) if offered_qos else None)
            if qos is None:
                profile = recorder_qos(name)
            elif callable(qos):
                profile = qos(name)
            else:
                profile = qos
            self._counts[name] = 0
            self._received[name] = 0
            self._errors[name] = 0
            self._use_stamp[name] = log_time == "header" and has_leading_stamp(cls)
            self._classes[name] = cls
            # rclpy's EventsExecutor fails ("null argument to internal routine") on callbacks that
            # take the message info, so the info is only asked for when the source time is wanted
            cb = functools.partial(self._on_message, name) if publish_time == "source" \
                else functools.partial(self._on_data, name)
            sub = node.create_subscription(cls, name, cb,
                                           profile, raw=True, callback_group=callback_group)
            self._subs.append(sub)
            self._sub_by_topic[name] = sub

    def _on_data(self, topic: str, data: bytes) -> None:
        if self._deferred:
            stamp = None if self._use_stamp[topic] else {"clock_ns": self._clock.now().nanoseconds}
            self._queue.append((topic, data, stamp))
            return
        self._on_message(topic, data, None)

    def drain(self) -> int:
        """Write the queued messages (deferred mode) and, polled, what the subscriptions hold;
        returns how many were written."""
        n = 0
        while self._queue:
            topic, data, stamp = self._queue.popleft()
            self._on_message(topic, data, stamp)
            n += 1
        if self._polled:
            taken = self._take()
            if taken:
                self._write_taken(taken)
            n += len(taken)
        return n

    def _write_taken(self, taken: list) -> None:
        """What one polled drain took, written as :meth:`_on_message` writes each message (the same
        canonical bytes, log times, counts and reports, the tap after the write), but with one lock
        for the counts and one :meth:`BagWriter.write_many` for the file."""
        good = []
        for _, _, topic, data in taken:
            try:
                good.append((topic, *self._prepare(topic, data, None)))
            except Exception as exc:  # noqa: BLE001 - a bad message must never take the executor down
                self._report(self._errors, topic, f"not recorded: {type(exc).__name__}: {exc}")
        before = self._writer.message_count
        try:
            n = self._writer.write_many(good)
        except Exception:  # noqa: BLE001 - a message the writer refused: the rest alone, each error its own
            n = self._writer.message_count - before         # written before the one that raised
            rest = good[n:]
            good = good[:n]
        else:
            rest = []
        with self._lock:
            for _, _, topic, _ in taken:
                self._received[topic] += 1
            for topic, _, _ in good[:n]:
                self._counts[topic] += 1
        if n < len(good) and self._writer.write_error is not None:   # disk full etc.: counted
            for topic, _, _ in good[n:]:
                self._report(self._errors, topic, f"not recorded: the bag stopped at {self._writer.write_error}")
        for topic, data, log_ns in good:
            self._pass_on(topic, data, log_ns)
        for topic, data, log_ns in rest:
            self._write_one(topic, data, log_ns, log_ns)

    def _prepare(self, topic: str, data: bytes, info: Any) -> tuple[bytes, int]:
        """(the bytes to write, the log time ≥ 0) of a received message: canonical bytes if asked (a
        layout that cannot be walked is written as received and reported), the log time from its
        stamp or the clock (``info['clock_ns']`` when taken on arrival). Raises on a message that
        cannot be recorded (e.g. too short for its stamp)."""
        if self._canon is not None:
            try:
                data = self._canon.canonicalize(data, self._classes[topic], strict=True)
            except CdrLayoutError as exc:     # written as received, like rosbag2; reported
                self._report(self._not_canonical, topic, f"padding not zeroed ({exc})")
        if self._use_stamp[topic]:
            log_ns = _stamp_ns(data)
        else:
            log_ns = info["clock_ns"] if isinstance(info, Mapping) and "clock_ns" in info \
                else self._clock.now().nanoseconds
        return data, max(log_ns, 0)

    def _write_one(self, topic: str, data: bytes, log_ns: int, pub_ns: int) -> None:
        """One message's write, counted and reported, then the tap."""
        try:
            ok = self._writer.write(topic, data, log_ns, pub_ns)
        except Exception as exc:  # noqa: BLE001 - a bad message must never take the executor down
            self._report(self._errors, topic, f"not recorded: {type(exc).__name__}: {exc}")
            return
        self._pass_on(topic, data, log_ns)
        if ok:
            with self._lock:
                self._counts[topic] += 1
        elif self._writer.write_error is not None:       # disk full etc.: the rig goes on, counted
            self._report(self._errors, topic, f"not recorded: the bag stopped at {self._writer.write_error}")

    def _pass_on(self, topic: str, data: bytes, log_ns: int) -> None:
        """The tap (the live relay) gets the message; its exceptions are counted, never raised."""
        if self._tap is None:
            return
        try:
            self._tap(topic, data, log_ns)
        except Exception as exc:  # noqa: BLE001 - the bag goes on whatever its tap does
            self._report(self.tap_errors, topic, f"not passed on: {type(exc).__name__}: {exc}")

    def _take(self) -> list:
        """Every message the subscriptions hold, as (received ns, arrival index, topic, bytes),
        sorted by the middleware's reception time."""
        taken = []
        for topic, sub in list(self._sub_by_topic.items()):
            cls = self._classes[topic]
            handle = sub.handle
            try:
                with handle:
                    while True:
                        m = handle.take_message(cls, True)
                        if m is None:
                            break
                        taken.append((m[1]["received_timestamp"], len(taken), topic, m[0]))
            except Exception as exc:  # noqa: BLE001 - e.g. destroyed meanwhile: counted, the rest goes on
                self._report(self._errors, topic, f"not taken: {type(exc).__name__}: {exc}")
        taken.sort()
        return taken

    def _on_message(self, topic: str, data: bytes, info: Any) -> None:
        with self._lock:
            self._received[topic] += 1
        try:
            data, log_ns = self._prepare(topic, data, info)
        except Exception as exc:  # noqa: BLE001 - a bad message must never take the executor down
            self._report(self._errors, topic, f"not recorded: {type(exc).__name__}: {exc}")
            return
        pub_ns = log_ns
        if self._publish_time == "source" and isinstance(info, Mapping) and info.get("source_timestamp"):
            pub_ns = max(int(info["source_timestamp"]), 0)
        self._write_one(topic, data, log_ns, pub_ns)

    def _report(self, counter: dict, topic: str, reason: str) -> None:
        """Count a problem per topic, keep its last reason and log it (first time per topic and
        reason kind, then every 1000th, so a flood cannot stall the executor)."""
        with self._lock:
            counter[topic] = counter.get(topic, 0) + 1
            n = counter[topic]
            self._reasons[topic] = reason
        if n == 1 or n % 1000 == 0:
            try:
                self._node.get_logger().warning(f"bag recorder, {topic}: {reason} ({n} so far)")
            except Exception:  # noqa: BLE001 - logging must not turn a counted problem into a crash
                pass

    @property
    def error_reasons(self) -> dict[str, str]:
        """The last reason per topic for a message not recorded or not canonicalised."""
        with self._lock:
            return dict(self._reasons)

    @property
    def not_canonical(self) -> dict[str, int]:
        """Messages written as received because their CDR padding could not be walked (canonicalize)."""
        with self._lock:
            return dict(self._not_canonical)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        with self._lock:
            return dict(self._counts)

    @property
    def received(self) -> dict[str, int]:
        """Messages received per topic (written or not): received − in the file is the loss."""
        with self._lock:
            return dict(self._received)

    @property
    def errors(self) -> dict[str, int]:
        """Messages that could not be written (bad bytes, I/O error) per topic."""
        with self._lock:
            return dict(self._errors)

    @property
    def total(self) -> int:
        with self._lock:
            return sum(self._counts.values())

    def publisher_counts(self) -> dict[str, int]:
        """Publishers matched by each recording subscription (the recorder is ready when all are)."""
        return {name: sub.get_publisher_count() for name, sub in self._sub_by_topic.items()}

    def stop(self) -> None:
        """Destroy the subscriptions (idempotent); the writer stays open."""
        subs, self._subs = self._subs, []
        self._sub_by_topic = {}
        for sub in subs:
            try:
                self._node.destroy_subscription(sub)
            except Exception as exc:  # noqa: BLE001 - node/context may already be gone at shutdown
                self.stop_errors.append(f"{type(exc).__name__}: {exc}")
