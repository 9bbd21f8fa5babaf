"""Reference points for the base-angle estimators: what tuning or model knowledge buys.

On the study's data (:mod:`obm_estimation.study`: ship roll, gyro σ = 8 °/s at Δt = 0.1 s, RMSE over
the same samples as the proposed method) three references, each a Kalman filter given something no
online estimator has:

* :func:`fixed_resonator`: one damped oscillator (2 states + gyro bias, the ``resonant`` filter
  :class:`~obm_estimation.resonant.ResonantKF` with K = 1) with ω, ζ and the noise intensity tuned
  *offline* on the truth (96 triples: ω ∈ {1.8 … 3.0} rad/s, ζ ∈ {0.02 … 0.2}, s ∈ {1e-3 … 3e-2}),
  R the true gyro variance;
* :func:`exact_model` (ship A only, linear): a Kalman filter on the true model — the ship ODE
  [7.29], the ten wave-force lines with their true frequencies G_w ω_i m(t) and amplitude priors
  G_A A_i (phases unknown), the ship at rest at t = 0; with ``freq_scale`` ≠ 1 every line frequency
  is off by that factor (how precisely the lines would have to be identified);
* :func:`ship_force_oracle`: the structure "ship = lightly damped 2nd-order roll oscillator driven by
  a narrowband wave force at the encounter frequency" with every parameter from the truth: 5
  states [qb, q̇b, f, ḟ, b] (:func:`ship_force_model`), the linear ship of [7.29] (d = 0.5, k = 5,
  c ignored), the force a damped oscillator (ζ_f = 0.1) at the power-weighted line frequency times
  the TRUE multiplier m(t), intensity from the true force variance, gyro bias as in ``resonant``.

:func:`bounds_case` runs them all on one case. The measurement update of every filter here is
:func:`obm_estimation.filters.kalman_update`.
"""
from __future__ import annotations

import itertools

import numpy as np
from scipy.linalg import expm

from obm_plant.ship_roll import CASES, DAMPING, SHIP_MODELS, STIFFNESS, WAVE_MODELS

from .filters import kalman_update
from .resonant import ResonantKF, resonator_blocks
from .study import DT, GYRO_SIGMA, run_case, study_data

__all__ = ["CASES", "fixed_resonator", "exact_model", "ship_force_model", "ship_force_kf", "ship_force_oracle",
           "bounds_case", "SHIP_FORCE_C"]

FIXED_GRID = ((1.8, 2.0, 2.236, 2.5, 2.8, 3.0), (0.02, 0.05, 0.1, 0.2), (1e-3, 3e-3, 1e-2, 3e-2))


def _rmse_deg(q, qb, mask) -> float:
    return float(np.rad2deg(np.sqrt(np.mean((q - qb)[mask] ** 2))))


def fixed_resonator(y, qb, mask, *, dt: float = DT, R: float = GYRO_SIGMA ** 2):
    """Best single resonator over the offline grid: (RMSE [deg], ω, ζ, s), chosen on ``mask``."""
    best = (np.inf, None, None, None)
    for w, z, s in itertools.product(*FIXED_GRID):
        Phi, Q1 = resonator_blocks([w], z, dt)
        kf = ResonantKF(Phi, Q1, dt, 0.05)
        kf.set_model([s], R)
        q = np.empty(y.size)
        for k, v in enumerate(y):
            kf.step(v)
            q[k] = kf.qb
        r = _rmse_deg(q, qb, mask)
        if r < best[0]:
            best = (r, w, z, s)
    return best


def exact_model(motion, case, y, qb, mask, freq_scale=1.0, line_noise=1e-8, *, dt: float = DT,
                R: float = GYRO_SIGMA ** 2):
    """Kalman filter on the true linear ship + wave-line model (ship A only): RMSE [deg], None for
    ships B and C (nonlinear).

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
    Qd = np.diag([0.0, 0.0] + [line_noise] * (2 * nl))
    q = np.empty(y.size)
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
        x, P = kalman_update(x, P, C, y[k], R)
        q[k] = x[0]
    return _rmse_deg(q, qb, mask)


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
        x, P = kalman_update(x, P, C, y[j], R)
        q[j] = x[0]
    return q, P


def ship_force_oracle(motion, case, y, qb, mask, zf=0.1, *, dt: float = DT, R: float = GYRO_SIGMA ** 2):
    """RMSE [deg] of :func:`ship_force_kf` with every parameter taken from the truth (an upper bound)."""
    G_w, G_A = WAVE_MODELS[case[1]]
    a2 = (G_A * motion.A) ** 2
    w0 = float(np.sum(a2 * G_w * motion.w) / a2.sum())   # power-weighted force line frequency
    sf = 0.5 * a2.sum() * 4.0 * zf * w0 ** 3              # stationary force variance = Σ (G_A A_i)²/2
    t = np.arange(len(y)) * dt
    wf = w0 * motion.freq(t - 0.5 * dt)
    q, _ = ship_force_kf(y, DAMPING, STIFFNESS, wf, zf, sf, R, dt)
    return _rmse_deg(q, qb, mask)


def bounds_case(case: str, seed: int = 0) -> dict:
    """The whole-run RMSE [deg] of the proposed and resonant methods and of every reference on one
    case: ``fixed_resonator`` (+ its ω, ζ, s and ``fixed_resonator_after_20s``, tuned and scored on
    t ≥ 20 s), ``exact_model`` (None off ship A), ``exact_model_w+0.2%`` / ``+0.5%`` (best of the line
    process noise 1e-8 and 1e-6), ``ship_force_oracle``."""
    r = run_case(case, seed, methods=("proposed", "resonant"))
    t, motion, qb, y = study_data(case, seed)
    mask = t >= r["eval_start_s"] - 1e-9
    fr = fixed_resonator(y, qb, mask)
    fr20 = fixed_resonator(y, qb, t >= 20.0)
    e = exact_model(motion, case, y, qb, mask)
    out = {"case": case, "seed": seed, "proposed": r["proposed"][-1], "resonant": r["resonant"][-1],
           "fixed_resonator": round(fr[0], 4), "fixed_resonator_params": fr[1:],
           "fixed_resonator_after_20s": round(fr20[0], 4),
           "exact_model": None if e is None else round(e, 4),
           "ship_force_oracle": round(ship_force_oracle(motion, case, y, qb, mask), 4)}
    if e is not None:
        for pct in (0.2, 0.5):
            out[f"exact_model_w+{pct}%"] = round(min(
                exact_model(motion, case, y, qb, mask, 1.0 + pct / 100.0, qn) for qn in (1e-8, 1e-6)), 4)
    return out
