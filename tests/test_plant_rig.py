"""Unit tests of the ROS-free realtime pieces of the rig (obm_plant.realtime, obm_plant.zoh): the absolute-deadline
sample clock with a fake wall clock, and the zero-order-hold segmentation of an interval."""
import math

import numpy as np
import pytest

from obm_plant.realtime import RealtimeClock
from obm_plant.zoh import zoh_segments

Ts = 0.01


def _run(late_at: dict, n_ticks: int, t0: float = 1234.5):
    """Drive the clock the way plant_node's thread does: sleep to the next deadline, wake up
    ``late_at[i]`` periods late at wake-up i, take the sample index the clock returns."""
    clock = RealtimeClock(Ts, t0, late_tolerance=0.5 * Ts)
    integrated, t_sim, taken = 0.0, 0.0, [0]
    for i in range(n_ticks):
        now = clock.deadline() + late_at.get(i, 0.0) * Ts
        k_prev = clock.k
        k, skipped, lateness = clock.tick(now)
        assert skipped == k - k_prev - 1
        assert lateness == pytest.approx(now - (t0 + (k_prev + 1) * Ts))
        integrated += (k - k_prev) * Ts          # the plant integrates from sample k_prev to sample k
        t_sim = k * Ts
        taken.append(k)
        wall = now - t0
    return clock, integrated, t_sim, wall, taken


@pytest.mark.parametrize("late, skipped", [(1.5, 1), (3.0, 3), (10.0, 10), (0.4, 0)])
def test_late_tick_skips_the_instants_it_passed(late, skipped):
    clock, integrated, t_sim, wall, taken = _run({5: late}, 20)
    assert clock.overruns == skipped
    assert clock.late_ticks == (1 if late > 0.5 else 0)
    # the sample taken after the late wake-up is the last instant not after it: floor(5 + 1 + late)
    assert taken[6] == 6 + math.floor(late)
    assert taken[7] == taken[6] + 1                      # and the clock is back on its grid
    assert clock.k == 20 + skipped
    assert integrated == pytest.approx(clock.k * Ts, abs=1e-12)   # every interval integrated once
    assert abs(t_sim - wall) <= Ts                       # no drift: simulated time follows the wall


def test_three_late_ticks_together_no_drift():
    clock, integrated, t_sim, wall, taken = _run({10: 1.5, 50: 3.0, 90: 10.0}, 200)
    assert clock.overruns == 1 + 3 + 10
    assert clock.late_ticks == 3
    assert clock.k == 200 + 14
    assert integrated == pytest.approx(clock.k * Ts, abs=1e-12)
    assert abs(t_sim - wall) < 1e-9                      # on time at the end: exactly on the grid
    assert np.all(np.diff(taken) >= 1)
    assert clock.max_lateness == pytest.approx(10.0 * Ts)


def test_counting_ticks_would_drift():
    """The failure mode the clock removes: a tick counter falls behind by every late period."""
    clock, *_ = _run({5: 3.0}, 20)
    counted = 20                                          # what a count of timer callbacks gives
    assert clock.k - counted == 3


def test_zoh_segments_hold_each_command_from_its_arrival():
    tau0, a, b, c = np.zeros(2), np.ones(2), 2 * np.ones(2), 3 * np.ones(2)
    segs, tau, later, t_tau, expired = zoh_segments(1.0, 1.01, tau0, [(0.999, a), (1.004, b), (1.012, c)])
    assert [d for d, _ in segs] == pytest.approx([0.004, 0.006])
    assert segs[0][1] is a and segs[1][1] is b           # 'a' arrived before the interval: from t_start
    assert tau is b and later == [(1.012, c)]             # 'c' arrived after t_end: next interval
    assert t_tau == 1.004 and not expired
    assert sum(d for d, _ in segs) == pytest.approx(0.01, abs=1e-15)
    segs, tau, later, _, _ = zoh_segments(2.0, 2.03, a, [])
    assert segs == [(pytest.approx(0.03), a)] and tau is a and later == []


def test_zoh_hold_expires_after_the_watchdog_time():
    """A stall: the last command arrived at 1.002 s, the sample comes 0.2 s later; with a 50 ms hold
    the torque is applied for 50 ms after its arrival and zero for the rest."""
    a = np.ones(2)
    segs, tau, later, t_tau, expired = zoh_segments(1.0, 1.2, np.zeros(2), [(1.002, a)], t_tau0=0.99, hold=0.05)
    assert [d for d, _ in segs] == pytest.approx([0.002, 0.05, 0.148])
    assert segs[1][1] is a and np.all(segs[2][1] == 0) and np.all(tau == 0) and expired
    assert sum(d for d, _ in segs) == pytest.approx(0.2, abs=1e-15)
    # the previous torque's own hold (arrived 0.99 s) had 40 ms left at t_start: held 2 ms, not cut
    assert segs[0][1] is not a
    # no stall: nothing expires
    segs, tau, *_ , expired = zoh_segments(1.0, 1.01, np.zeros(2), [(1.001, a)], t_tau0=0.99, hold=0.05)
    assert not expired and tau is a
