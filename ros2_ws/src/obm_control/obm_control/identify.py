"""Identification of the lab rig's hardware effects from a bag (issue 20 item 4, docs/lab.md).

What a user does on the real rig before trusting a model: record an excitation
(``config/scenarios/identify.yaml``: multisine joint references, base at rest) and estimate the
effects of :mod:`obm_plant.lab` from what the rig records: the joint encoders, the base encoder and
the commanded torques (the controller's τ, saturated at the limits the controller knows). Ground
truth and the plant's internal states in the bag are never read.

**Model** (grey box): the rigid arm [2.1] with the rig file's Table 3.1 parameters and the
scenario's payload (known), plus, per control interval [t_k, t_{k+1}) in n_sub sub-steps of
h = Ts/n_sub:

* delay: the amplifier gets τ_{k−1} for the first d·n_sub sub-steps, then τ_k; a fractional
  sub-step blends the two (a continuous relaxation of the lab plant's sub-step grid, exact at
  d·n_sub integer), so d is a smooth parameter;
* amplifier: κ_j τ through the current-loop lag T_j (exact over h, its mean applied);
* LuGre friction with Coulomb F_c,j, breakaway F_s,j, Stribeck velocity v_s (both joints), the total
  viscous D_j replacing D_j of [2.1]; the bristle stiffness and damping are fixed at the rig file's
  datasheet values (presliding ~1e-4 rad, 30× below one encoder count: not observable);
* optionally link-2 compliance: motor J_m θ̈_m = τ_m − F − k(θ_m − q2) − c(θ̇_m − q̇2), the encoder
  on the link.

**Estimator**: output error by multiple shooting. The record (after ``skip_s``) is cut into windows
of ``window`` samples; each window is simulated open loop from its own initial state (q, q̇ and,
with compliance, θ_m − q2 and θ̇_m − q̇2: nuisance parameters) driven by the recorded commands,
and its encoder readings are predicted. ``scipy.optimize.least_squares`` (trust region, the sparse
block structure of the Jacobian given) minimises Σ (y − ŷ)²/res². The covariance of the estimate
is s² (JᵀJ)⁻¹ (s² = RSS/(n − p), nuisance included, so the block of the physical parameters is the
Schur complement), with 95 % intervals ±1.96 σ. Quantisation residuals are not Gaussian and not
exactly white: the intervals are a local, first-order statement.

**Intervals**: the Jacobian's σ is a local statement that assumes white residuals; quantised
encoders and an imperfect fit make it optimistic, and the cost can have several minima of equal
depth. So the record is also fitted in two halves (windows 1..W/2 and W/2+1..W, started from the
full estimate): σ = max(σ_J, |θ_A − θ_B|/2) (two-half jackknife), 95 % interval ±1.96 σ.

**Identifiability**: the singular values of the column-scaled Jacobian, the correlation matrix, and
per parameter: at a bound of its box, a relative 95 % half-width above ``rel_ci_max`` (10 %: a
parameter is called identifiable when the record pins it to ±10 %), or |ρ| > 0.95 with another
parameter (the pair is then named: only a combination is determined). The delay and a current-loop
lag T_j ≤ Ts/4 act on the sampled record only through d·Ts + T_j ([ID-DL],
:func:`_delay_lag_confounding`): neither is called identifiable on its own, and the sums are
reported (``effective_delays``).

**Model order**: the same data are fitted with and without compliance; BIC = n ln(RSS/n) + p ln n
(nuisance counted) picks the order, and a pooled Ljung–Box test of the residuals of each fit
(within-window autocorrelation, lags 1..m) says whether the residuals are white.

**Multistart** (compliant order): the two-mass mode makes the cost multimodal in (k, J_m); fits of
:data:`START_NFEV` evaluations from :data:`MODE_STARTS_HZ`, the best continued. A start ending
within :data:`RSS_TOL` of the best residual sum with a parameter > 10 % away marks that parameter
not identifiable (a profile-likelihood check over the starts, :func:`_other_minima`).
"""
from __future__ import annotations

import math
import time

import numba as nb
import numpy as np

from obm_msgs_py.errors import UserError
from obm_plant.dynamics import k_forward
from obm_plant.effects.friction import k_lugre_update
from obm_plant.effects.motor import k_current_loop

#: the physical parameters: name, unit, lower, upper, initial guess (datasheet-class, not the truth)
PARAMS = (
    ("coulomb_1", "N m", 0.0, 0.02, 2.0e-3),
    ("coulomb_2", "N m", 0.0, 0.005, 0.4e-3),
    ("breakaway_1", "N m", 0.0, 0.03, 3.0e-3),
    ("breakaway_2", "N m", 0.0, 0.0075, 0.6e-3),
    ("stribeck_velocity", "rad/s", 1e-3, 1.0, 0.1),
    ("viscous_1", "N m s/rad", 0.0, 0.01, None),       # None: the rig file's D_j (Table 3.1)
    ("viscous_2", "N m s/rad", 0.0, 0.002, None),
    ("delay", "Ts", 0.0, 1.0, 0.5),
    ("lag_1", "s", 0.0, 0.01, 1.0 / (2 * math.pi * 500.0)),
    ("lag_2", "s", 0.0, 0.01, 1.0 / (2 * math.pi * 500.0)),
    ("torque_constant_ratio_1", "", 0.5, 1.5, 1.0),
    ("torque_constant_ratio_2", "", 0.5, 1.5, 1.0),
    ("stiffness", "N m/rad", 0.05, 20.0, 1.0),
    ("damping", "N m s/rad", 0.0, 0.01, 1e-4),
    ("motor_inertia", "kg m^2", 1e-7, 1e-3, 1e-5),
)
NAMES = tuple(p[0] for p in PARAMS)
N_RIGID = 12                  # parameters of the model without compliance (the first 12)
BRISTLES = ((30.0, 6.0), (0.08, 0.015))    # σ0, σ1 per joint: the rig file's datasheet values (fixed)
MODE_STARTS_HZ = (15.0, 25.0, 40.0)         # motor-side frequencies sqrt(k/J_m)/2π of the compliant fit's starts
J_M_START = 2e-5                            # kg m², the starts' motor inertia
START_NFEV = 30
RSS_TOL = 0.05                              # relative residual-sum margin of an equally good other minimum
DELAY, LAGS = NAMES.index("delay"), (NAMES.index("lag_1"), NAMES.index("lag_2"))
LAG_CONFOUNDED = 0.25                       # lags up to this fraction of Ts act only through d·Ts + T_j ([ID-DL])
CONTINUE_TOL = 0.10                         # short-fit residual-sum margin within which a start is continued


class IdentificationError(UserError, ValueError):
    """A bag that cannot be identified (the message says why)."""


@nb.njit(cache=True)
def k_simulate(p, th, comp, nuis, starts, L, U, qb, nsub, Ts, s0, s1, out):
    """Encoder predictions ``out[w, 0..L, :]`` of every window (module docstring).

    ``p`` the packed rigid parameters (D replaced by θ's viscous terms here), ``th`` the 15
    physical parameters (:data:`PARAMS`), ``comp`` compliance on, ``nuis[w]`` the window's initial
    (q1, q2, q̇1, q̇2, θ_m − q2, θ̇_m − q̇2), ``starts[w]`` its first sample (≥ 1), ``U`` the
    commands (N, 2), ``qb`` the base angle (at rest), ``s0``/``s1`` the bristle parameters.
    """
    pp = p.copy()
    pp[8], pp[9] = th[5], th[6]
    h = Ts / nsub
    hh = 0.5 * h
    ndf = th[7] * nsub
    fc1, fc2, fs1, fs2, vs = th[0], th[1], th[2], th[3], th[4]
    T1m, T2m, kt1, kt2 = th[8], th[9], th[10], th[11]
    ck, cc, cj = th[12], th[13], th[14]
    for w in range(starts.shape[0]):
        k0 = starts[w]
        q1, q2, v1, v2 = nuis[w, 0], nuis[w, 1], nuis[w, 2], nuis[w, 3]
        th2, om = q2 + nuis[w, 4], v2 + nuis[w, 5]
        m1, m2 = kt1 * U[k0 - 1, 0], kt2 * U[k0 - 1, 1]
        w2 = om if comp else v2
        g1 = fc1 + (fs1 - fc1) * math.exp(-(v1 / vs) ** 2)
        g2 = fc2 + (fs2 - fc2) * math.exp(-(w2 / vs) ** 2)
        z1 = math.copysign(g1 / s0[0], v1) if v1 != 0.0 else 0.0
        z2 = math.copysign(g2 / s0[1], w2) if w2 != 0.0 else 0.0
        out[w, 0, 0], out[w, 0, 1] = q1, q2
        for j in range(L):
            k = k0 + j
            for i in range(nsub):
                a = min(max(ndf - i, 0.0), 1.0)
                c1 = a * U[k - 1, 0] + (1.0 - a) * U[k, 0]
                c2 = a * U[k - 1, 1] + (1.0 - a) * U[k, 1]
                m1, a1 = k_current_loop(m1, kt1 * c1, h, T1m)
                m2, a2 = k_current_loop(m2, kt2 * c2, h, T2m)
                z1, F1 = k_lugre_update(z1, v1, h, fc1, fs1, vs, s0[0], s1[0], 0.0)
                z2, F2 = k_lugre_update(z2, om if comp else v2, h, fc2, fs2, vs, s0[1], s1[1], 0.0)
                T1, T2 = a1 - F1, a2 - F2
                if comp:
                    ts = ck * (th2 - q2) + cc * (om - v2)
                    k1a1, k1a2 = k_forward(pp, q1, q2, v1, v2, qb, 0.0, 0.0, T1, ts)
                    k1w = (T2 - ts) / cj
                    q1b, q2b, v1b, v2b, thb, omb = (q1 + hh * v1, q2 + hh * v2, v1 + hh * k1a1, v2 + hh * k1a2,
                                                    th2 + hh * om, om + hh * k1w)
                    ts = ck * (thb - q2b) + cc * (omb - v2b)
                    k2a1, k2a2 = k_forward(pp, q1b, q2b, v1b, v2b, qb, 0.0, 0.0, T1, ts)
                    k2w = (T2 - ts) / cj
                    q1c, q2c, v1c, v2c, thc, omc = (q1 + hh * v1b, q2 + hh * v2b, v1 + hh * k2a1, v2 + hh * k2a2,
                                                    th2 + hh * omb, om + hh * k2w)
                    ts = ck * (thc - q2c) + cc * (omc - v2c)
                    k3a1, k3a2 = k_forward(pp, q1c, q2c, v1c, v2c, qb, 0.0, 0.0, T1, ts)
                    k3w = (T2 - ts) / cj
                    q1d, q2d, v1d, v2d, thd, omd = (q1 + h * v1c, q2 + h * v2c, v1 + h * k3a1, v2 + h * k3a2,
                                                    th2 + h * omc, om + h * k3w)
                    ts = ck * (thd - q2d) + cc * (omd - v2d)
                    k4a1, k4a2 = k_forward(pp, q1d, q2d, v1d, v2d, qb, 0.0, 0.0, T1, ts)
                    k4w = (T2 - ts) / cj
                    s = h / 6.0
                    q1 += s * (v1 + 2.0 * v1b + 2.0 * v1c + v1d)
                    q2 += s * (v2 + 2.0 * v2b + 2.0 * v2c + v2d)
                    th2 += s * (om + 2.0 * omb + 2.0 * omc + omd)
                    v1 += s * (k1a1 + 2.0 * k2a1 + 2.0 * k3a1 + k4a1)
                    v2 += s * (k1a2 + 2.0 * k2a2 + 2.0 * k3a2 + k4a2)
                    om += s * (k1w + 2.0 * k2w + 2.0 * k3w + k4w)
                else:
                    k1a1, k1a2 = k_forward(pp, q1, q2, v1, v2, qb, 0.0, 0.0, T1, T2)
                    q1b, q2b, v1b, v2b = q1 + hh * v1, q2 + hh * v2, v1 + hh * k1a1, v2 + hh * k1a2
                    k2a1, k2a2 = k_forward(pp, q1b, q2b, v1b, v2b, qb, 0.0, 0.0, T1, T2)
                    q1c, q2c, v1c, v2c = q1 + hh * v1b, q2 + hh * v2b, v1 + hh * k2a1, v2 + hh * k2a2
                    k3a1, k3a2 = k_forward(pp, q1c, q2c, v1c, v2c, qb, 0.0, 0.0, T1, T2)
                    q1d, q2d, v1d, v2d = q1 + h * v1c, q2 + h * v2c, v1 + h * k3a1, v2 + h * k3a2
                    k4a1, k4a2 = k_forward(pp, q1d, q2d, v1d, v2d, qb, 0.0, 0.0, T1, T2)
                    s = h / 6.0
                    q1 += s * (v1 + 2.0 * v1b + 2.0 * v1c + v1d)
                    q2 += s * (v2 + 2.0 * v2b + 2.0 * v2c + v2d)
                    v1 += s * (k1a1 + 2.0 * k2a1 + 2.0 * k3a1 + k4a1)
                    v2 += s * (k1a2 + 2.0 * k2a2 + 2.0 * k3a2 + k4a2)
            out[w, j + 1, 0], out[w, j + 1, 1] = q1, q2
            if not (math.isfinite(q1) and math.isfinite(q2)):
                for jj in range(j + 1, L + 1):
                    out[w, jj, 0], out[w, jj, 1] = 1e3, 1e3
                break


def record_from_run(run: dict) -> dict:
    """What a real rig records, from :func:`obm_control.baglog.read_run`'s result: encoder readings
    (N, 3) [qb, q1, q2], the commanded torques (N, 2) (the controller's τ saturated at the limits it
    knows), Ts, the rigid parameters the user knows (rig file, payload), the encoder resolution."""
    from obm_plant.params import with_payload
    sc, log = run["scenario"], run["log"]
    nominal = run["nominal"]
    lim = np.asarray(nominal.tau_max, dtype=float) * float(sc.torque_limit_scale)
    cmd = np.clip(np.asarray(log["tau_raw"], dtype=float), -lim, lim)
    return {"enc": np.asarray(log["enc"], dtype=float), "cmd": cmd, "Ts": float(sc.Ts),
            "params": with_payload(nominal, sc.payload_width_mm), "res": float(sc.encoder_res),
            "tau_limit": lim, "scenario": sc.name}


def _initial_theta(params) -> np.ndarray:
    th = np.array([p[4] if p[4] is not None else 0.0 for p in PARAMS])
    th[5], th[6] = params.D1, params.D2
    return th


def _windows(enc, Ts, skip_s, window, part=None):
    n = enc.shape[0]
    k0 = max(1, int(round(skip_s / Ts)))
    starts = np.arange(k0, n - window, window, dtype=np.int64)
    if starts.size < 4:
        raise IdentificationError(f"the record has {n} samples: too short for windows of {window} samples "
                                  f"after {skip_s:g} s (at least 4 windows)")
    if part is not None:                 # the first or the second half of the windows (split-half check)
        half = starts.size // 2
        starts = starts[:half] if part == 0 else starts[half:]
    return starts


def _fit(rec, *, compliance, window, skip_s, nsub, theta0=None, free=None, max_nfev=60, part=None):
    """One least-squares fit; returns the estimate, covariance, residuals and diagnostics."""
    from scipy.optimize import least_squares
    from scipy.sparse import lil_matrix
    enc, U, Ts, res = rec["enc"], rec["cmd"], rec["Ts"], rec["res"]
    p = rec["params"].packed()
    qb = float(np.median(enc[:, 0]))
    starts = _windows(enc, Ts, skip_s, window, part)
    W, L = starts.size, window
    Y = np.stack([enc[s:s + L + 1, 1:3] for s in starts])            # (W, L+1, 2)
    th0 = _initial_theta(rec["params"]) if theta0 is None else np.array(theta0, dtype=float)
    npar = len(PARAMS) if compliance else N_RIGID
    free = list(range(npar)) if free is None else [i for i in free if i < npar]
    lo = np.array([PARAMS[i][2] for i in free])
    hi = np.array([PARAMS[i][3] for i in free])
    scale = np.array([max(abs(th0[i]), 1e-3 * (PARAMS[i][3] - PARAMS[i][2])) for i in free])
    nn = 6 if compliance else 4
    # nuisance: initial state of each window from the encoders (central difference for the rates)
    nu0 = np.zeros((W, nn))
    for w, s in enumerate(starts):
        nu0[w, 0:2] = enc[s, 1:3]
        nu0[w, 2:4] = (enc[s + 1, 1:3] - enc[s - 1, 1:3]) / (2 * Ts)
    nscale = np.array([res, res, 0.1, 0.1, 1e-3, 0.1][:nn])
    s0 = np.array(BRISTLES[0], dtype=float)
    s1 = np.array(BRISTLES[1], dtype=float)
    out = np.zeros((W, L + 1, 2))
    nf = len(free)

    def unpack(x):
        th = th0.copy()
        th[free] = x[:nf] * scale
        nu = np.zeros((W, 6))
        nu[:, :nn] = x[nf:].reshape(W, nn) * nscale
        return th, nu

    def resid(x):
        th, nu = unpack(x)
        k_simulate(p, th, compliance, nu, starts, L, U, qb, nsub, Ts, s0, s1, out)
        return ((out - Y) / res).ravel()

    m = W * (L + 1) * 2
    sp = lil_matrix((m, nf + W * nn), dtype=int)
    sp[:, :nf] = 1
    rows_per = (L + 1) * 2
    for w in range(W):
        sp[w * rows_per:(w + 1) * rows_per, nf + w * nn:nf + (w + 1) * nn] = 1
    x0 = np.concatenate([np.clip(th0[free], lo, hi) / scale, (nu0 / nscale).ravel()])
    blo = np.concatenate([lo / scale, np.full(W * nn, -np.inf)])
    bhi = np.concatenate([hi / scale, np.full(W * nn, np.inf)])
    sol = least_squares(resid, x0, bounds=(blo, bhi), jac_sparsity=sp, x_scale="jac", method="trf",
                        max_nfev=max_nfev, xtol=1e-8, ftol=1e-9)
    r = resid(sol.x)
    J = sol.jac.toarray() if hasattr(sol.jac, "toarray") else np.asarray(sol.jac)
    n, ptot = r.size, sol.x.size
    rss = float(r @ r)
    s2 = rss / max(n - ptot, 1)
    JtJ = J.T @ J
    cov = s2 * np.linalg.pinv(JtJ, rcond=1e-13)
    cg = cov[:nf, :nf] * np.outer(scale, scale)
    th, _ = unpack(sol.x)
    # singular values of the column-normalised Jacobian of the physical parameters (nuisance projected out)
    Jg, Jn = J[:, :nf], J[:, nf:]
    Q, _ = np.linalg.qr(Jn)
    Jp = Jg - Q @ (Q.T @ Jg)
    colnorm = np.linalg.norm(Jp, axis=0)
    sv = np.linalg.svd(Jp / np.where(colnorm > 0, colnorm, 1.0), compute_uv=False)
    return {"theta": th, "free": free, "cov": cg, "residuals": r.reshape(W, L + 1, 2), "rss": rss, "n": n,
            "n_params": ptot, "n_physical": nf, "nfev": int(sol.nfev), "status": int(sol.status),
            "at_bound": [bool(abs(sol.x[i] * scale[i] - lo[i]) <= 1e-6 * (hi[i] - lo[i]) or
                              abs(sol.x[i] * scale[i] - hi[i]) <= 1e-6 * (hi[i] - lo[i])) for i in range(nf)],
            "singular_values": sv.tolist(), "windows": int(W)}


def ljung_box(resid: np.ndarray, lags: int = 10) -> dict:
    """Pooled Ljung–Box test of the residuals (W, L+1, 2): within-window autocorrelation per output,
    Q = n(n+2) Σ_k ρ_k²/(n − k) with n the samples per output; p-value from χ²(lags)."""
    from scipy.stats import chi2
    out = {}
    for j in range(resid.shape[2]):
        e = resid[:, :, j] - resid[:, :, j].mean(axis=1, keepdims=True)
        den = float(np.sum(e * e))
        n = e.size
        rho = np.array([float(np.sum(e[:, k:] * e[:, :-k])) / den for k in range(1, lags + 1)])
        Q = n * (n + 2) * float(np.sum(rho ** 2 / (n - np.arange(1, lags + 1))))
        out[f"q{j + 1}"] = {"Q": Q, "p_value": float(chi2.sf(Q, lags)), "rho_1": float(rho[0]),
                            "white_at_5pct": bool(chi2.sf(Q, lags) > 0.05)}
    return out


def _delay_lag_confounding(th, free, cov, Ts, halves=None):
    """[ID-DL] The delay d [Ts] and the current-loop lags T_j [s]: over a control interval the lag
    delays the torque's step by T_j (1 − e^{−(1−d)Ts/T_j}) ≈ T_j, so for T_j ≤ :data:`LAG_CONFOUNDED`·Ts
    the sampled record sees only d·Ts + T_j (the residual is second order in T_j/Ts; test
    ``test_delay_and_lag_act_through_their_sum``). Returns the names that are then not identifiable
    on their own, and per joint the effective delay d·Ts + T_j [s]: its σ is the larger of the
    Jacobian's (from ``cov``) and the two-half spread |s_A − s_B|/2 of the sums of ``halves`` (the
    parameters' rule; the Jacobian's alone is optimistic here: one record fitted with different BLAS
    kernels gave sums 0.7 ms apart with Jacobian intervals of ±0.03–0.3 ms)."""
    if Ts is None or DELAY not in free:
        return set(), {}
    a = free.index(DELAY)
    names, effective = set(), {}
    for j, lag in enumerate(LAGS, start=1):
        if lag not in free or th[lag] > LAG_CONFOUNDED * Ts:
            continue
        b = free.index(lag)
        g = np.zeros(len(free))
        g[a], g[b] = Ts, 1.0
        v = float(th[DELAY] * Ts + th[lag])
        sd_j = math.sqrt(max(float(g @ cov @ g), 0.0))
        e = {"value_s": v, "sd_jacobian_s": sd_j}
        sd = sd_j
        if halves is not None:
            hs = [float(h["theta"][DELAY] * Ts + h["theta"][lag]) for h in halves]
            e["halves_s"] = hs
            sd = max(sd_j, abs(hs[0] - hs[1]) / 2.0)
        e.update(sd_s=sd, ci95_s=[v - 1.96 * sd, v + 1.96 * sd])
        effective[f"joint_{j}"] = e
        names.update((NAMES[DELAY], NAMES[lag]))
    return names, effective


def _summary(fit: dict, rel_ci_max: float, corr_max: float, halves=None, Ts: float | None = None) -> dict:
    th, free, cov = fit["theta"], fit["free"], fit["cov"]
    sd_j = np.sqrt(np.maximum(np.diag(cov), 0.0))
    d = np.where(sd_j > 0, sd_j, 1.0)
    corr = cov / np.outer(d, d)
    if halves is not None:     # two-half jackknife: var(θ_A − θ_B) = 4 var(θ) for halves of the data
        split = np.abs(halves[0]["theta"][free] - halves[1]["theta"][free]) / 2.0
    else:
        split = np.zeros(len(free))
    sd = np.maximum(sd_j, split)
    confounded, effective = _delay_lag_confounding(th, free, cov, Ts, halves)
    est = {}
    for a, i in enumerate(free):
        name = NAMES[i]
        v, half = float(th[i]), 1.96 * float(sd[a])
        reasons = []
        if fit["at_bound"][a]:
            reasons.append("at a bound of its box")
        if abs(v) > 0 and half / abs(v) > rel_ci_max:
            reasons.append(f"95 % half-width {100 * half / abs(v):.0f} % of the estimate")
        partners = [NAMES[free[b]] for b in range(len(free)) if b != a and abs(corr[a, b]) > corr_max]
        if partners:
            reasons.append("|correlation| > %.2f with %s (only a combination is determined)"
                           % (corr_max, ", ".join(partners)))
        if name in confounded:
            reasons.append("the delay and a current-loop lag T_j well below Ts act on the sampled record "
                           "only through d·Ts + T_j (to first order in T_j/Ts): see effective_delays")
        if split[a] > sd_j[a]:
            reasons_note = "interval from the split-half spread (the Jacobian's is %.2g)" % (1.96 * sd_j[a])
        else:
            reasons_note = "interval from the Jacobian"
        est[name] = {"value": v, "unit": PARAMS[i][1], "ci95": [v - half, v + half], "sd": float(sd[a]),
                     "sd_jacobian": float(sd_j[a]), "identifiable": not reasons, "why_not": "; ".join(reasons),
                     "interval": reasons_note}
        if halves is not None:
            est[name]["halves"] = [float(halves[0]["theta"][i]), float(halves[1]["theta"][i])]
        if name.startswith("lag_"):
            est[name]["bandwidth_hz"] = 1.0 / (2 * math.pi * v) if v > 0 else math.inf
    n, rss, k = fit["n"], fit["rss"], fit["n_params"]
    return {"estimates": est, "effective_delays": effective, "correlation": {"names": [NAMES[i] for i in free],
                                              "matrix": np.round(corr, 4).tolist()},
            "rss": rss, "n_residuals": n, "n_params": k, "n_physical": fit["n_physical"],
            "windows": fit["windows"], "nfev": fit["nfev"], "rms_residual_counts": math.sqrt(rss / n),
            "bic": n * math.log(rss / n) + k * math.log(n), "aic": n * math.log(rss / n) + 2 * k,
            "singular_values": fit["singular_values"],
            "condition_number": float(fit["singular_values"][0] / max(fit["singular_values"][-1], 1e-300)),
            "whiteness": ljung_box(fit["residuals"])}


def _other_minima(summary: dict, fit: dict, others) -> None:
    """Profile-likelihood check over the starts: a start that ends within :data:`RSS_TOL` of the best
    residual sum with a parameter more than 10 % away makes that parameter not identifiable (the cost
    has two minima the data cannot tell apart). A start's RSS is an upper bound (a short fit, or a
    continued one stopped at its budget)."""
    est = summary["estimates"]
    summary["other_minima"] = []
    for f, t in others:
        rel = t["rss"] / fit["rss"] - 1.0
        summary["other_minima"].append({"start_hz": f, "rss_excess": rel,
                                        "theta": {NAMES[i]: float(t["theta"][i]) for i in fit["free"]}})
        if rel > RSS_TOL:
            continue
        for i in fit["free"]:
            e = est[NAMES[i]]
            alt, v = float(t["theta"][i]), e["value"]
            if abs(alt - v) > 0.10 * abs(v):
                why = (f"another minimum (start {f:g} Hz) at {alt:.4g} with a residual sum only "
                       f"{100 * rel:+.1f} % from the best")
                e["why_not"] = "; ".join(x for x in (e["why_not"], why) if x)
                e["identifiable"] = False


def identify_record(rec: dict, *, window: int = 20, skip_s: float = 2.0, nsub: int = 10,
                    orders=("rigid", "compliant"), rel_ci_max: float = 0.10, corr_max: float = 0.95,
                    max_nfev: int = 60, split_half: bool = True) -> dict:
    """Identification of a record (:func:`record_from_run`): one fit per model order, the BIC choice."""
    enc = rec["enc"]
    if np.ptp(enc[:, 0]) > 0.0:
        raise IdentificationError("the base moved during the record (its encoder changed): identification needs "
                                  "the base at rest (scenario oscillation: none, as config/scenarios/identify.yaml)")
    t0 = time.perf_counter()
    fits = {}
    theta0 = _initial_theta(rec["params"])
    starts_tried = {}
    for order in orders:
        if order not in ("rigid", "compliant"):
            raise IdentificationError(f"model order {order!r} is unknown; allowed: rigid, compliant")
        th_start = theta0
        if order == "compliant":
            # the two-mass mode makes the cost multimodal in (k, J_m): short fits from a few motor-side
            # frequencies sqrt(k/J_m)/2π, the best ones continued
            tried = []
            for f in MODE_STARTS_HZ:
                th = theta0.copy()
                th[14] = J_M_START
                th[12] = J_M_START * (2 * math.pi * f) ** 2
                short = _fit(rec, compliance=True, window=window, skip_s=skip_s, nsub=nsub, theta0=th,
                             max_nfev=START_NFEV)
                starts_tried[f"{f:g} Hz"] = math.sqrt(short["rss"] / short["n"])
                tried.append((f, short))
            # every start whose short fit is within CONTINUE_TOL of the best is continued and the lowest
            # final residual kept: short fits that end in a near tie are ordered by rounding (the BLAS
            # kernel), and the runner-up can be the one that ends lower
            rss_min = min(t["rss"] for _, t in tried)
            cont = [(f, _fit(rec, compliance=True, window=window, skip_s=skip_s, nsub=nsub, theta0=t["theta"],
                             max_nfev=max_nfev)) for f, t in tried if t["rss"] <= (1 + CONTINUE_TOL) * rss_min]
            tried = [(f, next((c for fc, c in cont if fc == f), t)) for f, t in tried]
            best = fit = min((c for _, c in cont), key=lambda c: c["rss"])
        else:
            fit = _fit(rec, compliance=False, window=window, skip_s=skip_s, nsub=nsub, theta0=th_start,
                       max_nfev=max_nfev)
        halves = None
        if split_half:
            halves = [_fit(rec, compliance=order == "compliant", window=window, skip_s=skip_s, nsub=nsub,
                           theta0=fit["theta"], max_nfev=max_nfev, part=part) for part in (0, 1)]
        fits[order] = _summary(fit, rel_ci_max, corr_max, halves, Ts=rec["Ts"])
        if order == "compliant":
            fits[order]["mode_starts_rms_counts"] = starts_tried
            fits[order]["mode_starts_continued"] = [f"{f:g} Hz" for f, _ in cont]
            _other_minima(fits[order], fit, [(f, t) for f, t in tried if t is not best])
    chosen = min(fits, key=lambda o: fits[o]["bic"])
    out = {"models": fits, "chosen_model": chosen, "wall_s": time.perf_counter() - t0,
           "method": "output error, multiple shooting (windows of %d samples), scipy least_squares; "
                     "95 %% intervals from max(s^2 (J^T J)^-1, split-half spread); multistart over the "
                     "link-2 mode; BIC over model orders" % window,
           "fixed": {"bristle_stiffness_Nm_rad": list(BRISTLES[0]), "bristle_damping_Nms_rad": list(BRISTLES[1]),
                     "rigid_body": "Table 3.1 (the bag's rig file) with the scenario's payload"}}
    if len(fits) == 2:
        out["delta_bic_rigid_minus_compliant"] = fits["rigid"]["bic"] - fits["compliant"]["bic"]
    best = fits[chosen]["estimates"]
    out["identifiable"] = sorted(k for k, v in best.items() if v["identifiable"])
    out["not_identifiable"] = {k: v["why_not"] for k, v in best.items() if not v["identifiable"]}
    return out


def run(*, bag, window: int = 20, skip_s: float = 2.0, orders=("rigid", "compliant"), max_nfev: int = 60,
        split_half: bool = True) -> dict:
    """Identify the lab effects from a bag (module docstring).

    Parameters
    ----------
    bag : path
        An MCAP bag of an excitation run (``obm rig config/scenarios/identify.yaml`` or a headless run
        written by :func:`obm_control.baglog.write_headless_bag`).
    window : int
        Samples per multiple-shooting window.
    skip_s : float
        Seconds at the start left out (the reference's fade-in).
    orders : sequence of {"rigid", "compliant"}
        Model orders fitted (BIC chooses).
    max_nfev : int
        Function-evaluation budget of each fit.

    Returns
    -------
    dict
        ``models`` (per order: ``estimates`` with value, ci95, identifiable, why_not; correlation,
        singular values, BIC, whiteness), ``chosen_model``, ``identifiable``, ``not_identifiable``.
    """
    from .baglog import read_run
    runrec = read_run(bag)
    rec = record_from_run(runrec)
    out = identify_record(rec, window=window, skip_s=skip_s, orders=tuple(orders), max_nfev=max_nfev,
                          split_half=split_half)
    out["bag"] = str(bag)
    out["scenario"] = rec["scenario"]
    return out
