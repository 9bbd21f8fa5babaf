"""The live relay's batches (obm_control.graph.relay): their CDR bytes against rclpy's own serializer of
std_msgs/UInt8MultiArray, frames read back exactly and in order, malformed batches refused, and the
relay's batching (size and period) on a stub publisher."""
from __future__ import annotations

import pytest

from obm_control.graph import relay
from obm_msgs_py import topics, wire

MESSAGES = [(topics.JOINT_STATES, wire.joint_states_bytes(10_000_000, 0.1, 0.2, 0.3), 10_000_000),
            (topics.CLOCK, wire.clock_bytes(10_000_000), 10_000_000),
            (topics.GYRO, wire.gyro_bytes(10_000_000, -0.5), 10_000_000),
            (topics.JOINT_COMMAND, wire.command_bytes(0, [0.01, -0.02], frame_id="obm-hmac:" + "ab" * 16), 0),
            (topics.DIAGNOSTICS, b"", 2**40)]


def test_a_batch_is_a_uint8multiarray_in_rclpy_cdr():
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import UInt8MultiArray
    data = b"".join(relay.frame(t, d, ns) for t, d, ns in MESSAGES)
    ours = relay.batch_bytes(data)
    assert ours == serialize_message(UInt8MultiArray(data=list(data)))
    assert bytes(deserialize_message(ours, UInt8MultiArray).data) == data


def test_frames_come_back_exactly_and_in_order():
    batch = relay.batch_bytes(b"".join(relay.frame(t, d, ns) for t, d, ns in MESSAGES))
    assert list(relay.frames(batch)) == MESSAGES
    assert list(relay.frames(relay.batch_bytes(b""))) == []


def test_a_malformed_batch_is_refused():
    good = relay.batch_bytes(relay.frame(*MESSAGES[0]))
    for bad in (good[:-1],                                   # the last message cut short
                good[:relay._HEAD.size + 5],                 # inside a frame header (the data length too)
                b"\x00\x00" + good[2:],                      # big-endian encapsulation
                relay.batch_bytes(bytes([200]) + relay.frame(*MESSAGES[0])[1:])):   # no topic 200
        with pytest.raises(ValueError):
            list(relay.frames(bad))


class _Pub:
    def __init__(self):
        self.sent = []

    def publish(self, data):
        self.sent.append(data)

    def get_subscription_count(self):
        return 1


class _Node:
    def __init__(self):
        self.pub = _Pub()

    def create_publisher(self, msg_type, topic, qos):
        assert topic == relay.TOPIC and qos.depth == relay.DEPTH
        return self.pub


def test_the_relay_batches_by_period_and_size():
    node = _Node()
    r = relay.LiveRelay(node, period_s=0.05)
    t, data, ns = MESSAGES[0]
    r.add(t, data, ns)
    r.add("/not/recorded", data, ns)                        # not a recorded topic: not relayed
    r.due(1.00)                                             # the first call sends what is pending
    r.add(t, data, ns)
    r.due(1.03)                                             # within the period: kept
    assert len(node.pub.sent) == 1 and list(relay.frames(node.pub.sent[0])) == [(t, data, ns)]
    r.due(1.05)
    assert len(node.pub.sent) == 2
    n = relay.MAX_BATCH_BYTES // len(relay.frame(t, data, ns)) + 1
    for k in range(n):                                      # a full batch goes at once, without a due()
        r.add(t, data, k)
    assert len(node.pub.sent) == 3 and [f[2] for f in relay.frames(node.pub.sent[2])] == list(range(n))
    r.flush()
    r.flush()                                               # nothing pending: nothing sent
    assert len(node.pub.sent) == 3 and r.messages == n + 2 and r.batches == 3
