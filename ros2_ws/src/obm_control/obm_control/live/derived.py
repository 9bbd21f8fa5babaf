"""Derived live channels: plain, ROS-free functions of one sample (OBM_SPEC §1 kinematics, §6 errors).

Everything here takes numbers and returns JSON-ready dicts, so the live server (:mod:`.server`) and
the bag replay (:mod:`.replay`) compute the same channels, and tests can check them against the
bag's analysis (:mod:`obm_control.baglog`, :mod:`obm_control.metrics`).
"""
from __future__ import annotations

import math

import numpy as np

from obm_plant.kinematics import link_positions

#: diagnostic keys of the plant_node status shown as realtime health (values as published)
HEALTH_KEYS = ("overruns", "late_ticks", "deadline_misses", "watchdog_trips", "commands_foreign",
               "commands_saturated", "latency_us.p50", "latency_us.p99", "latency_us.max",
               "tick_lateness_us.p99", "missed_periods")


def _xy(p) -> list[float]:
    return [float(p[0]), float(p[1])]


def arm_points(params, q, qb: float, qb_estimate: float | None = None) -> dict:
    """Root, elbow and payload centre of the arm (§1, [m]) in the global frame O-XY and in the base
    frame (the same points for qb = 0: rotated by −qb about O).

    Returns ``{"qb", "qb_estimate", "global": {"root", "elbow", "payload"}, "base": {...}}``.
    """
    q = np.asarray(q, dtype=float)
    out = {"qb": float(qb), "qb_estimate": None if qb_estimate is None or not math.isfinite(qb_estimate)
           else float(qb_estimate)}
    for frame, angle in (("global", float(qb)), ("base", 0.0)):
        p0, _, pe, _, pp = link_positions(params, q, angle)
        out[frame] = {"root": _xy(p0), "elbow": _xy(pe), "payload": _xy(pp)}
    return out


def link_errors(problem: str, params, q, qb: float, goal) -> dict:
    """Tracking error of one sample in the problem's coordinates (§6): attitude_local e = g − q,
    attitude_global e = g − (qb + q1, qb + q1 + q2) [rad, per link]; position: distance of the payload
    centre from the goal point (g1, g2) [m], and the joint errors are not defined (None).

    Returns ``{"problem", "e1", "e2", "e_deg": [e1, e2] in degrees (attitude), "distance" (position)}``.
    """
    q1, q2 = float(q[0]), float(q[1])
    g1, g2 = float(goal[0]), float(goal[1])
    if problem == "attitude_local":
        e1, e2 = g1 - q1, g2 - q2
    elif problem == "attitude_global":
        e1, e2 = g1 - (qb + q1), g2 - (qb + q1 + q2)
    else:
        pp = link_positions(params, np.array([q1, q2]), float(qb))[4]
        d = math.hypot(float(pp[0]) - g1, float(pp[1]) - g2)
        return {"problem": problem, "e1": None, "e2": None, "e_deg": None, "distance": d}
    return {"problem": problem, "e1": e1, "e2": e2, "e_deg": [math.degrees(e1), math.degrees(e2)], "distance": None}


def torque_fractions(tau, tau_max) -> dict:
    """Applied torques and their fractions of the limits, τi / τi,max (|·| ≤ 1 when saturated at most)."""
    t1, t2 = float(tau[0]), float(tau[1])
    m1, m2 = float(tau_max[0]), float(tau_max[1])
    return {"tau": [t1, t2], "tau_max": [m1, m2], "fraction": [t1 / m1, t2 / m2]}


def _value(v: str):
    try:
        f = float(v)
    except (TypeError, ValueError):
        return v
    return int(f) if f.is_integer() and v.strip().lstrip("-").isdigit() else f


def health(statuses: dict) -> dict:
    """Realtime health from the latest diagnostics ``{component: {key: value string}}``: the plant's
    counters (:data:`HEALTH_KEYS`), the controller's name and switch count, each component's level."""
    plant = statuses.get("plant_node", {})
    ctrl = statuses.get("controller_node", {})
    out = {k: _value(plant[k]) for k in HEALTH_KEYS if k in plant}
    out["controller"] = ctrl.get("controller")
    out["switches"] = _value(ctrl["switches"]) if "switches" in ctrl else None
    return out
