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
  encounter-frequency profile, against the proposed and the ``resonant`` methods;
  ``exact_model_w+0.2%`` / ``exact_model_w+0.5%``: the same filter with every line frequency 0.2 % /
  0.5 % too high (best of the line process noise 1e-8 and 1e-6), i.e. how precisely the lines would
  have to be identified for the exact-model figure to be reachable;
* ``ship_force_oracle`` (all cases): the structure "ship = lightly damped 2nd-order roll oscillator
  driven by a narrowband wave force at the encounter frequency" with every parameter from the truth:
  5 states [qb, q̇b, f, ḟ, b], the linear ship of [7.29] (d = 0.5, k = 5, c ignored), the force a
  damped oscillator (ζ_f = 0.1) at the power-weighted line frequency times the TRUE multiplier m(t),
  intensity from the true force variance, gyro bias as in ``resonant``: the best case of a
  ``shipmodel`` method, whose online identification would estimate these same quantities with error
  (the model is not exact — the true force is ten lines — so other ζ_f can differ by ~0.1°).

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


def _kf_update(x, P, C, y, R):
    """Kalman measurement update for a scalar measurement y = C x + v, E[v²] = R."""
    S = C @ P @ C + R
    K = P @ C / S
    return x + K * (y - C @ x), P - np.outer(K, C @ P)


def exact_model(motion, case, y, qb, mask, freq_scale=1.0, line_noise=1e-8):
    """Kalman filter on the true linear ship + wave-line model (ship A only): RMSE [deg].

    ``freq_scale`` multiplies every line frequency (a frequency-identification error),
    ``line_noise`` is the per-step process-noise variance of the line states.
    """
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
    Qd = np.diag([0.0, 0.0] + [line_noise] * (2 * nl))
    q = np.empty(y.size)
    dt = es.DT
    for k in range(y.size):
        if k:
            Om = freq_scale * G_w * motion.w * motion.freq(k * dt - 0.5 * dt)
            A = np.zeros((n, n))
            A[0, 1], A[1, 0], A[1, 1] = 1.0, -STIFFNESS, -DAMPING
            for i in range(nl):
                A[1, 2 + 2 * i] = 1.0
                A[2 + 2 * i, 3 + 2 * i], A[3 + 2 * i, 2 + 2 * i] = Om[i], -Om[i]
            F = expm(A * dt)
            x, P = F @ x, F @ P @ F.T + Qd
        x, P = _kf_update(x, P, C, y[k], R)
        q[k] = x[0]
    return float(np.rad2deg(np.sqrt(np.mean((q - qb)[mask] ** 2))))


def ship_force_model(d, k, wf, zf, sf, R, dt, wb):
    """Exact discretisation (Φ, Q_d) of the 5-state ship + narrowband-force + bias model.

    x = [qb, q̇b, f, ḟ, b]:  q̈b = −k qb − d q̇b + f,  f̈ = −wf² f − 2 zf wf ḟ + w_f (intensity sf),
    ḃ = w_b (intensity R dt wb²); Van Loan's method. Measurement C = [0, 1, 0, 0, 1].
    """
    A = np.zeros((5, 5))
    A[0, 1], A[1, 0], A[1, 1], A[1, 2] = 1.0, -k, -d, 1.0
    A[2, 3], A[3, 2], A[3, 3] = 1.0, -wf * wf, -2.0 * zf * wf
    G = np.zeros((5, 5))
    G[3, 3], G[4, 4] = sf, R * dt * wb * wb
    M = np.zeros((10, 10))
    M[:5, :5], M[:5, 5:], M[5:, 5:] = -A, G, A.T
    E = expm(M * dt)
    Phi = E[5:, 5:].T
    Q = Phi @ E[:5, 5:]
    return Phi, 0.5 * (Q + Q.T)


SHIP_FORCE_C = np.array([0.0, 1.0, 0.0, 0.0, 1.0])


def ship_force_kf(y, d, k, wf, zf, sf, R, dt, wb=0.05, P0=None):
    """Kalman filter on :func:`ship_force_model`; ``wf`` a float or one value per sample.

    Returns (q̂b per sample [rad], a-posteriori P after the last sample). Starts from x = 0 and
    ``P0`` (default: the force's stationary variance, 1e-4 on the other states).
    """
    wfs = np.broadcast_to(np.asarray(wf, dtype=float), (len(y),))
    x = np.zeros(5)
    if P0 is None:
        P0 = np.diag([1e-4, 1e-4, sf / (4 * zf * wfs[0] ** 3), sf / (4 * zf * wfs[0]), 1e-4])
    P = np.array(P0, dtype=float)
    C = SHIP_FORCE_C
    q = np.empty(len(y))
    last = None
    for j in range(len(y)):
        if j:
            if wfs[j] != last:
                Phi, Q = ship_force_model(d, k, wfs[j], zf, sf, R, dt, wb)
                last = wfs[j]
            x, P = Phi @ x, Phi @ P @ Phi.T + Q
        x, P = _kf_update(x, P, C, y[j], R)
        q[j] = x[0]
    return q, P


def ship_force_oracle(motion, case, y, qb, mask, zf=0.1):
    """RMSE [deg] of :func:`ship_force_kf` with every parameter taken from the truth (an upper bound)."""
    G_w, G_A = WAVE_MODELS[case[1]]
    a2 = (G_A * motion.A) ** 2
    w0 = float(np.sum(a2 * G_w * motion.w) / a2.sum())   # power-weighted force line frequency
    sf = 0.5 * a2.sum() * 4.0 * zf * w0 ** 3              # stationary force variance = Σ (G_A A_i)²/2
    t = np.arange(len(y)) * es.DT
    wf = w0 * motion.freq(t - 0.5 * es.DT)
    q, _ = ship_force_kf(y, DAMPING, STIFFNESS, wf, zf, sf, es.GYRO_SIGMA ** 2, es.DT)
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
                    "exact_model": None if (e := exact_model(motion, case, y, qb, mask)) is None else round(e, 4),
                    "ship_force_oracle": round(ship_force_oracle(motion, case, y, qb, mask), 4)})
        if e is not None:
            for pct in (0.2, 0.5):
                out[-1][f"exact_model_w+{pct}%"] = round(min(
                    exact_model(motion, case, y, qb, mask, 1.0 + pct / 100.0, qn) for qn in (1e-8, 1e-6)), 4)
    if a.json:
        print(json.dumps(out, indent=1))
    else:
        print("whole-run RMSE of q̂b [deg] (same samples as the proposed method)")
        print(f"{'case':6}{'proposed':>10}{'resonant':>10}{'fixed res.':>12}{'(t>=20 s)':>11}{'exact model':>13}"
              f"{'w+0.2%':>8}{'w+0.5%':>8}{'ship+force':>12}   fixed (ω, ζ, s)")
        for o in out:
            em, e2, e5 = ("-" if o.get(k) is None else f"{o[k]:.2f}"
                          for k in ("exact_model", "exact_model_w+0.2%", "exact_model_w+0.5%"))
            print(f"{o['case']:6}{o['proposed']:10.2f}{o['resonant']:10.2f}{o['fixed_resonator']:12.2f}"
                  f"{o['fixed_resonator_after_20s']:11.2f}{em:>13}{e2:>8}{e5:>8}{o['ship_force_oracle']:12.2f}"
                  f"   {o['fixed_resonator_params']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
