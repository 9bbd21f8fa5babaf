"""Zero-order hold of the realtime plant: torque segments from command arrivals and their integration.

In realtime the plant integrates from one sample instant to the next with each command applied from
its arrival (:func:`zoh_segments`, with the motor drivers' hold limit) and the lockstep step size
(:func:`advance_segments`).
"""
from __future__ import annotations

import math

import numpy as np

from .plant import Plant


def advance_segments(plant: Plant, segments, h_max: float) -> None:
    """Integrate the plant over consecutive (duration [s], torque) segments (ZOH from arrival).

    Each segment gets ceil(duration / h_max) RK4 steps, so arbitrary realtime intervals keep the step
    size of the lockstep integrator.
    """
    for dt, tau in segments:
        if dt > 0.0:
            plant.advance(tau, dt, nsub=max(1, int(math.ceil(dt / h_max - 1e-9))))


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
