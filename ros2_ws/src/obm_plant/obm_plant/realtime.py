"""Realtime sampling of the plant node: absolute-deadline clock, absolute sleep, SCHED_FIFO opt-in.

:class:`RealtimeClock` derives the sample index from wall-clock time; :func:`sleep_until` sleeps to
an absolute ``time.monotonic()`` deadline (``clock_nanosleep`` on Linux); :func:`set_realtime_priority`
asks for SCHED_FIFO for the calling thread.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import math
import os
import time
from dataclasses import dataclass


@dataclass
class RealtimeClock:
    """Absolute-deadline sample clock of the realtime rig: sample k is due at ``t0 + k Ts`` (wall).

    The sample index comes from wall-clock time, never from a count of wake-ups, so simulated time
    ``k Ts`` cannot drift from wall time: a wake-up late by L ≥ Ts jumps to the sample instant it
    falls in and counts every instant it passed without a sample as an overrun.

    Attributes
    ----------
    k : index of the last sample taken (0 at start).
    overruns : sample instants skipped (no sample published for them).
    late_ticks : wake-ups later than ``late_tolerance`` after their deadline.
    """

    Ts: float
    t0: float
    late_tolerance: float = 0.0
    k: int = 0
    overruns: int = 0
    late_ticks: int = 0
    max_lateness: float = 0.0

    def deadline(self, k: int | None = None) -> float:
        """Wall time [s] sample ``k`` (default: the next one) is due."""
        return self.t0 + (self.k + 1 if k is None else k) * self.Ts

    def tick(self, now: float) -> tuple[int, int, float]:
        """Register a wake-up at wall time ``now`` (≥ the next deadline).

        Returns ``(k, skipped, lateness)``: the sample index to take (the last instant not after
        ``now``), the instants skipped since the previous sample, and ``now - (t0 + k Ts)`` [s].
        """
        k = max(self.k + 1, int(math.floor((now - self.t0) / self.Ts + 1e-9)))
        skipped = k - self.k - 1
        lateness = now - self.deadline(self.k + 1)     # against the deadline the tick was meant for
        self.overruns += skipped
        if lateness > self.late_tolerance:
            self.late_ticks += 1
        self.max_lateness = max(self.max_lateness, lateness)
        self.k = k
        return k, skipped, lateness


_CLOCK_MONOTONIC, _TIMER_ABSTIME = 1, 1


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


try:
    _libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    _clock_nanosleep = _libc.clock_nanosleep
except (OSError, AttributeError):       # not Linux: relative sleeps
    _clock_nanosleep = None


def sleep_until(deadline: float) -> None:
    """Sleep until ``time.monotonic()`` reaches ``deadline`` [s].

    On Linux this is ``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`` (what ``time.monotonic``
    reads), so the wake-up does not depend on when the sleep was entered; the interpreter lock is
    released while sleeping (ctypes).
    """
    if _clock_nanosleep is None:
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        return
    sec = math.floor(deadline)
    ts = _Timespec(int(sec), int((deadline - sec) * 1e9))
    while _clock_nanosleep(_CLOCK_MONOTONIC, _TIMER_ABSTIME, ctypes.byref(ts), None) == 4:   # EINTR
        pass


def set_realtime_priority(priority: int, logger=None) -> bool:
    """Opt-in: run the calling thread under SCHED_FIFO ``priority`` (needs CAP_SYS_NICE / root).

    Returns False (with a warning) where the system refuses, and the thread keeps its policy.
    """
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))  # 0: the calling thread (Linux)
        return True
    except (PermissionError, OSError, AttributeError) as exc:
        if logger is not None:
            logger.warning(f"SCHED_FIFO priority {priority} refused ({exc}); running with the default policy")
        return False
