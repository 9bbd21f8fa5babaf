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
