"""Benchmark of the base-oscillation estimator: per-sample cost and a 160 s study case.

    obm bench estimation [--json] [--quick]

``bench(quick=False) -> dict`` with
* ``estimator_us_per_sample``: mean wall time of ``BaseEstimator.push`` [µs] at the study settings
  (Δt = 0.1 s, T_FFT = 11.2 s, Δt_FFT = 22.4 s, n = 5, N = 10 → 11 filters), averaged over 4800
  samples (480 s, model rebuilds included; quick: 1200 samples, 120 s), after a JIT warm-up;
* ``estimator_us_per_sample_max_rebuild``: the slowest single push (a model rebuild) [µs];
* ``estimation_case_wall_s``: wall time of one 160 s study case (A1: ship roll, gyro, estimator,
  RMSE) [s].
* ``estimator_model_us_per_sample``: the same for ``method: resonant`` (the adaptive
  multi-resonator Kalman bank, spectrum refits included) [µs];
* ``estimation_study_wall_s``: wall time of the six-case study (A1…C2, seed 0) with every method
  (``obm estimate``: ship roll, gyro, all estimators, RMSE; quick: case A1 only) [s].
* ``gravity_aided_us_per_sample``: mean wall time of ``push(y, enc, tau_prev)`` of ``method:
  gravity_aided`` at Ts = 0.01 s (the EKF on the arm, 9 states, and the consistency guard's gyro-only
  fallback beside it) over 3000 samples (quick: 1000) [µs];
* ``gravity_aided_ship_us_per_sample``: the same with the ship model of
  ``config/scenarios/ship_B2_position_global_hull.yaml`` (the hull, five roll-moment bands: five
  EKFs, [GA-SHIP]) [µs];
* ``gravity_study_wall_s``: the gravity-aided study (:mod:`obm_control.gravity_study`: six closed-loop
  160 s runs with attitude_global, gravity_aided and resonant on each; quick: A1 only) [s].
Targets: ≤ 100 µs per sample (aim 30 µs), ≤ 2 s per case; resonant ≤ 50 µs per sample, study ≤ 10 s;
gravity_aided ≤ 100 µs per sample, its study ≤ 30 s.
"""
from __future__ import annotations

import sys
import time

import numpy as np

from obm_estimation import make_estimator
from obm_plant.dynamics import gravity
from obm_plant.params import load_rig_params
from obm_plant.scenario import load_scenario

from .common import section_entry

PROG = "obm bench estimation"


def _us_per_sample(cfg: dict, y, dt: float) -> float:
    """Mean wall time of one ``push`` [µs] over ``y`` after a warm-up on its first 400 samples."""
    warm = make_estimator(cfg, dt)
    for v in y[:400]:
        warm.push(v)
    est = make_estimator(cfg, dt)
    push = est.push
    t0 = time.perf_counter()
    for v in y:
        push(v)
    return (time.perf_counter() - t0) / len(y) * 1e6


def _gravity_us_per_sample(n: int, cfg: dict | None = None) -> float:
    """Mean wall time of one gravity_aided ``push`` [µs] (Ts = 0.01 s) after a warm-up of 300 samples;
    ``cfg``: the estimator block (default ``{"method": "gravity_aided"}``)."""
    cfg = cfg or {"method": "gravity_aided"}
    Ts = 0.01
    rng = np.random.default_rng(1)
    t = np.arange(n) * Ts
    qb = 0.05 * np.sin(2.2 * t)                    # arm held at q = (30°, 60°) by τ = G(q, qb) [2.5]
    y = 0.11 * np.cos(2.2 * t) + np.deg2rad(8.0) * rng.standard_normal(n)
    p = load_rig_params()
    q = np.deg2rad([30.0, 60.0])
    enc = np.tile(p.encoder_res * np.round(q / p.encoder_res), (n, 1))
    tau = np.array([gravity(p, q, v) for v in qb])
    warm = make_estimator(cfg, Ts)
    for k in range(300):
        warm.push(y[k], enc[k], tau[k - 1] if k else None)
    est = make_estimator(cfg, Ts)
    push = est.push
    enc_l, tau_l, y_l = enc.tolist(), tau.tolist(), y.tolist()
    t0 = time.perf_counter()
    push(y_l[0], enc_l[0], None)
    for k in range(1, n):
        push(y_l[k], enc_l[k], tau_l[k - 1])
    return (time.perf_counter() - t0) / n * 1e6


def bench(quick: bool = False) -> dict:
    from obm_estimation import study as estimation_study

    dt = 0.1
    rng = np.random.default_rng(0)
    t = np.arange(1200 if quick else 4800) * dt
    y = 0.3 * np.cos(2.2 * t) + 0.1 * np.cos(3.1 * t + 1.0) + np.deg2rad(8.0) * rng.standard_normal(t.size)
    model_us = _us_per_sample({"method": "resonant"}, y, dt)
    warm = make_estimator({}, dt)
    for v in y[:400]:
        warm.push(v)
    est = make_estimator({}, dt)
    push = est.push
    worst = 0.0
    t0 = time.perf_counter()
    for v in y:
        a = time.perf_counter()
        push(v)
        worst = max(worst, time.perf_counter() - a)
    total = time.perf_counter() - t0
    estimation_study.run_case("A1", seed=1)          # warm (imports, caches)
    c0 = time.perf_counter()
    estimation_study.run_case("A1", seed=0)
    case = time.perf_counter() - c0
    s0 = time.perf_counter()
    for c in estimation_study.CASES[:1] if quick else estimation_study.CASES:
        estimation_study.run_case(c, seed=0, methods=estimation_study.METHODS)
    study = time.perf_counter() - s0
    ga_us = _gravity_us_per_sample(1000 if quick else 3000)
    ship_us = _gravity_us_per_sample(1000 if quick else 3000,
                                     dict(load_scenario("ship_B2_position_global_hull").estimator))
    from .. import gravity_study
    gravity_study.run(cases=("A1",), methods=("gravity_aided",))          # warm (kernels, imports)
    g0 = time.perf_counter()
    gravity_study.run(cases=gravity_study.CASES[:1] if quick else gravity_study.CASES)
    gstudy = time.perf_counter() - g0
    return {"gravity_aided_us_per_sample": round(ga_us, 2), "gravity_aided_ship_us_per_sample": round(ship_us, 2),
            "gravity_study_wall_s": round(gstudy, 3),
            "estimator_us_per_sample": round(total / y.size * 1e6, 2),
            "estimator_us_per_sample_max_rebuild": round(worst * 1e6, 1),
            "estimation_case_wall_s": round(case, 3),
            "estimator_model_us_per_sample": round(model_us, 2),
            "estimation_study_wall_s": round(study, 3)}


parser, main = section_entry(PROG, __doc__, bench)


if __name__ == "__main__":
    sys.exit(main())
