"""The live relay: what the run's recorder writes, forwarded to the live view in batches.

A live view that subscribes to the rig's per-sample topics is one more remote reader of every
sample: on every publish the plant and the controller deliver to another process, and that process
is woken at every sample, on the loop's command path (docs/live.md measured +40 % on the command
latency p99 with two cores). The recorder already receives every message, in the graph's process,
and writes them from its watch timer between samples. With ``obm rig --live`` it also hands each
message it writes to a :class:`LiveRelay`, which publishes them together, one message every
:data:`PERIOD_S` (or sooner when :data:`MAX_BATCH_BYTES` is reached), on :data:`TOPIC`: the loop's
publishes keep their in-graph readers only, and the view's process wakes 20 times a second.

Batch layout (the ``data`` of a ``std_msgs/msg/UInt8MultiArray`` with an empty layout): frames
``<B I q`` (index of the topic in :data:`obm_msgs_py.topics.RECORDED_TOPICS`, byte count, log time
[ns]) followed by the message's CDR bytes, exactly as written to the bag.
"""
from __future__ import annotations

import struct
from typing import Iterator

from obm_msgs_py import topics

TOPIC = "/obm/live/batch"
RECORDER_NODE = "recorder"    # the run's recorder node (obm_control.graph.run), where the relay lives
RELAY_PARAMETER = "live_relay"  # its read-only parameter, declared with a relay: the views it relays to
PERIOD_S = 0.05               # a batch at least every 50 ms of wall time (a dashboard's 20 frames per second)
MAX_BATCH_BYTES = 60_000      # a batch is sent once it holds this much (lockstep runs at 30x produce ~170 kB per 50 ms)
DEPTH = 400                   # batches the writer keeps for a reader that pairs late (>= 20 s of a realtime run)

_FRAME = struct.Struct("<BIq")
_HEAD = struct.Struct("<4sIII")       # CDR_LE encapsulation, layout.dim (empty), layout.data_offset, data length
_INDEX = {name: i for i, name in enumerate(topics.RECORDED_TOPICS)}


def batch_bytes(frames: bytes) -> bytes:
    """The CDR bytes of a ``UInt8MultiArray`` whose data are ``frames`` (padding-free: the byte
    sequence starts 4-aligned and needs no alignment)."""
    return _HEAD.pack(b"\x00\x01\x00\x00", 0, 0, len(frames)) + frames


def frame(topic: str, data: bytes, log_ns: int) -> bytes:
    """One frame: the topic's index, the byte count, the log time, the bytes."""
    return _FRAME.pack(_INDEX[topic], len(data), log_ns) + data


def frames(batch: bytes | memoryview) -> Iterator[tuple[str, bytes, int]]:
    """(topic, CDR bytes, log time [ns]) of every frame of a batch's CDR bytes, in order. Raises
    ValueError on bytes that are not a batch."""
    buf = memoryview(batch)
    if len(buf) < _HEAD.size or bytes(buf[:2]) != b"\x00\x01":
        raise ValueError("not a little-endian CDR UInt8MultiArray")
    _, dims, _, n = _HEAD.unpack_from(buf)
    if dims != 0 or _HEAD.size + n > len(buf):
        raise ValueError(f"not a live batch: {dims} layout dimensions, {n} data bytes in {len(buf)}")
    pos, end = _HEAD.size, _HEAD.size + n
    names = topics.RECORDED_TOPICS
    while pos < end:
        if pos + _FRAME.size > end:
            raise ValueError("a live batch ends inside a frame header")
        i, size, log_ns = _FRAME.unpack_from(buf, pos)
        pos += _FRAME.size
        if i >= len(names) or pos + size > end:
            raise ValueError(f"a live batch frame of topic index {i} and {size} bytes does not fit")
        yield names[i], bytes(buf[pos:pos + size]), log_ns
        pos += size


def relay_qos():
    """RELIABLE, TRANSIENT_LOCAL, KEEP_LAST :data:`DEPTH`: a view that pairs after the first batches
    still gets them, and the end of a run waits until the view has acknowledged the last one."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


class LiveRelay:
    """The publisher of the batches, on the recorder's node. ``add`` is the recorder's tap (called for
    every message it writes, in the watch timer); ``due`` publishes what is pending once
    :data:`PERIOD_S` has passed; ``flush`` publishes it now (the end of a run)."""

    def __init__(self, node, period_s: float = PERIOD_S) -> None:
        from std_msgs.msg import UInt8MultiArray
        self.pub = node.create_publisher(UInt8MultiArray, TOPIC, relay_qos())
        self.period_s = float(period_s)
        self._pending = bytearray()
        self._next = 0.0
        self.messages = 0             # frames published
        self.batches = 0

    def add(self, topic: str, data: bytes, log_ns: int) -> None:
        if topic not in _INDEX:
            return
        self._pending += frame(topic, data, log_ns)
        self.messages += 1
        if len(self._pending) >= MAX_BATCH_BYTES:
            self.flush()

    def due(self, now: float) -> None:
        if now >= self._next:
            self.flush()
            self._next = now + self.period_s

    def flush(self) -> None:
        if self._pending:
            self.pub.publish(batch_bytes(bytes(self._pending)))
            self._pending.clear()
            self.batches += 1

    def readers(self) -> int:
        """Readers matched with the batches' writer."""
        return self.pub.get_subscription_count()
