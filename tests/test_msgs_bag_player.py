"""The ROS-free timing of `obm bag play` (obm_msgs_py.bag.player.playback): what is published in
which order and when it is due, against the definitions written out with NumPy here."""
from __future__ import annotations

import itertools
from types import SimpleNamespace

import numpy as np
import pytest

from obm_msgs_py.bag.player import ClockEvent, MessageEvent, playback
from obm_msgs_py.errors import UsageError

# irregular log times [ns] with a repeated stamp (two topics sampled together)
TIMES = [5_000_000_000, 5_000_000_000, 5_013_000_000, 5_020_000_000, 5_020_000_000, 5_437_000_000]


def _msgs():
    return [SimpleNamespace(log_time_ns=t, i=i) for i, t in enumerate(TIMES)]


@pytest.mark.parametrize("rate", [0.5, 1.0, 3.0])
def test_due_times_scale_with_the_rate_and_loops_follow_each_other(rate):
    ev = list(playback(_msgs, rate=rate, loops=3))
    assert all(isinstance(e, MessageEvent) for e in ev) and len(ev) == 3 * len(TIMES)
    t = np.array(TIMES, dtype=float) * 1e-9
    span = (t[-1] - t[0]) / rate
    expected = np.concatenate([k * span + (t - t[0]) / rate for k in range(3)])
    np.testing.assert_allclose([e.due for e in ev], expected, rtol=0, atol=1e-12)
    assert [e.loop for e in ev] == [k for k in range(3) for _ in TIMES]
    assert [e.message.i for e in ev] == list(range(len(TIMES))) * 3


def test_max_rate_has_no_due_times_and_endless_loops_go_on():
    ev = list(itertools.islice(playback(_msgs, rate=None, loops=None), 10 * len(TIMES)))
    assert len(ev) == 10 * len(TIMES) and all(e.due is None for e in ev)
    assert ev[-1].loop == 9


def test_clock_per_log_time_comes_before_the_messages_of_that_time():
    ev = list(playback(_msgs, rate=2.0, loops=2, clock=True))
    kinds = "".join("c" if isinstance(e, ClockEvent) else "m" for e in ev)
    assert kinds == "cmmcmcmmcm" * 2
    ticks = [e for e in ev if isinstance(e, ClockEvent)]
    assert [e.stamp_ns for e in ticks] == sorted(set(TIMES)) * 2
    for e in ev:                                       # a tick is due with the message it precedes
        if isinstance(e, MessageEvent):
            assert max(c.due for c in ticks if c.loop == e.loop and c.stamp_ns <= e.stamp_ns) == e.due


@pytest.mark.parametrize("rate, hz", [(1.0, 40.0), (4.0, 40.0), (0.5, 100.0), (None, 40.0)])
def test_clock_frequency_is_per_wall_second(rate, hz):
    """HZ ticks per wall second = one every rate / HZ s of bag time (1 / HZ when as fast as possible),
    from the first log time to the last; each before the messages logged at or after it."""
    ev = list(playback(_msgs, rate=rate, clock=hz))
    ticks = [e.stamp_ns for e in ev if isinstance(e, ClockEvent)]
    step = (rate or 1.0) / hz
    n = int(np.floor((TIMES[-1] - TIMES[0]) * 1e-9 / step + 1e-9)) + 1
    np.testing.assert_array_equal(ticks, TIMES[0] + np.round(np.arange(n) * step * 1e9).astype(np.int64))
    seen = 0
    for e in ev:
        if isinstance(e, ClockEvent):
            seen = e.stamp_ns
        else:
            assert seen <= e.stamp_ns and not any(seen < t <= e.stamp_ns for t in ticks)
    if rate is not None:
        for e in ev:
            assert e.due == pytest.approx((e.stamp_ns - TIMES[0]) * 1e-9 / rate, abs=1e-12)


def test_an_empty_bag_plays_nothing_even_in_a_loop():
    assert list(playback(lambda: [], rate=1.0, loops=None, clock=True)) == []


@pytest.mark.parametrize("kw, needle", [({"rate": 0.0}, "--rate 0"), ({"rate": -2.0}, "--rate -2"),
                                        ({"clock": 0.0}, "--clock 0"), ({"clock": -1.0}, "--clock -1")])
def test_bad_rate_or_frequency_is_a_usage_error(kw, needle):
    with pytest.raises(UsageError, match=needle):
        playback(_msgs, **kw)


def test_messages_out_of_log_time_order_are_refused():
    with pytest.raises(ValueError, match="not in log-time order"):
        list(playback(lambda: [SimpleNamespace(log_time_ns=2), SimpleNamespace(log_time_ns=1)]))
