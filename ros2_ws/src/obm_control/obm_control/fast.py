"""The compiled engine of :func:`obm_control.runner.simulate`: a run in one Numba kernel, bit for bit the
per-sample loop.

The per-sample loop (:func:`obm_control.runner.run_samples`) pays ~10 µs of Python per sample for
~1 µs of arithmetic. Here sample 0 runs through that loop (it resets the law from the first
observation with the law's own code), then :func:`k_run` takes samples 1 … n from the law's exported
state (``law.compiled_state()``, :class:`~obm_control.laws.base.CompiledLaw`): encoders (§5, round
half to even, zero offsets), backward differences, filtered references (§6, closed form), the law,
saturation and the RK4 plant step [2.1]. It calls the laws' and the plant's own kernels
(``k_hinf_step``, ``k_hinf_step_mimo``, ``k_smc_rssi_step``, ``k_smc_i_step``,
``k_smc_rssi_implicit_step``, ``k_rk4_interval``) and
repeats the Python float arithmetic of ``ControllerStep``, ``Reference`` and ``PID`` operation for
operation, so the log and the metrics equal the per-sample loop's exactly (``tests/test_simulator.py``).

The base is prescribed (assumption A2), so the gyro readings and the base estimator's output do not
depend on the loop: they are computed before the kernel runs, by the gyro's seeded sequence and the
estimator's own streaming code (``estimator.run``), any method (``proposed``, ``resonant``).

Covered: both rig profiles (``lab``: the plant step is :func:`obm_plant.lab.k_lab_interval`, the encoder
jitter of :mod:`obm_plant.effects.encoder_noise` is drawn before the kernel runs, as the gyro's is);
PID [5.1]–[5.2], the H∞ laws [4.32] + [4.62] + [4.89] (per joint and 2×2 ``mimo``),
SMC-RSSI (every parameter set, any boundary layer) and SMC-I [6.3]–[6.19], the discrete-time
SMC-RSSI-implicit (docs/smc.md [D1]–[D9]); base from the encoder or an
estimator; any gyro. A law without ``compiled_state`` (or one returning None: a subclass) is not
covered; a run the kernel cannot finish (non-finite torque or state) returns None, and
:func:`~obm_control.runner.simulate` reruns it per sample.
"""
from __future__ import annotations

import json
import math
import time
from types import SimpleNamespace

import numba as nb
import numpy as np

from obm_plant.integrator import k_rk4_interval
from obm_plant.lab import LabPlant, k_lab_interval
from obm_plant.params import RigParams, load_rig_params
from obm_plant.build import make_scenario_base_motion

from .laws.hinf import k_hinf_step, k_hinf_step_mimo
from .laws.smc import k_smc_i_step, k_smc_rssi_implicit_step, k_smc_rssi_step
from .references import STEPS, T_FILTER, Reference
from .loop import (LOG_COLUMNS, EngineError, log_from_record, new_record, prepare_run, run_result, run_samples)

PROBLEM_CODE = {"attitude_local": 0, "attitude_global": 1, "position_global": 2}
LAW_CODE = {"pid": 0, "hinf": 1, "hinf_mimo": 2, "smc_rssi": 3, "smc_i": 4, "smc_rssi_implicit": 5}
OK = -1
_C = {k: (sl.start, sl.stop) for k, sl in LOG_COLUMNS.items()}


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
def k_run(p, nsub, Ts, k0, n, res, res_b, QB, DQB, DDQB, est, QBC, DQBC, problem, ref_init, ref_ts, ref_val, ref_m, T,
          ik, law, pn, gains, st, x2, Ad, Bd, Cd, Dd, F1, F2, phi, local, tau_max, x0, enc_off, enc_prev, rec,
          lab, S, lp, nd, noise, W, menc):
    """Samples k0 … n of a run into rows of ``rec`` (the runner's record, :func:`~obm_control.runner.new_record`).

    ``p``: packed true parameters; ``res``, ``res_b``: the joint and base encoders' quanta; ``QB``, ``DQB``,
    ``DDQB``: base stages (PlantSide); ``est``: the controller's base is ``QBC``, ``DQBC`` (estimator output
    per sample), else the base encoder and its difference; ``ik`` = (L, β, l1², l2², 2 l1 l2, l1, l2, Lx, Ly) of the nominal inverse kinematics
    [5.4]–[5.5] (a target out of reach goes to :func:`reachable_joint_reference`); ``law`` a
    :data:`LAW_CODE` with the :class:`~obm_control.laws.base.CompiledLaw` fields ``pn`` … ``local``
    (``st``, ``x2`` are advanced in place); ``x0`` the plant state at t_k0,
    ``enc_off`` the encoders' zero offsets (qb, q1, q2), ``enc_prev`` the readings of sample k0 − 1.
    Writes columns t, q, dq, enc, qb_ctrl, dqb_ctrl, r, goal, tau, tau_raw (the true base and the gyro
    are the caller's). Returns -1, or the sample at which the run cannot go on (non-finite torque or
    state).
    """
    x = x0.copy()
    ob, o1, o2 = enc_off[0], enc_off[1], enc_off[2]
    offset = ob != 0.0 or o1 != 0.0 or o2 != 0.0
    h = Ts / nsub
    xn = np.zeros(Ad.shape[0])
    pe0, pe1, pe2 = enc_prev[0], enc_prev[1], enc_prev[2]
    m1, m2 = tau_max[0], tau_max[1]
    for k in range(k0, n + 1):
        t = k * Ts
        qb = QB[k, 0]
        if lab:
            a0, a1, a2 = qb + ob, x[0] + o1, (S[8] if menc else x[1]) + o2
            if noise:
                a0, a1, a2 = a0 + W[k, 0], a1 + W[k, 1], a2 + W[k, 2]
            e0, e1_, e2_ = _quantize(a0, res_b), _quantize(a1, res), _quantize(a2, res)
        elif offset:
            e0, e1_, e2_ = _quantize(qb + ob, res_b), _quantize(x[0] + o1, res), _quantize(x[1] + o2, res)
        else:
            e0, e1_, e2_ = _quantize(qb, res_b), _quantize(x[0], res), _quantize(x[1], res)
        if k == 0:
            dqb_enc, dq1, dq2 = 0.0, 0.0, 0.0
        else:
            dqb_enc, dq1, dq2 = (e0 - pe0) / Ts, (e1_ - pe1) / Ts, (e2_ - pe2) / Ts
        pe0, pe1, pe2 = e0, e1_, e2_
        q1, q2 = e1_, e2_
        if est:
            qbc, dqbc = QBC[k], DQBC[k]
        else:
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
            if abs(psi) > 1.0 + 1e-9:          # out of reach from the controller's view of qb
                with nb.objmode(r1="float64", r2="float64"):
                    r1, r2 = reachable_joint_reference(g1, g2, qbc, ik[7], ik[8], l1, l2)
            else:
                psi = min(1.0, max(-1.0, psi))
                r2 = math.atan2(math.sqrt(1.0 - psi * psi), psi)
                r1 = math.atan2(rbx, rby) - math.atan2(l2 * math.sin(r2), l1 + l2 * math.cos(r2)) - qbc
        er1, er2 = r1 - q1, r2 - q2
        if law == 0:                          # PID.step
            if st[4] != 0.0:
                de1, de2 = (er1 - st[0]) / Ts, (er2 - st[1]) / Ts
            else:
                de1, de2 = 0.0, 0.0
            st[0], st[1], st[4] = er1, er2, 1.0
            s1, s2 = st[2] + er1 * Ts, st[3] + er2 * Ts
            st[2], st[3] = s1, s2
            u1 = gains[0, 0] * er1 + gains[0, 1] * de1 + gains[0, 2] * s1
            u2 = gains[1, 0] * er2 + gains[1, 1] * de2 + gains[1, 2] * s2
        elif law == 1:
            u1, u2 = k_hinf_step(pn, Ad, Bd, Cd, Dd, x2, xn, F1, F2, q1, q2, dq1, dq2, qbc, er1, er2, local)
        elif law == 2:
            u1, u2 = k_hinf_step_mimo(pn, Ad, Bd, Cd, Dd, st, xn, F1, F2, q1, q2, dq1, dq2, qbc, er1, er2, local)
        elif law == 3:
            u1, u2 = k_smc_rssi_step(pn, gains, st, q1, q2, dq1, dq2, qbc, -er1, -er2, Ts, phi)
        elif law == 4:
            u1, u2 = k_smc_i_step(pn, gains, st, q1, q2, dq1, dq2, qbc, -er1, -er2, Ts, phi)
        else:
            u1, u2 = k_smc_rssi_implicit_step(pn, gains, st, q1, q2, dq1, dq2, qbc, -er1, -er2, Ts)
        if not math.isfinite(u1 + u2):
            return k
        tau1, tau2 = min(max(u1, -m1), m1), min(max(u2, -m2), m2)
        row = rec[k]
        row[0] = t
        row[1], row[2], row[3], row[4] = x[0], x[1], x[2], x[3]
        row[8], row[9], row[10] = e0, e1_, e2_
        row[12], row[13] = qbc, dqbc
        row[14], row[15] = r1, r2
        row[16], row[17] = g1, g2
        row[18], row[19], row[20], row[21] = tau1, tau2, u1, u2
        if k < n:
            if lab:
                x = k_lab_interval(p, x, S, lp, nd, tau1, tau2, QB[k], DQB[k], DDQB[k], h, nsub)
                if not math.isfinite(x[0] + x[1] + x[2] + x[3] + S.sum()):
                    return k
            else:
                x = k_rk4_interval(p, x, tau1, tau2, QB[k], DQB[k], DDQB[k], h, nsub)
                if not math.isfinite(x[0] + x[1] + x[2] + x[3]):
                    return k
    return OK


# columns k_run writes (the rest are filled before it runs): checked once against the runner's layout
assert (_C["t"], _C["q"], _C["dq"], _C["enc"], _C["qb_ctrl"], _C["dqb_ctrl"], _C["r"], _C["goal"], _C["tau"],
        _C["tau_raw"]) == ((0, 1), (1, 3), (3, 5), (8, 11), (12, 13), (13, 14), (14, 16), (16, 18), (18, 20),
                           (20, 22)), "k_run's column layout differs from runner.LOG_FIELDS"

_REF: dict = {}


def _reference_arrays(problem: str):
    """(initial (2,), step times (2, m), values (2, m), counts (2,)) of STEPS[problem]."""
    if problem not in _REF:
        chans = STEPS[problem]
        m = max(len(st) for _, st in chans)
        ts, val = np.full((2, m), np.inf), np.zeros((2, m))
        for c, (_, st) in enumerate(chans):
            for i, (a, b) in enumerate(st):
                ts[c, i], val[c, i] = a, b
        _REF[problem] = (np.array([ch[0] for ch in chans], float), ts, val,
                         np.array([len(st) for _, st in chans], dtype=np.int64))
    return _REF[problem]


def _ik_constants(p: RigParams) -> np.ndarray:
    """Constants of inverse_kinematics() computed exactly as it does (math.hypot, p.l1**2, …), then Lx, Ly."""
    return np.array([math.hypot(p.Lx, p.Ly), math.atan2(p.Ly, p.Lx), p.l1**2, p.l2**2, 2.0 * p.l1 * p.l2, p.l1, p.l2,
                     p.Lx, p.Ly])


def reachable_joint_reference(g1: float, g2: float, qb: float, Lx: float, Ly: float, l1: float, l2: float):
    """Joint references (r1, r2) of a position target that [5.4]–[5.5] cannot reach from the base angle
    ``qb``: :meth:`obm_control.references.Reference.joint` itself (its reachable-point branch), called
    from :func:`k_run` in object mode (Python's ``math.hypot`` is not the C library's)."""
    ref = Reference("position_global", SimpleNamespace(Lx=Lx, Ly=Ly, l1=l1, l2=l2))
    return ref.joint(0.0, qb, 0.0, 0.0, 0.0, goal=((g1, g2), (0.0, 0.0), (0.0, 0.0)))[0]


def gyro_readings(gyro, dqb: np.ndarray, Ts: float, k0: int) -> np.ndarray:
    """The readings ``gyro.sample(dqb[k], Ts)`` of samples k = k0 … len(dqb) − 1, for a gyro that has
    taken samples 0 … k0 − 1.

    Without drift a reading is dqb + bias + σ·w_k with w the gyro's seeded sequence (drawn in its
    blocks), so all of them are one array operation; with drift the gyro itself is sampled on.
    """
    if gyro.drift > 0.0:
        sample = gyro.sample
        return np.array([sample(v, Ts) for v in dqb[k0:].tolist()])
    rng = np.random.default_rng(gyro.seed)
    blocks = -(-len(dqb) // gyro.NOISE_BLOCK)
    w = np.concatenate([rng.standard_normal(gyro.NOISE_BLOCK) for _ in range(blocks)])[k0:len(dqb)]
    return dqb[k0:] + gyro.bias0 + gyro.sigma * w


_BASE: dict = {}
_BASE_CACHE = 8          # base motions kept (a 160 s ship roll at 1 kHz: ~20 MB of stages)
_EMPTY1 = np.zeros(0)
_EMPTY2 = np.zeros((0, 3))


def _base_key(scenario) -> tuple:
    return (json.dumps(scenario.oscillation, sort_keys=True), scenario.onset, scenario.duration, scenario.Ts,
            scenario.n_steps, scenario.substeps, json.dumps(getattr(scenario, "rig", {}), sort_keys=True))


def _prepare(scenario, nominal: RigParams, law):
    """:func:`~obm_control.runner.prepare_run` with the base motion and its stages shared between runs of
    the same oscillation, onset, duration and sampling (cells of a campaign, members of an ensemble)."""
    key = _base_key(scenario)
    hit = _BASE.get(key)
    if hit is not None:
        return prepare_run(scenario, nominal, law, base_motion=hit[0], stages=hit[1])
    motion = make_scenario_base_motion(scenario)
    run = prepare_run(scenario, nominal, law, base_motion=motion)
    while len(_BASE) >= _BASE_CACHE:
        del _BASE[next(iter(_BASE))]
    _BASE[key] = (motion, run.side.stages)
    return run


def clear_base_cache() -> None:
    """Forget the shared base motions and stages (memory; benchmarks that time a run's whole setup)."""
    _BASE.clear()


def compiled_law(law):
    """``law.compiled_state()``, or None for a law the compiled engine does not cover."""
    export = getattr(law, "compiled_state", None)
    return export() if callable(export) else None


def estimates(estimator, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q̂b, q̂̇b) of an estimator for the gyro samples ``ys``, pushed in order (its ``run``, else ``push``)."""
    if hasattr(estimator, "run"):
        out = estimator.run(ys)
        return np.asarray(out["qb"], dtype=float), np.asarray(out["dqb"], dtype=float)
    outs = [estimator.push(y) for y in ys.tolist()]
    return np.array([o.qb for o in outs]), np.array([o.dqb for o in outs])


def run_compiled(run, rec: np.ndarray) -> bool:
    """All samples of a prepared run (:func:`~obm_control.runner.prepare_run`) into ``rec``: sample 0
    per sample, then :func:`k_run`. False when the kernel stopped (the record is then incomplete);
    raises :class:`~obm_control.runner.SimulationError` when sample 0 does."""
    sc = run.scenario
    Ts, n = sc.Ts, sc.n_steps
    run_samples(run, rec, 0, 1)                     # the law's reset from the first observation, its own code
    if n == 0:
        return True
    cl = compiled_law(run.ctrl.law)
    QB, DQB, DDQB = run.side.stages
    y = gyro_readings(run.gyro, DQB[:, 0], Ts, 1)
    for name, col in (("qb", QB[1:, 0]), ("dqb", DQB[1:, 0]), ("ddqb", DDQB[1:, 0]), ("gyro", y)):
        rec[1:, LOG_COLUMNS[name].start] = col
    if run.estimator is not None:
        qbc, dqbc = estimates(run.estimator, y)
        QBC, DQBC = np.concatenate(([0.0], qbc)), np.concatenate(([0.0], dqbc))
    else:
        QBC = DQBC = _EMPTY1
    plant, ctrl = run.plant, run.ctrl
    init, ts, val, m = _reference_arrays(sc.problem)
    lab = isinstance(plant, LabPlant)
    if lab:
        S, lp, nd, menc = plant.S, plant.lp, plant.nd, plant.motor_encoder
        noise = plant.edge is not None
        W = np.zeros((n + 1, 3))
        if noise:
            draws = plant.edge.take(n)
            W[1:] = (plant.edge.sigma * plant.encoder_res) * draws
            W[1:, 0] = (plant.edge.sigma * plant.base_encoder_res) * draws[:, 0]
    else:
        S, lp, nd, menc, noise, W = _EMPTY1, _EMPTY1, 0, False, False, _EMPTY2
    status = k_run(plant.p, plant.nsub, Ts, 1, n, float(plant.encoder_res), float(plant.base_encoder_res), QB, DQB,
                   DDQB, run.estimator is not None, QBC, DQBC, PROBLEM_CODE[sc.problem], init, ts, val, m, T_FILTER,
                   _ik_constants(ctrl.params),
                   LAW_CODE[cl.kind], cl.p, cl.gains, cl.state, cl.state2, cl.Ad, cl.Bd, cl.Cd, cl.Dd,
                   float(cl.F1), float(cl.F2), float(cl.phi), bool(cl.local), np.asarray(run.tau_max, dtype=float),
                   plant.x, np.array(plant.encoder_offset, dtype=float), np.array(ctrl.enc_diff.prev, dtype=float),
                   rec, lab, S, lp, nd, noise, W, menc)
    return status == OK


def simulate_fast(*, scenario, nominal: RigParams | None = None, law=None, require: bool = False):
    """:func:`obm_control.runner.simulate` through the compiled engine, or None: a law it does not cover
    (``require``: :class:`~obm_control.runner.EngineError` instead) or a run the kernel stopped.

    Same arguments and result as the per-sample loop (log and metrics equal bit for bit; the wall
    time is this engine's: sample 0, gyro, estimator, kernel, log).
    """
    nominal = nominal or load_rig_params()
    run = _prepare(scenario, nominal, law)
    if getattr(run.estimator, "needs_arm", False):    # in the loop (encoders, torque): per-sample engine
        if require:
            raise EngineError(f"engine 'compiled' does not cover the estimator method "
                              f"{scenario.estimator.get('method')!r} (it needs the loop's encoders and torques); "
                              "allowed: engine 'auto' or 'python'")
        return None
    if getattr(scenario, "reference", None):         # the kernel has the problems' steps only
        if require:
            raise EngineError("engine 'compiled' does not cover a scenario 'reference:' block (multisine); "
                              "allowed: engine 'auto' or 'python'")
        return None
    if run.ctrl.base_filter is not None:             # the kernel reads the base encoder as it is
        if require:
            raise EngineError("engine 'compiled' does not cover a scenario 'base_filter:' block; "
                              "allowed: engine 'auto' or 'python'")
        return None
    if compiled_law(run.ctrl.law) is None:
        if require:
            raise EngineError(f"engine 'compiled' does not cover the law {run.ctrl.law.name!r} "
                              f"({type(run.ctrl.law).__name__}: no compiled_state); allowed: engine 'auto' or 'python'")
        return None
    rec = new_record(scenario.n_steps)
    run.plant.warmup()
    wall0 = time.perf_counter()
    if not run_compiled(run, rec):
        return None
    log = log_from_record(rec)
    return run_result(run, log, time.perf_counter() - wall0, "compiled")
