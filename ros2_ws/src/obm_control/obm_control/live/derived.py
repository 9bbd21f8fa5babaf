"""Derived live channels: plain, ROS-free functions of one sample (OBM_SPEC §1 kinematics, §6 errors).

Everything here takes numbers and returns JSON-ready dicts, so the live server (:mod:`.server`) and
the bag replay (:mod:`.replay`) compute the same channels, and tests can check them against the
bag's analysis (:mod:`obm_control.baglog`, :mod:`obm_control.metrics`).
"""
from __future__ import annotations

import math

#: diagnostic keys of the plant_node status shown as realtime health (values as published)
HEALTH_KEYS = ("overruns", "late_ticks", "deadline_misses", "watchdog_trips", "commands_foreign",
               "commands_saturated", "latency_us.p50", "latency_us.p99", "latency_us.max",
               "tick_lateness_us.p99", "missed_periods")


def _points(params, q1: float, q2: float, qb: float) -> dict:
    """p0 = R(qb)[Lx, Ly]ᵀ, pe = p0 + l1 u(qb + q1), pp = pe + l2 u(qb + q1 + q2), u(θ) = [−sin θ, cos θ]ᵀ
    (§1; :func:`obm_plant.kinematics.link_positions` on floats, one sample at a time)."""
    c, s = math.cos(qb), math.sin(qb)
    x0, y0 = c * params.Lx - s * params.Ly, s * params.Lx + c * params.Ly
    th1, th12 = qb + q1, qb + q1 + q2
    xe, ye = x0 - params.l1 * math.sin(th1), y0 + params.l1 * math.cos(th1)
    return {"root": [x0, y0], "elbow": [xe, ye],
            "payload": [xe - params.l2 * math.sin(th12), ye + params.l2 * math.cos(th12)]}


def arm_points(params, q, qb: float, qb_estimate: float | None = None) -> dict:
    """Root, elbow and payload centre of the arm (§1, [m]) in the global frame O-XY and in the base
    frame (the same points for qb = 0: rotated by −qb about O).

    Returns ``{"qb", "qb_estimate", "global": {"root", "elbow", "payload"}, "base": {...}}``.
    """
    q1, q2, qb = float(q[0]), float(q[1]), float(qb)
    est = None if qb_estimate is None or not math.isfinite(qb_estimate) else float(qb_estimate)
    return {"qb": qb, "qb_estimate": est, "global": _points(params, q1, q2, qb), "base": _points(params, q1, q2, 0.0)}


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
        pp = _points(params, q1, q2, float(qb))["payload"]
        d = math.hypot(pp[0] - g1, pp[1] - g2)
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
