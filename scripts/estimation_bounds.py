#!/usr/bin/env python3
"""Reference points for the base-angle estimators (issue 15): what tuning or model knowledge buys.

On the study's data (scripts/estimation_study.py: ship roll, gyro σ = 8 °/s at Δt = 0.1 s, same seeds,
RMSE over the same samples as the proposed method) this prints, per case, the whole-run RMSE [deg] of

* ``fixed_resonator``: one damped oscillator (2 states + gyro bias, the ``resonant`` filter with K = 1)
  with ω, ζ and the noise intensity tuned *offline per case* on the truth (96 triples: ω ∈ {1.8 … 3.0}
  rad/s, ζ ∈ {0.02 … 0.2}, s ∈ {1e-3 … 3e-2}), R the true gyro variance; also re-tuned and scored on
  t ≥ 20 s only (``fixed_resonator_after_20s``, the issue's window);
* ``exact_model`` (ship A only, linear): a Kalman filter on the true model — the ship ODE [7.29], the
  ten wave-force lines with their true frequencies G_w ω_i m(t) and amplitude priors G_A A_i (phases
  unknown), the ship at rest at t = 0 — i.e. what an estimator could reach knowing the ship and the
  encounter-frequency profile, against the proposed and the ``resonant`` methods.

Usage: scripts/estimation_bounds.py [--seed N] [--case A1|…|all] [--json]
"""
from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np
from scipy.linalg import expm

sys.path.insert(0, str(Path(__file__).resolve().parent))

import estimation_study as es  # noqa: E402
from obm_estimation.resonant import ResonantKF, resonator_blocks  # noqa: E402
from obm_plant.sensors import RateGyro  # noqa: E402
from obm_plant.ship_roll import CASES, DAMPING, STIFFNESS, SHIP_MODELS, WAVE_MODELS, make_ship_roll  # noqa: E402


def _data(case, seed):
    t = np.arange(int(round(es.DURATION / es.DT)) + 1) * es.DT
    motion = make_ship_roll(case, duration=es.DURATION, seed=seed)
    qb, dqb, _ = motion.profile(t)
    g = RateGyro(es.GYRO_SIGMA, seed=seed + es.GYRO_SEED_OFFSET)
    return t, motion, qb, np.array([g.sample(v, es.DT) for v in dqb])


def fixed_resonator(y, qb, mask):
    """Best single resonator over the offline grid: (RMSE [deg], ω, ζ, s), chosen on ``mask``."""
    best = (np.inf, None, None, None)
    R = es.GYRO_SIGMA ** 2
    for w, z, s in itertools.product((1.8, 2.0, 2.236, 2.5, 2.8, 3.0), (0.02, 0.05, 0.1, 0.2),
                                     (1e-3, 3e-3, 1e-2, 3e-2)):
        Phi, Q1 = resonator_blocks([w], z, es.DT)
        kf = ResonantKF(Phi, Q1, es.DT, 0.05)
        kf.set_model([s], R)
        q = np.empty(y.size)
        for k, v in enumerate(y):
            kf.step(v)
            q[k] = kf.qb
        r = float(np.rad2deg(np.sqrt(np.mean((q - qb)[mask] ** 2))))
        if r < best[0]:
            best = (r, w, z, s)
    return best


def exact_model(motion, case, y, qb, mask):
    """Kalman filter on the true linear ship + wave-line model (ship A only): RMSE [deg]."""
    if SHIP_MODELS[case[0]] != 0.0:
        return None
    G_w, G_A = WAVE_MODELS[case[1]]
    nl = motion.w.size
    n = 2 + 2 * nl
    x, P = np.zeros(n), np.zeros((n, n))
    for i in range(nl):
        P[2 + 2 * i, 2 + 2 * i] = P[3 + 2 * i, 3 + 2 * i] = (G_A * motion.A[i]) ** 2
    C = np.zeros(n)
    C[1] = 1.0
    R = es.GYRO_SIGMA ** 2
    Qd = np.diag([0.0, 0.0] + [1e-8] * (2 * nl))
    q = np.empty(y.size)
    dt = es.DT
    for k in range(y.size):
        if k:
            Om = G_w * motion.w * motion.freq(k * dt - 0.5 * dt)
            A = np.zeros((n, n))
            A[0, 1], A[1, 0], A[1, 1] = 1.0, -STIFFNESS, -DAMPING
            for i in range(nl):
                A[1, 2 + 2 * i] = 1.0
                A[2 + 2 * i, 3 + 2 * i], A[3 + 2 * i, 2 + 2 * i] = Om[i], -Om[i]
            F = expm(A * dt)
            x, P = F @ x, F @ P @ F.T + Qd
        S = C @ P @ C + R
        K = P @ C / S
        x = x + K * (y[k] - C @ x)
        P = P - np.outer(K, C @ P)
        q[k] = x[0]
    return float(np.rad2deg(np.sqrt(np.mean((q - qb)[mask] ** 2))))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", default="all", choices=list(CASES) + ["all"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    out = []
    for case in (CASES if a.case == "all" else (a.case,)):
        r = es.run_case(case, a.seed, methods=("proposed", "resonant"))
        t, motion, qb, y = _data(case, a.seed)
        mask = t >= r["eval_start_s"] - 1e-9
        fr = fixed_resonator(y, qb, mask)
        fr20 = fixed_resonator(y, qb, t >= 20.0)           # the "after the first 20 s"
        out.append({"case": case, "seed": a.seed, "proposed": r["proposed"][-1], "resonant": r["resonant"][-1],
                    "fixed_resonator": round(fr[0], 4), "fixed_resonator_params": fr[1:],
                    "fixed_resonator_after_20s": round(fr20[0], 4),
                    "exact_model": None if (e := exact_model(motion, case, y, qb, mask)) is None else round(e, 4)})
    if a.json:
        print(json.dumps(out, indent=1))
    else:
        print("whole-run RMSE of q̂b [deg] (same samples as the proposed method)")
        print(f"{'case':6}{'proposed':>10}{'resonant':>10}{'fixed res.':>12}{'(t>=20 s)':>11}{'exact model':>13}"
              "   fixed (ω, ζ, s)")
        for o in out:
            em = "-" if o["exact_model"] is None else f"{o['exact_model']:.2f}"
            print(f"{o['case']:6}{o['proposed']:10.2f}{o['resonant']:10.2f}{o['fixed_resonator']:12.2f}"
                  f"{o['fixed_resonator_after_20s']:11.2f}{em:>13}   {o['fixed_resonator_params']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
