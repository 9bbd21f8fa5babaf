"""Realtime sampling of the plant node: absolute-deadline clock, absolute sleep, the host's latency.

:class:`RealtimeClock` derives the sample index from wall-clock time; :func:`sleep_until` sleeps to
an absolute ``time.monotonic()`` deadline (``clock_nanosleep`` on Linux); :func:`set_timer_slack`
lets the calling thread's sleeps end on time; :class:`CpuLatencyRequest` keeps the CPUs out of
deep idle states while it is held; :func:`set_realtime_priority` asks for SCHED_FIFO for the
calling thread.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import math
import os
import sys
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


_PR_SET_TIMERSLACK = 29


def set_timer_slack(ns: int = 1) -> bool:
    """Set the calling thread's timer slack to ``ns`` nanoseconds (Linux ``prctl``).

    A thread's timed sleeps may end up to its slack late so that the kernel can batch wake-ups;
    a thread of the default policy has 50 µs. Measured here: a 1 kHz ``sleep_until`` loop woke
    28–31 µs late (median) with 1 ns against 76–80 µs with the default, both beside a
    :class:`CpuLatencyRequest`. SCHED_FIFO threads have no slack anyway. Returns False where the
    system has no ``prctl`` or refuses.
    """
    if _clock_nanosleep is None:
        return False
    return _libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(max(1, int(ns))), 0, 0, 0) == 0


class CpuLatencyRequest:
    """Hold a CPU wake-up latency target (Linux PM QoS, ``/dev/cpu_dma_latency``) while open.

    Writing a target of ``target_us`` microseconds keeps every CPU out of the idle states that take
    longer than that to leave; 0 leaves only polling, so that an idle CPU wakes at once. It is the
    request real-time test tools (``cyclictest``) hold. It lasts until :meth:`close` (or the
    process's end: the kernel drops the request with the file) and costs an idle CPU's power:
    it polls instead of halting. On a virtual machine a halted CPU also costs an exit to the
    hypervisor and back on each wake-up (docs/rig.md, "The host's idle states").

    Opening never raises: where the file is missing or not writable (it needs root), ``held`` is
    False and ``reason`` says why, and the run goes on with the system's idle states.
    """

    PATH = "/dev/cpu_dma_latency"

    def __init__(self, target_us: int = 0, path: str | None = None):
        if int(target_us) < 0:
            raise ValueError(f"cpu latency target {target_us} µs: must be >= 0")
        self.target_us = int(target_us)
        self.path = path or self.PATH
        self.reason = ""
        self._fd: int | None = None
        try:
            fd = os.open(self.path, os.O_WRONLY)
        except OSError as exc:
            self.reason = f"{self.path}: {exc.strerror or exc}"
            return
        try:
            os.write(fd, self.target_us.to_bytes(4, sys.byteorder, signed=True))   # an s32
        except OSError as exc:
            os.close(fd)
            self.reason = f"{self.path}: {exc.strerror or exc}"
            return
        self._fd = fd

    @property
    def held(self) -> bool:
        return self._fd is not None

    def describe(self) -> str:
        """``"0 us"`` while held, else ``"refused: <reason>"`` (for the run's record)."""
        return f"{self.target_us} us" if self.held else f"refused: {self.reason}"

    def close(self) -> None:
        """Drop the request (idempotent)."""
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)

    def __enter__(self) -> "CpuLatencyRequest":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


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
