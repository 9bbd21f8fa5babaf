"""A write error (disk full) stops the bag, never the caller: the file keeps what reached the disk
before it, readable like a killed recording (a prefix of what was written), and the loss is exactly
what was offered minus what the file holds."""
import errno

import pytest

from obm_msgs_py import bag, topics
from obm_msgs_py import convert as cv
from obm_msgs_py.convert import serialize

PERIOD = 10_000_000
T0 = 1_000_000_000


def _write(w, k):
    t = T0 + k * PERIOD
    return w.write(topics.JOINT_STATES, serialize(cv.make_joint_states(t, 0.01 * k, 0.1 * k, -0.2 * k)), t)


@pytest.mark.parametrize("free", [0, 1, 3000, 20_000])
def test_disk_full_keeps_a_readable_prefix_and_counts_the_loss(tmp_path, free):
    path = tmp_path / "full.mcap"
    w = bag.BagWriter(path, chunk_size=2000, compression="none")
    w.add_topic(topics.JOINT_STATES, topics.TOPICS[topics.JOINT_STATES].type)
    w.flush()
    size0 = path.stat().st_size
    w.limit_space(free)
    offered, accepted = 2000, 0
    for k in range(offered):
        accepted += bool(_write(w, k))          # never raises
        if k % 97 == 0:
            w.flush()                           # never raises either
    w.add_metadata("after", {"x": "1"})         # ignored after the error
    w.close()
    assert w.write_error is not None and f"[Errno {errno.ENOSPC}]" in w.write_error
    assert accepted + w.refused_after_error == offered and w.refused_after_error > 0
    assert path.stat().st_size == size0 + free          # the disk took what it had room for
    with bag.BagReader(path) as r:
        assert not r.finalized
        stamps = [m.log_time_ns for m in r.messages(topics.JOINT_STATES, decode=False)]
    held = len(stamps)
    assert stamps == [T0 + k * PERIOD for k in range(held)]      # a prefix, in order, nothing else
    assert held <= accepted
    assert bag.flushed_count(path, topics.JOINT_STATES) == held
    if free >= 20_000:
        assert held > 100                        # whole chunks before the full disk survive


def test_no_limit_no_error(tmp_path):
    w = bag.BagWriter(tmp_path / "ok.mcap", chunk_size=2000)
    w.add_topic(topics.JOINT_STATES, topics.TOPICS[topics.JOINT_STATES].type)
    assert all(_write(w, k) for k in range(500))
    w.close()
    assert w.write_error is None and w.refused_after_error == 0
    with bag.BagReader(tmp_path / "ok.mcap") as r:
        assert r.finalized and r.message_counts[topics.JOINT_STATES] == 500


def _items(n):
    """(topic, CDR bytes, log time) for two topics, times not in order within a sample."""
    out = []
    for k in range(n):
        t = T0 + k * PERIOD
        out.append((topics.JOINT_STATES, serialize(cv.make_joint_states(t, 0.01 * k, 0.1 * k, -0.2 * k)), t))
        out.append((topics.CLOCK, serialize(cv.make_clock(t - PERIOD // 2)), t - PERIOD // 2))
    return out


def _bag(directory, chunk_size=2000):
    directory.mkdir()
    w = bag.BagWriter(directory / "b.mcap", chunk_size=chunk_size, compression="none")
    for name in (topics.JOINT_STATES, topics.CLOCK):
        w.add_topic(name, topics.TOPICS[name].type)
    return w


@pytest.mark.parametrize("free", [None, 5000])
def test_write_many_is_write_one_by_one(tmp_path, free):
    """``write_many`` (the recorder's drain) against :meth:`BagWriter.write` per message: the same
    file byte for byte (chunks rolling over, the statistics' time range from times out of order),
    the same counts; with a disk that fills in the middle of a batch the same prefix on the disk and
    the same number refused. A batch with an unknown topic or a negative time raises and writes
    nothing of it."""
    items = _items(300)
    one, many = _bag(tmp_path / "one"), _bag(tmp_path / "many")
    for w in (one, many):
        if free is not None:
            w.flush()
            w.limit_space(free)
    written_one = sum(bool(one.write(t, d, ns)) for t, d, ns in items)
    written_many = sum(many.write_many(items[i:i + 16]) for i in range(0, len(items), 16))
    assert written_many == written_one
    assert many.refused_after_error == one.refused_after_error
    assert many.topic_counts == one.topic_counts and many.message_count == one.message_count
    with pytest.raises(KeyError):
        many.write_many([(topics.CLOCK, items[1][1], T0), ("/not/added", b"", T0)])
    with pytest.raises(ValueError):
        many.write_many([(topics.CLOCK, items[1][1], T0), (topics.CLOCK, items[1][1], -1)])
    assert many.message_count == one.message_count           # nothing of the bad batches
    one.close()
    many.close()
    assert (tmp_path / "many" / "b.mcap").read_bytes() == (tmp_path / "one" / "b.mcap").read_bytes()
    if free is None:
        assert written_one == len(items)
    else:
        assert 0 < written_one < len(items) and many.write_error is not None
    assert many.write_many(items[:3]) == 0 and many.dropped_after_close == 3      # closed: dropped
