"""ROS-free pieces of the plant node: command gate, watchdog, timing statistics, realtime ZOH.

The node (:mod:`obm_plant.plant_node`) only wires these to topics and timers, so each behaviour is
unit-testable without rclpy.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from .actuators import saturate, torque_limits
from .oscillation import make_base_motion
from .params import RigParams, load_rig_params, with_payload
from .plant import Plant
from .sensors import RateGyro


@dataclass
class CommandGate:
    """Validates torque commands: non-finite or wrong-length commands are rejected, out-of-range
    ones saturated; every case is counted. Accepted commands never exceed ``tau_max``."""

    tau_max: np.ndarray
    accepted: int = 0
    rejected_nonfinite: int = 0
    rejected_length: int = 0
    saturated: int = 0

    def check(self, effort) -> np.ndarray | None:
        """The torque to apply [N m], or None for a rejected command."""
        try:
            tau = np.asarray(effort, dtype=float)
        except (TypeError, ValueError):
            self.rejected_length += 1
            return None
        if tau.shape != (2,):
            self.rejected_length += 1
            return None
        if not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
            self.rejected_nonfinite += 1
            return None
        clipped = np.array(saturate(tau, self.tau_max.tolist()))
        if not np.array_equal(clipped, tau):
            self.saturated += 1
        self.accepted += 1
        return clipped

    def counters(self) -> dict:
        return {"commands_accepted": self.accepted, "commands_rejected_nonfinite": self.rejected_nonfinite,
                "commands_rejected_length": self.rejected_length, "commands_saturated": self.saturated}


@dataclass
class Watchdog:
    """Counts consecutive control periods without a valid command; after ``limit`` of them the
    torque drops to zero (the motor drivers' safe state) until a valid command arrives again."""

    limit: int = 5
    consecutive: int = 0
    misses: int = 0
    trips: int = 0
    tripped: bool = False

    def command(self) -> None:
        self.consecutive = 0
        self.tripped = False

    def miss(self) -> bool:
        """Register a missed period; True while the watchdog holds zero torque."""
        self.misses += 1
        self.consecutive += 1
        if self.consecutive >= self.limit and not self.tripped:
            self.tripped = True
            self.trips += 1
        return self.tripped


@dataclass
class TimingStats:
    """Preallocated samples of a timing quantity [µs] with percentiles (no growing lists)."""

    capacity: int
    values: np.ndarray = field(init=False)
    n: int = 0

    def __post_init__(self):
        self.values = np.zeros(max(1, self.capacity))

    def add(self, v: float) -> None:
        self.values[self.n % len(self.values)] = v
        self.n += 1

    def summary(self) -> dict:
        v = self.values[: min(self.n, len(self.values))]
        if v.size == 0:
            return {"p50": None, "p99": None, "max": None, "n": 0}
        return {"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99)), "max": float(v.max()),
                "n": int(self.n)}


def advance_segments(plant: Plant, segments, h_max: float) -> None:
    """Integrate the plant over consecutive (duration [s], torque) segments (ZOH from arrival).

    Each segment gets ceil(duration / h_max) RK4 steps, so arbitrary realtime intervals keep the step
    size of the lockstep integrator.
    """
    for dt, tau in segments:
        if dt > 0.0:
            plant.advance(tau, dt, nsub=max(1, int(math.ceil(dt / h_max - 1e-9))))


def build_rig(scenario, nominal: RigParams | None = None, base_motion=None):
    """True parameters, plant, gyro and torque limits of a scenario (shared by runner and plant_node).

    Returns ``(true_params, plant, gyro, tau_max)``; the plant carries the scenario's payload, base
    motion, encoder resolution and zero offsets, initial state, integrator substeps and torque limits
    (motor limits × scale). ``base_motion``: this scenario's base motion when already built (runs
    that share the oscillation block, onset and duration share it; a ship roll takes ~0.2 s to build).
    """
    nominal = nominal or load_rig_params()
    true_params = with_payload(nominal, scenario.payload_width_mm)
    base = make_scenario_base_motion(scenario) if base_motion is None else base_motion
    plant = Plant(true_params, base, substeps=scenario.substeps, encoder_res=scenario.encoder_res,
                  q0=scenario.q0, encoder_offset=scenario.encoder_offsets)
    g = scenario.gyro
    gyro = RateGyro(scenario.gyro_sigma, seed=int(g.get("seed", 1)), bias=math.radians(g.get("bias_deg_s", 0.0)),
                    drift=math.radians(g.get("drift_deg_s_sqrt_s", 0.0)))
    tau_max = torque_limits(nominal, scenario.torque_limit_scale)
    plant.tau_max = tau_max
    return true_params, plant, gyro, tau_max


def make_scenario_base_motion(scenario):
    """The base motion of a scenario's ``oscillation`` block, onset and duration."""
    osc = dict(scenario.oscillation)
    model = osc.pop("model")
    osc.pop("onset", None)
    if model == "ship_roll":      # the ship roll is precomputed over the run (plus a margin for realtime)
        osc.setdefault("duration", max(scenario.duration - scenario.onset, 0.0) + 1.0)
    return make_base_motion(model, onset=scenario.onset, **osc)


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


def zoh_segments(t_start: float, t_end: float, tau0, arrivals, *, t_tau0: float | None = None,
                 hold: float | None = None):
    """Zero-order-hold segments of the interval [t_start, t_end] from commands in arrival order.

    ``arrivals`` is a list of ``(arrival time [s], torque)``; an arrival before ``t_start`` applies
    from ``t_start``, one after ``t_end`` is left for the next interval. With ``hold`` (the
    watchdog time, watchdog_periods·Ts) a torque is held at most that long after its arrival
    (``t_tau0``: the arrival of ``tau0``), then zero — the motor drivers' watchdog, so a stall of
    the sampling thread never integrates a stale torque beyond it. Returns
    ``(segments, tau_end, later, t_tau_end, expired)``: the ``(duration, torque)`` pieces (durations
    sum to ``t_end - t_start``), the torque held at ``t_end`` and its arrival time, the arrivals
    after ``t_end``, and whether a hold expired in the interval.
    """
    pieces, later = [], []
    t_seg, tau, t_tau = t_start, tau0, (t_start if t_tau0 is None else t_tau0)
    for t_arr, tau_new in arrivals:
        if t_arr > t_end:
            later.append((t_arr, tau_new))
            continue
        t_arr = max(t_arr, t_seg)
        if t_arr > t_seg:
            pieces.append((t_seg, t_arr, tau, t_tau))
        t_seg, tau, t_tau = t_arr, tau_new, t_arr
    pieces.append((t_seg, t_end, tau, t_tau))
    segments, expired, zero = [], False, None
    for a, b, tq, t_arr in pieces:
        cut = b if hold is None else min(b, max(a, t_arr + hold))
        if cut > a:
            segments.append((cut - a, tq))
        if cut < b:
            zero = np.zeros_like(np.asarray(tq, dtype=float))
            segments.append((b - cut, zero))
            expired = True
    tau_end = tau
    if hold is not None and t_end > t_tau + hold:
        tau_end = np.zeros_like(np.asarray(tau, dtype=float))
    return segments, tau_end, later, t_tau, expired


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
