"""Compiled batch driver: a whole run in one Numba kernel, bit for bit the per-sample runner.

:func:`obm_control.runner.simulate` pays ~13 µs of Python per sample for ~2 µs of arithmetic. This
driver runs the same sample loop — encoders (§5, round half to even), backward differences,
filtered references (§6, closed form), the law, saturation and the RK4 plant step [2.1] — inside one
compiled function, calling the *same* kernels (``k_rk4_interval``, ``k_hinf_step``) and repeating
the Python float arithmetic of ``ControllerStep``/``PID`` operation for operation, so the log and
the metrics equal the per-sample path exactly (``tests/test_campaign_fast.py``).

Supported: laws PID [5.1]–[5.2] and the H∞ law [4.32]+[4.62]+[4.89] (any design file, per-joint or
2×2 "mimo"), base from
the encoder, gyro without bias drift. Anything else (another law, ``base_source: estimator``, a
drifting gyro, a non-finite state or an unreachable position target) returns ``None`` from
:func:`simulate_fast`, and the caller runs the per-sample path, which also produces its messages.
"""
from __future__ import annotations

import json
import math
import time

import numba as nb
import numpy as np

from obm_plant.integrator import base_stages, k_rk4_interval
from obm_plant.params import RigParams, load_rig_params
from obm_plant.build import build_rig

from ..controller import ControllerStep
from ..laws.hinf import HinfLaw, k_feedback_torque, k_hinf_step
from ..laws.pid import PID
from ..metrics import compute_metrics
from ..references import STEPS, T_FILTER
from ..runner import LOG_COLUMNS as _LOG_COLUMNS, LOG_FIELDS as _LOG_FIELDS, LOG_WIDTH, SimResult, _log_from_record

PROBLEM_CODE = {"attitude_local": 0, "attitude_global": 1, "position_global": 2}
LAW_PID, LAW_HINF, LAW_HINF_MIMO = 0, 1, 2
OK = -1


@nb.njit(cache=True)
def _quantize(q, res):
    """quantize() of obm_plant.sensors on a float: copysign(res·rint(q/res), q); res ≤ 0 → q."""
    if res <= 0.0:
        return q
    return math.copysign(res * np.rint(q / res), q)


@nb.njit(cache=True)
def _filtered(t, initial, ts, val, m, T):
    """filtered_steps() of obm_control.references (same operation order)."""
    y, dy, ddy, prev = initial, 0.0, 0.0, initial
    for i in range(m):
        jump = val[i] - prev
        prev = val[i]
        if t >= ts[i]:
            e = math.exp(-(t - ts[i]) / T)
            y += jump * (1.0 - e)
            dy += jump * e / T
            ddy -= jump * e / (T * T)
    return y, dy, ddy


@nb.njit(cache=True)
def _mimo_step(p, Ad, Bd, Cd, Dd, x, xn, F1, F2, q1, q2, dq1, dq2, qb, e1, e2, local):
    """One sample of [4.32] + [4.62] with one 2×2 controller ū = Cd x + Dd e, x ← Ad x + Bd e (the
    μ-synthesis designs, design-file key "mimo"); the state is row 0 of ``x``. Same operations in the
    same order as the H∞ law's MIMO step (tests/test_campaign_fast.py compares every design present)."""
    n = Ad.shape[0]
    ub1 = Dd[0, 0] * e1 + Dd[0, 1] * e2
    for i in range(n):
        ub1 += Cd[0, i] * x[0, i]
    ub2 = Dd[1, 0] * e1 + Dd[1, 1] * e2
    for i in range(n):
        ub2 += Cd[1, i] * x[0, i]
    for i in range(n):
        s = Bd[i, 0] * e1 + Bd[i, 1] * e2
        for k in range(n):
            s += Ad[i, k] * x[0, k]
        xn[i] = s
    for i in range(n):
        x[0, i] = xn[i]
    return k_feedback_torque(p, F1, F2, q1, q2, dq1, dq2, qb, ub1, ub2, local)


@nb.njit(cache=True)
def k_run(p, pn, nsub, Ts, n, res, QB, DQB, DDQB, gyro, problem, ref_init, ref_ts, ref_val, ref_m, T,
          ik, law, gains, Ad, Bd, Cd, Dd, F1, F2, tau_max, x0, enc_off, rec):
    """All n + 1 samples of a run into ``rec`` (the runner's (n + 1, 22) log record).

    ``p``/``pn``: packed true/nominal parameters; ``ik`` = (L, β, l1², l2², 2 l1 l2, l1, l2) of the
    nominal inverse kinematics [5.4]–[5.5]; ``x0`` the initial state (q1, q2, q̇1, q̇2), ``enc_off`` the
    encoders' zero offsets (qb, q1, q2) added before quantisation (``Plant.measure``). Returns -1, or
    the sample at which the run cannot go on (non-finite torque or state, unreachable target): the
    caller then takes the per-sample path.
    """
    x = x0.copy()
    ob, o1, o2 = enc_off[0], enc_off[1], enc_off[2]
    offset = ob != 0.0 or o1 != 0.0 or o2 != 0.0
    h = Ts / nsub
    nk = Ad.shape[0]
    xk = np.zeros((2, nk))
    xn = np.zeros(nk)
    pe0, pe1, pe2 = 0.0, 0.0, 0.0           # previous encoder readings (backward difference)
    ep1, ep2, s1, s2 = 0.0, 0.0, 0.0, 0.0   # PID: previous error, integral
    (P1, D1, I1), (P2, D2, I2) = (gains[0, 0], gains[0, 1], gains[0, 2]), (gains[1, 0], gains[1, 1], gains[1, 2])
    m1, m2 = tau_max[0], tau_max[1]
    local = problem == 0
    for k in range(n + 1):
        t = k * Ts
        qb, dqb, ddqb = QB[k, 0], DQB[k, 0], DDQB[k, 0]
        if offset:
            e0, e1_, e2_ = _quantize(qb + ob, res), _quantize(x[0] + o1, res), _quantize(x[1] + o2, res)
        else:
            e0, e1_, e2_ = _quantize(qb, res), _quantize(x[0], res), _quantize(x[1], res)
        if k == 0:
            dqb_enc, dq1, dq2 = 0.0, 0.0, 0.0
        else:
            dqb_enc, dq1, dq2 = (e0 - pe0) / Ts, (e1_ - pe1) / Ts, (e2_ - pe2) / Ts
        pe0, pe1, pe2 = e0, e1_, e2_
        q1, q2 = e1_, e2_
        qbc, dqbc = e0, dqb_enc
        g1, dg1, ddg1 = _filtered(t, ref_init[0], ref_ts[0], ref_val[0], ref_m[0], T)
        g2, dg2, ddg2 = _filtered(t, ref_init[1], ref_ts[1], ref_val[1], ref_m[1], T)
        if problem == 0:
            r1, r2 = g1, g2
        elif problem == 1:
            r1, r2 = g1 - qbc, g2 - qbc - q1
        else:
            L, beta, l1s, l2s, two_l1l2, l1, l2 = ik[0], ik[1], ik[2], ik[3], ik[4], ik[5], ik[6]
            rbx = L * math.cos(qbc + beta) - g1
            rby = g2 - L * math.sin(qbc + beta)
            psi = (rbx * rbx + rby * rby - l1s - l2s) / two_l1l2
            if abs(psi) > 1.0 + 1e-9:
                return k
            psi = min(1.0, max(-1.0, psi))
            r2 = math.atan2(math.sqrt(1.0 - psi * psi), psi)
            r1 = math.atan2(rbx, rby) - math.atan2(l2 * math.sin(r2), l1 + l2 * math.cos(r2)) - qbc
        er1, er2 = r1 - q1, r2 - q2
        if law == LAW_PID:
            if k == 0:
                ep1, ep2 = er1, er2           # reset(): e_prev = e, integral = 0
            de1, de2 = (er1 - ep1) / Ts, (er2 - ep2) / Ts
            ep1, ep2 = er1, er2
            s1, s2 = s1 + er1 * Ts, s2 + er2 * Ts
            u1 = P1 * er1 + D1 * de1 + I1 * s1
            u2 = P2 * er2 + D2 * de2 + I2 * s2
        elif law == LAW_HINF:
            u1, u2 = k_hinf_step(pn, Ad, Bd, Cd, Dd, xk, xn, F1, F2, q1, q2, dq1, dq2, qbc, er1, er2, local)
        else:
            u1, u2 = _mimo_step(pn, Ad, Bd, Cd, Dd, xk, xn, F1, F2, q1, q2, dq1, dq2, qbc, er1, er2, local)
        if not math.isfinite(u1 + u2):
            return k
        tau1, tau2 = min(max(u1, -m1), m1), min(max(u2, -m2), m2)
        row = rec[k]
        row[0] = t
        row[1], row[2], row[3], row[4] = x[0], x[1], x[2], x[3]
        row[5], row[6], row[7] = qb, dqb, ddqb
        row[8], row[9], row[10] = e0, e1_, e2_
        row[11] = gyro[k]
        row[12], row[13] = qbc, dqbc
        row[14], row[15] = r1, r2
        row[16], row[17] = g1, g2
        row[18], row[19], row[20], row[21] = tau1, tau2, u1, u2
        if k < n:
            x = k_rk4_interval(p, x, tau1, tau2, QB[k], DQB[k], DDQB[k], h, nsub)
            if not math.isfinite(x[0] + x[1] + x[2] + x[3]):
                return k
    return OK


_REF = {}


def _reference_arrays(problem: str):
    """(initial (2,), step times (2, m), values (2, m), counts (2,)) of STEPS[problem]."""
    if problem not in _REF:
        chans = STEPS[problem]
        m = max(len(st) for _, st in chans)
        ts, val = np.full((2, m), np.inf), np.zeros((2, m))
        for c, (_, st) in enumerate(chans):
            for i, (a, b) in enumerate(st):
                ts[c, i], val[c, i] = a, b
        _REF[problem] = (np.array([ch[0] for ch in chans], float), ts, val, np.array([len(st) for _, st in chans]))
    return _REF[problem]


def _ik_constants(p: RigParams) -> np.ndarray:
    """Constants of inverse_kinematics() computed exactly as it does (math.hypot, p.l1**2, …)."""
    return np.array([math.hypot(p.Lx, p.Ly), math.atan2(p.Ly, p.Lx), p.l1**2, p.l2**2, 2.0 * p.l1 * p.l2, p.l1, p.l2])


def _gyro_samples(gyro, dqb: np.ndarray) -> np.ndarray:
    """RateGyro.sample() for every sample at once (no drift): dqb + bias + σ·w, the same draws."""
    rng = np.random.default_rng(gyro.seed)
    blocks = -(-len(dqb) // gyro.NOISE_BLOCK)
    w = np.concatenate([rng.standard_normal(gyro.NOISE_BLOCK) for _ in range(blocks)])[: len(dqb)]
    return dqb + gyro.bias0 + gyro.sigma * w


_EMPTY = np.zeros((1, 1))
_STAGES: dict = {}


def _stages(scenario, plant):
    """base_stages() of the run, cached per base motion and sampling (cells of a campaign share them)."""
    key = (json.dumps(scenario.oscillation, sort_keys=True), scenario.onset, scenario.duration, scenario.Ts,
           scenario.n_steps, plant.nsub)
    if key not in _STAGES:
        if len(_STAGES) > 64:
            _STAGES.clear()
        n, Ts = scenario.n_steps, scenario.Ts
        stages = base_stages(plant.base_motion, np.arange(n + 1) * Ts, Ts, plant.nsub)
        for a in stages:
            a.setflags(write=False)
        _STAGES[key] = stages
    return _STAGES[key]


def supported(scenario, law) -> bool:
    """True when :func:`simulate_fast` can run this scenario and law."""
    return (type(law) in (PID, HinfLaw) and scenario.base_source == "encoder"
            and float(scenario.gyro.get("drift_deg_s_sqrt_s", 0.0)) == 0.0)


def _setup(scenario, nominal, law, gyro_column: bool):
    """(true params, plant, torque limits, law, k_run arguments up to ``tau_max``) of a run, or None
    when the compiled driver does not apply. ``gyro_column``: record the seeded gyro readings (a full
    log), else the true rate (the loop does not use the gyro with the encoder base)."""
    true_params, plant, gyro, tau_max = build_rig(scenario, nominal)
    law = ControllerStep(scenario, nominal, tau_max, law=law).law
    if not supported(scenario, law):
        return None
    QB, DQB, DDQB = _stages(scenario, plant)
    y = _gyro_samples(gyro, DQB[:, 0]) if gyro_column else DQB[:, 0]
    if isinstance(law, PID):
        code, gains = LAW_PID, np.array(law._gains, dtype=float)
        Ad = Bd = Cd = Dd = _EMPTY
        F1 = F2 = 0.0
    else:
        code, gains = (LAW_HINF_MIMO if getattr(law, "mimo", False) else LAW_HINF), np.zeros((2, 3))
        Ad, Bd, Cd, Dd = law._Ad, law._Bd, law._Cd, law._Dd
        F1, F2 = float(law.F1), float(law.F2)
    init, ts, val, m = _reference_arrays(scenario.problem)
    args = (plant.p, nominal.packed(), plant.nsub, scenario.Ts, scenario.n_steps, float(plant.encoder_res),
            QB, DQB, DDQB, y, PROBLEM_CODE[scenario.problem], init, ts, val, m, T_FILTER, _ik_constants(nominal),
            code, gains, Ad, Bd, Cd, Dd, F1, F2, np.asarray(tau_max, dtype=float))
    return true_params, plant, tau_max, law, args


def simulate_fast(*, scenario, nominal: RigParams | None = None, law=None):
    """:func:`obm_control.runner.simulate` through the compiled driver, or None when unsupported.

    Same arguments and result (log and metrics equal bit for bit; wall times are this driver's).
    """
    nominal = nominal or load_rig_params()
    setup = _setup(scenario, nominal, law, gyro_column=True)
    if setup is None:
        return None
    true_params, plant, tau_max, law, args = setup
    Ts, n = scenario.Ts, scenario.n_steps
    rec = np.zeros((n + 1, LOG_WIDTH))
    wall0 = time.perf_counter()
    status = k_run(*args, plant.x.copy(), np.array(plant.encoder_offset, dtype=float), rec)
    if status != OK:
        return None
    log = _log_from_record(rec)
    wall = time.perf_counter() - wall0
    metrics = compute_metrics(scenario.problem, true_params, log, tau_max)
    metrics.update(sim_time_s=n * Ts, wall_time_s=wall, real_time_factor=n * Ts / wall if wall > 0 else float("inf"),
                   controller=law.name, scenario=scenario.name)
    return SimResult(scenario=scenario, log=log, metrics=metrics)


def ensemble_rmse_fast(*, scenario, members, nominal: RigParams | None = None, law=None):
    """ē of each perturbed copy in ``members`` (scenarios that differ from ``scenario`` only in their
    ``perturbation`` block and gyro seed, :func:`obm_control.ensemble.member_scenarios`), or None when
    the compiled driver does not apply.

    One setup for all members (rig, law, base stages, references); each member is one :func:`k_run`
    and the ē of :func:`~obm_control.metrics.compute_metrics` on its record (the same value as a full
    :func:`simulate_fast` of the member; ``tests/test_ensemble.py``). A member that stops is None.
    """
    nominal = nominal or load_rig_params()
    setup = _setup(scenario, nominal, law, gyro_column=False)
    if setup is None:
        return None
    true_params, _, tau_max, _, args = setup
    rec = np.zeros((scenario.n_steps + 1, LOG_WIDTH))
    cols = {k: _LOG_COLUMNS[k] for k in ("t", "q", "qb", "goal", "tau", "tau_raw")}
    out = []
    for sc in members:
        x0 = np.array([*sc.q0, 0.0, 0.0])
        if k_run(*args, x0, np.array(sc.encoder_offsets, dtype=float), rec) != OK:
            out.append(None)
            continue
        log = {k: (rec[:, sl] if _LOG_FIELDS[k] else rec[:, sl.start]) for k, sl in cols.items()}
        out.append(compute_metrics(scenario.problem, true_params, log, tau_max)["rmse"])
    return out


def simulate_any(*, scenario, nominal: RigParams | None = None, law=None):
    """(SimResult, path): the compiled driver where supported ('batch'), else the runner ('per-sample')."""
    res = simulate_fast(scenario=scenario, nominal=nominal, law=law)
    if res is not None:
        return res, "batch"
    from ..runner import simulate
    return simulate(scenario=scenario, nominal=nominal, law=law), "per-sample"
