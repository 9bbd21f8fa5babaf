"""The gravity-aided bound's oracle: its base models, the estimator, in the closed loop, decomposed, in the lab.

The **oracle** is the ``gravity_aided`` EKF (:class:`obm_estimation.gravity_aided.GravityAidedEstimator`)
with every parameter from the truth: the true payload (``payload: fixed``, white measurement noise,
``noise_inflation: 1``) and as base model the true linear ship [7.29] (d = 0.5, k = 5) driven by a
narrowband force (damping ratio :data:`ZF`) at the power-weighted wave-line frequency × the TRUE
encounter multiplier m(t), its intensity from the true force variance
(:func:`obm_estimation.bounds.ship_force_model`); for the ``double`` base, two undamped oscillators at
the true π and 2π rad/s. The base is known to be at rest before the onset (its states pinned at 0, its
prior P0_b from the onset on). It is not a strict Cramér–Rao bound (the true force is ten lines; ships
B and C are nonlinear, so on them the linear oracle is no bound at all), but the best a filter of the
``gravity_aided`` structure does when it knows the ship.

:class:`OracleEstimator` has the estimator interface of the loop (``needs_arm``, ``push(y, enc,
tau_prev)``), so the same object runs offline on a record (:func:`obm_control.gravity_study.estimate_case`)
and **in the closed loop** (:func:`closed_loop`): the controller then reads the oracle's base angle,
which answers whether any estimator of this structure can bring a cell's ē within 2× the base-encoder
case (docs/estimation.md, "The oracle in the loop"). :func:`decompose` replaces its ingredients one at a
time; :func:`lab_bound` is the bound in the ``lab`` rig profile (the oracle told the torques on the links).
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from obm_estimation import make_estimator, scenario_rig
from obm_estimation.bounds import ship_force_model
from obm_estimation.gravity_aided import GravityAidedConfig, GravityAidedEstimator
from obm_plant.lab import SLINK
from obm_plant.params import load_rig_params, with_payload
from obm_plant.scenario import load_scenario
from obm_plant.ship_roll import DAMPING, SHIP_MODELS, STIFFNESS, WAVE_MODELS, make_ship_roll

from .ensemble import EnsembleSpec, member_scenarios
from .loop import log_from_record, new_record, prepare_run, run_result, run_samples
from .runner import simulate
from .ship_records import WINDOW, arm_record, scores, ship_scenario

ZF = 0.1          # the oracle force resonator's damping ratio (as obm_estimation.bounds)
#: :func:`lab_bound`: the unknown-torque intensities (√S_τ1, √S_τ2) [N m √s] tried, every pair of
#: these (the first of each is the ideal profile's); the best is kept
SIGMA_TAU_GRID = ((2e-6, 1e-5, 3e-5, 1e-4, 3e-4), (2e-7, 3e-6, 1e-5, 3e-5, 1e-4, 3e-4))

__all__ = ["ZF", "oracle_base_model", "double_base_model", "base_schedule", "OracleEstimator", "closed_loop",
           "decompose", "lab_bound"]


def oracle_base_model(scenario, Ts: float, R: float, *, stiffness: float = STIFFNESS, damping: float = DAMPING,
                      zf: float = ZF):
    """(A_b, c_b, h_b, P0_b, per-sample force frequency w_f [rad/s], force intensity s_f, onset [s]) of
    the true ship + force model: x_b = [qb, q̇b, f, ḟ, b] (:func:`obm_estimation.bounds.ship_force_model`);
    ``stiffness``, ``damping``, ``zf``: the hull's k, d and the force's damping ratio (the truth by
    default; :func:`decompose` changes them)."""
    osc = scenario.oscillation
    case = osc["case"]
    onset = float(osc.get("onset", 0.0))
    motion = make_ship_roll(case, duration=scenario.duration - onset, seed=osc.get("seed", 0))
    G_w, G_A = WAVE_MODELS[case[1]]
    a2 = (G_A * motion.A) ** 2
    w0 = float(np.sum(a2 * G_w * motion.w) / a2.sum())
    sf = 0.5 * a2.sum() * 4.0 * zf * w0 ** 3
    t = np.arange(scenario.n_steps + 1) * Ts
    tau = np.clip(t - onset - 0.5 * Ts, 0.0, None)
    wf = w0 * motion.freq(tau)
    A = np.zeros((5, 5))
    A[0, 1], A[1, 0], A[1, 1], A[1, 2] = 1.0, -stiffness, -damping, 1.0
    A[2, 3] = 1.0
    cb = np.array([-stiffness, -damping, 1.0, 0.0, 0.0])
    hb = np.array([0.0, 1.0, 0.0, 0.0, 1.0])
    P0 = np.array([1e-8, 1e-8, sf / (4 * zf * w0 ** 3), sf / (4 * zf * w0), 1e-8])
    return A, cb, hb, P0, wf, sf, onset


def double_base_model(scenario):
    """(A_b, c_b, h_b, P0_b) of the ``double`` base (5° at π and 5° at 2π rad/s, frequencies known,
    amplitudes and phases not): x_b = [qb, q̇b, s, ṡ] with s the 2π component."""
    w1, w2 = np.pi, 2.0 * np.pi
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[1, 0], A[1, 2] = -w1 ** 2, w1 ** 2 - w2 ** 2
    A[3, 2] = -w2 ** 2
    a = np.deg2rad(5.0)
    P0 = np.array([2 * a * a, a * a * (w1 ** 2 + w2 ** 2), a * a, (a * w2) ** 2])
    return A, A[1].copy(), np.array([0.0, 1.0, 0.0, 0.0]), P0


def base_schedule(sc, Ts: float, R: float, *, freq=None, stiffness: float = STIFFNESS, damping: float = DAMPING,
                  zf: float = ZF):
    """The oracle's base model per sample: a function k -> (A_b, Q_b) (None: unchanged), c_b, h_b, P0_b,
    onset [s]. ``freq``: the force frequency per sample [rad/s] instead of the true one (ship roll);
    ``stiffness``, ``damping``, ``zf`` as :func:`oracle_base_model`."""
    osc = sc.oscillation
    if osc["model"] == "ship_roll":
        A, cb, hb, P0, wf, sf, onset = oracle_base_model(sc, Ts, R, stiffness=stiffness, damping=damping, zf=zf)
        wf = wf if freq is None else np.asarray(freq, dtype=float)
        state = {"last": None}

        def at(k):
            if wf[k] == state["last"]:
                return None
            state["last"] = wf[k]
            Ab = A.copy()
            Ab[3, 2], Ab[3, 3] = -wf[k] ** 2, -2.0 * zf * wf[k]
            _, Q = ship_force_model(damping, stiffness, wf[k], zf, sf, R, Ts, 0.05)
            return Ab, np.ascontiguousarray(Q)
        return at, cb, hb, P0, onset
    if osc["model"] == "double":
        A, cb, hb, P0 = double_base_model(sc)
        Q = 1e-12 * np.eye(4)
        return (lambda k: (A, Q) if k == 0 else None), cb, hb, P0, float(osc.get("onset", 0.0))
    raise ValueError(f"no oracle base model for oscillation {osc['model']!r}")


class OracleEstimator:
    """The oracle (module docstring) with the loop's estimator interface.

    ``arm=False``: the same base model's Kalman filter on the gyro alone (the encoder rows missing, no
    torque): the gyro-only bound. ``push`` must be called once per sample from sample 0 on (the base
    schedule and the onset are indexed by the call count). ``model``: keywords of :func:`base_schedule`
    (a force frequency, hull or force band other than the truth); ``payload``, ``noise_inflation``: the
    :class:`~obm_estimation.gravity_aided.GravityAidedConfig` keys (the oracle's: ``fixed``, 1). With
    anything but the defaults it is no longer the oracle (:func:`decompose`).

    ``hull="true"``: the hull's cubic stiffness c of [7.29] too (ships B, c = 200, and C, c = −30;
    A has none), q̈b = −k qb − c qb³ − d q̇b + f (the EKF's ``cubic``, [GA-SHIP]; Q_b stays the linear
    hull's); the linear oracle (``"linear"``, the default) is no bound on B and C.
    """

    needs_arm = True

    def __init__(self, scenario, true_params, rig: dict, *, arm: bool = True, model=None, payload: str = "fixed",
                 noise_inflation: float = 1.0, hull: str = "linear", **config):
        if hull not in ("linear", "true"):
            raise ValueError(f"hull must be 'linear' or 'true' (got {hull!r})")
        osc = scenario.oscillation
        if hull == "true" and osc["model"] == "ship_roll" and SHIP_MODELS[osc["case"][0]]:
            config = {**config, "base_model": "roll", "cubic": float(SHIP_MODELS[osc["case"][0]])}
        R = rig["gyro_sigma"] ** 2
        self.at, cb, hb, self.P0, self.onset = base_schedule(scenario, scenario.Ts, R, **(model or {}))
        A0, Q0 = self.at(0)
        p = true_params if arm else true_params.replace(g=0.0)
        cfg = GravityAidedConfig(payload=payload, noise_inflation=noise_inflation, **config)
        self.est = GravityAidedEstimator(cfg, scenario.Ts,
                                         params=p, tau_max=rig["tau_max"], encoder_res=rig["encoder_res"],
                                         gyro_sigma=rig["gyro_sigma"], base_model=(A0, cb, Q0, hb, self.P0))
        self.arm, self.Ts = arm, scenario.Ts
        self.k, self.started = 0, False
        self._sl = slice(4, 4 + cb.size)

    def push(self, y, enc, tau_prev):
        """One sample: gyro ``y``, encoders (q1, q2), the torque commanded at t_{k−1} (None at k = 0)."""
        est, sl, k = self.est, self._sl, self.k
        m = self.at(k) if k else None
        if m is not None:
            est.Ab, est.Qb = m
        if k * self.Ts < self.onset - 1e-9:      # at rest: the base states pinned at 0
            est.x[sl] = 0.0
            est.P[sl, :] = 0.0
            est.P[:, sl] = 0.0
        elif not self.started:
            est.P[sl, sl] = np.diag(self.P0)
            self.started = True
        self.k += 1
        if not self.arm:
            return est.push(y, (np.nan, np.nan), (0.0, 0.0) if k else None)
        return est.push(y, enc, tau_prev)


def closed_loop(*, case: str, problem: str, law: str = "PID", members: int = 4, seed: int = 0,
                duration: float | None = None, hull: str = "linear", nominal=None) -> dict:
    """ē over the scenario's window with the oracle feeding the controller, against the base encoder.

    The scenario ``ship_<case>_<problem>`` (:func:`obm_control.ship_records.ship_scenario`, ship
    phases ``seed``; ``duration`` [s] overrides its 160 s, the window is then clipped) with ``law``;
    an ensemble of the unperturbed run and ``members`` perturbed copies
    (:func:`obm_control.ensemble.member_scenarios`, seed 0: encoder zero offsets, initial angles, gyro
    noise seed), each run once with the oracle in the loop (per-sample engine) and once with the base
    encoder; ``hull``: :class:`OracleEstimator`'s (``"true"``: the oracle knows the cubic stiffness of
    ships B and C as well). Returns per configuration the members' ē (``rmse_window``; mm or deg) and base-angle error
    (``base_rmse_deg``) with their median, min and max, ``ratio`` = median ē oracle / encoder, and
    ``wall_s``.
    """
    nominal = nominal or load_rig_params()
    w0 = time.perf_counter()
    kw = {} if duration is None else {"duration": duration}
    base = ship_scenario(case, problem, seed=seed, controller=law, **kw)
    scs = [base] + (member_scenarios(base, EnsembleSpec(n=members, seed=0)) if members else [])
    out = {"case": case, "problem": problem, "law": law, "seed": seed, "hull": hull, "n": len(scs)}
    for name in ("oracle", "encoder"):
        e, b = [], []
        for s in scs:
            if name == "encoder":
                res = simulate(scenario=s, nominal=nominal)
            else:
                s = s.replace(base_source="estimator", estimator={"method": "gravity_aided"})
                run = prepare_run(s, nominal)
                rig = scenario_rig(s, nominal)
                run = dataclasses.replace(run, estimator=OracleEstimator(
                    s, with_payload(nominal, s.payload_width_mm), rig, hull=hull))
                rec = new_record(s.n_steps)
                run.plant.warmup()
                run_samples(run, rec, 0, s.n_steps + 1)
                res = run_result(run, log_from_record(rec), 0.0, "python")
            wm = res.metrics["rmse_window"]
            e.append(wm["rmse"])
            b.append(wm["base_rmse_deg"])
        out[name] = {"rmse_window": e, "base_rmse_deg": b, "rmse_window_median": float(np.median(e)),
                     "rmse_window_min": min(e), "rmse_window_max": max(e),
                     "base_rmse_deg_median": float(np.median(b))}
    out["ratio"] = out["oracle"]["rmse_window_median"] / out["encoder"]["rmse_window_median"]
    out["wall_s"] = round(time.perf_counter() - w0, 2)
    return out


def decompose(*, case: str, problem: str, seed: int = 0, nominal=None) -> dict:
    """What the oracle knows that the online method does not, one ingredient at a time (offline).

    On the bound section's record (:func:`obm_control.ship_records.arm_record`: ``ship_<case>_<problem>``,
    PID, the base encoder in the loop), the base-angle RMSE [deg] over 40–160 s of: ``gravity_aided``
    (the online method, defaults), ``oracle``, and the oracle with one thing replaced —
    ``online_noise_and_payload`` (``noise_inflation: 2``, the payload estimated, as online),
    ``frequency_constant`` (the force frequency fixed at its mean after the onset),
    ``frequency_tracked`` (the online method's own tracked band centre ω̂_c per sample),
    ``frequency_tracked_x1.2`` (that, 20 % higher), ``no_hull`` (k = d = 0: q̈b = f),
    ``hull_stiffness_x0.5`` / ``x2`` / ``x4``, ``force_band_zeta_0.3`` (ζ_f 0.3 instead of 0.1).
    """
    nominal = nominal or load_rig_params()
    sc = ship_scenario(case, problem, seed=seed)
    rec = arm_record(sc, nominal)
    rig = scenario_rig(sc, nominal)
    p = with_payload(nominal, sc.payload_width_mm)
    t = rec["t"]
    win = (t >= WINDOW[0]) & (t <= WINDOW[1])
    y, z, tau = rec["gyro"], rec["enc"], rec["tau"]

    def score(q):
        return scores(q, rec)["window"]

    def oracle(**kw):
        est = OracleEstimator(sc, p, rig, **kw)
        return score([est.push(y[k], z[k], tau[k - 1] if k else None).qb for k in range(t.size)])

    ga = make_estimator({"method": "gravity_aided"}, sc.Ts, rig=rig).run(y, z, tau)
    _, _, _, _, wf, _, onset = oracle_base_model(sc, sc.Ts, rig["gyro_sigma"] ** 2)
    tracked = np.where(np.isfinite(ga["omega_c"]), ga["omega_c"], wf[:t.size])
    const = np.full(t.size, float(np.mean(wf[int(round(onset / sc.Ts)):t.size])))
    out = {"case": case, "problem": problem, "seed": seed, "gravity_aided": score(ga["qb"]), "oracle": oracle(),
           "online_noise_and_payload": oracle(noise_inflation=2.0, payload="estimate"),
           "frequency_constant": oracle(model={"freq": const}),
           "frequency_tracked": oracle(model={"freq": tracked}),
           "frequency_tracked_x1.2": oracle(model={"freq": 1.2 * tracked}),
           "no_hull": oracle(model={"stiffness": 0.0, "damping": 0.0})}
    for f in (0.5, 2.0, 4.0):
        out[f"hull_stiffness_x{f:g}"] = oracle(model={"stiffness": f * STIFFNESS})
    out["force_band_zeta_0.3"] = oracle(model={"zf": 0.3})
    out["tracked_frequency_error_rms"] = round(float(np.sqrt(np.mean((tracked - wf[:t.size])[win] ** 2))), 3)
    out["tracked_frequency_bias"] = round(float(np.mean((tracked - wf[:t.size])[win])), 3)
    return out


def lab_bound(*, case: str = "A1", problem: str = "attitude_global", seed: int = 0, effects=None,
              grid=SIGMA_TAU_GRID, duration: float | None = None, nominal=None) -> dict:
    """The bound in the ``lab`` rig profile: the oracle told the torques that really act on the links.

    ``ship_<case>_<problem>`` with ``rig.profile: lab`` (``config/rigs/lab.yaml``: LuGre friction, current
    loops, delay, encoder edge noise, the compliant link 2), PID, the base encoder in the loop. Every
    effect known means the rigid-arm model [2.1] holds for the links once its torque input is the
    torque on the links — τ_1 − F_1 and the shaft torque τ_s into link 2 (:func:`obm_plant.lab.k_lab_interval`
    reports their means over each interval) — so the oracle fed those is the lab profile's bound (the
    edge noise, 0.08 quanta rms, is not in its measurement model: 8 % of the quantisation's variance,
    0.08² against 1/12).
    The link torque is known as its mean over each interval only, while the shaft torque rings at the
    compliance's ~29 Hz within it: with the ideal profile's σ_τ (2e-6, 2e-7 N m √s) the oracle diverges,
    so each oracle runs with every pair (√S_τ1, √S_τ2) of ``grid`` (default :data:`SIGMA_TAU_GRID`) and
    the best over 40–160 s is kept (a bound may take the best tuning). Returned (base-angle RMSE [deg],
    ``window`` 40–160 s and ``all``, ``sigma_tau`` the one kept, ``by_sigma_tau`` every one):
    ``oracle_link_torque`` (the bound), ``oracle_commanded_torque`` (the same oracle told the commanded
    torque, what the rig knows: what the unmodelled effects cost any rigid-arm estimator),
    ``gravity_aided`` and ``resonant`` (the online methods on the same record), and the rms difference
    between the commanded (clipped) and the link torques per joint [N m]. ``effects``: the scenario's
    ``rig.effects`` block instead of the rig file's (e.g. ``{"compliance": {"enabled": False}}``; with
    every effect off the link torque is the clipped command and the bound is the ideal profile's);
    ``duration`` [s] overrides the 160 s.
    """
    nominal = nominal or load_rig_params()
    kw = {} if duration is None else {"duration": duration}
    sc = ship_scenario(case, problem, seed=seed, rig_profile="lab", **kw)
    if effects is not None:
        sc = load_scenario({**sc.to_dict(), "rig": {"profile": "lab", "effects": effects}})
    run = prepare_run(sc, nominal)
    rec = new_record(sc.n_steps)
    run.plant.warmup()
    link = np.zeros((sc.n_steps + 1, 2))
    for k in range(sc.n_steps + 1):
        run_samples(run, rec, k, k + 1)
        link[k] = run.plant.S[SLINK:SLINK + 2]       # the interval after sample k (command τ_k)
    L = log_from_record(rec)
    r = {"t": L["t"], "qb": L["qb"], "gyro": L["gyro"], "enc": L["enc"][:, 1:3], "scenario": sc}
    rig = scenario_rig(sc, nominal)
    p = with_payload(nominal, sc.payload_width_mm)
    y, z = r["gyro"], r["enc"]
    tau_cmd = np.clip(L["tau"], -np.asarray(rig["tau_max"]), np.asarray(rig["tau_max"]))

    def oracle(tau, **kw):
        est = OracleEstimator(sc, p, rig, **kw)
        return np.array([est.push(y[k], z[k], tau[k - 1] if k else None).qb for k in range(y.size)])

    out = {"case": case, "problem": problem, "seed": seed, "rig_profile": "lab"}
    for name, tau in (("oracle_link_torque", link), ("oracle_commanded_torque", tau_cmd)):
        runs = {(s1, s2): scores(oracle(tau, sigma_tau1=s1, sigma_tau2=s2), r)
                for s1 in grid[0] for s2 in grid[1]}
        best = min(runs, key=lambda s: runs[s]["window"] if np.isfinite(runs[s]["window"]) else np.inf)
        out[name] = {**runs[best], "sigma_tau": list(best),
                     "by_sigma_tau": {f"{s1:g},{s2:g}": v for (s1, s2), v in runs.items()}}
    ga = make_estimator({"method": "gravity_aided"}, sc.Ts, rig=rig).run(y, z, L["tau"])
    out["gravity_aided"] = scores(np.asarray(ga["qb"]), r)
    out["resonant"] = scores(np.asarray(make_estimator({"method": "resonant"}, sc.Ts).run(y)["qb"]), r)
    d = tau_cmd[:-1] - link[:-1]
    out["torque_difference_rms_Nm"] = [round(float(v), 6) for v in np.sqrt(np.mean(d ** 2, axis=0))]
    return out
