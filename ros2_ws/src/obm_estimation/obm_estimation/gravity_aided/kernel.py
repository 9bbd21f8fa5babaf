"""Compiled EKF of ``method: gravity_aided``: the arm's dynamics [2.1]–[2.6] with the base as states.

State x = [q1, q2, q̇1, q̇2, x_b (n_b), Δm2] (n = 5 + n_b). Continuous model over one control
period, the applied torque τ held (zero-order hold, the commanded torque clipped to the limits):

    q̈  = M(q)⁻¹ (τ − C q̇ − D q̇ − G(q, qb) − H(q, q̇, q̇b, q̈b)) + M⁻¹ w_τ        [2.1]–[2.6]
    ẋ_b = A_b x_b + w_b,   qb = x_b[0],  q̇b = x_b[1],  q̈b = c_bᵀ x_b        (linear base model)
    d(Δm2)/dt = w_m                                        (payload mass change, [3.3]–[3.6])

The base model is a parameter: the estimator's own (white jerk, x_b = [qb, q̇b, q̈b], A_b the
triple integrator, c_b = [0, 0, 1]) or, for the bounds, the true ship + narrowband force
(:func:`obm_estimation.bounds.ship_force_model`, c_b = [−k, −d, 1, 0, 0]); Q_b is its discrete
process-noise covariance, the gyro row h_b (q̇b, plus a bias state if the model has one).

with the parameters of the payload Δm2 = m2 − m2n from [3.3]–[3.4] (:func:`k_payload`), so G, H and
M carry the payload the filter estimates. The base coupling H uses the filter's own q̇b and q̈b
(tangential and centripetal terms at the joint-1 offset (Lx, Ly)): q̈b is a state, never a
difference of gyro samples. w_τ is the torque the model does not know (friction, torque-constant
error, …) as white noise of intensity S_τ per joint [N² m² s]; that is the place where a lab profile's
friction / torque-constant uncertainty enters (docs/estimation.md).

Measurements z = [q1_enc, q2_enc, y_gyro] = [q1, q2, h_bᵀ x_b] + v, v ~ N(0, diag(r_enc, r_enc, r_gyro)):
linear. The time update integrates the model by RK4 over Ts; its Jacobian is taken by forward
differences of the RK4 map (n + 1 RK4 maps per sample). Measurement update in Joseph form; the payload row
of the gain is zeroed in ``consider`` mode (Schmidt–Kalman: Δm2 is carried as uncertainty, not
estimated).
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from obm_plant.dynamics import k_forward, k_mass

_JIT = dict(cache=True)


@nb.njit(**_JIT)
def k_payload(pn, l2, rho, dm2, p):
    """Packed parameters ``p`` of the payload m2 = m2n + Δm2 from the nominal ``pn`` ([3.3]–[3.4])."""
    for i in range(pn.shape[0]):
        p[i] = pn[i]
    m2n, a2n, J2n = pn[3], pn[5], pn[1]
    lo = -0.5 * m2n
    if dm2 < lo:
        dm2 = lo
    m2 = m2n + dm2
    a2 = a2n + dm2 * (l2 - a2n) / m2                           # [3.3]
    M2 = m2n * a2n * a2n + J2n + dm2 * (rho + l2 * l2)        # [3.4]
    p[1] = M2 - m2 * a2 * a2
    p[3] = m2
    p[5] = a2


@nb.njit(**_JIT)
def k_deriv(pn, l2, rho, p, Ab, cb, x, tau1, tau2, d):
    """ẋ of the model at x (τ held). With friction states (``pn[13]`` = 2, after the base states):
    τ_i − F_i tanh(q̇_i / v_s), v_s = ``pn[14]`` (Coulomb friction of unknown level F_i). With
    ``pn[16]`` = c ≠ 0 (a hull model, x_b = [qb, q̇b, …]): the hull's cubic stiffness [7.29], −c qb³
    added to q̈b, in the base row and in the acceleration the arm sees ([GA-SHIP])."""
    n = x.shape[0]
    nb_ = Ab.shape[0]
    k_payload(pn, l2, rho, x[n - 1], p)
    ddqb = 0.0
    for i in range(nb_):
        ddqb += cb[i] * x[4 + i]
    cub = pn[16] * x[4] * x[4] * x[4] if pn.shape[0] > 16 else 0.0
    ddqb -= cub
    nf = int(pn[13]) if pn.shape[0] > 13 else 0
    if nf:
        jf = 4 + nb_
        tau1 = tau1 - x[jf] * math.tanh(x[2] / pn[14])
        tau2 = tau2 - x[jf + 1] * math.tanh(x[3] / pn[14])
    a1, a2 = k_forward(p, x[0], x[1], x[2], x[3], x[4], x[5], ddqb, tau1, tau2)
    d[0] = x[2]
    d[1] = x[3]
    d[2] = a1
    d[3] = a2
    for i in range(nb_):
        s = 0.0
        for j in range(nb_):
            s += Ab[i, j] * x[4 + j]
        d[4 + i] = s
    d[5] -= cub
    for i in range(4 + nb_, n):
        d[i] = 0.0


@nb.njit(**_JIT)
def k_rk4(pn, l2, rho, p, Ab, cb, x, tau1, tau2, Ts, out, w):
    """One RK4 step of the model over Ts (τ held); ``w``: (5, n) work array."""
    n = x.shape[0]
    k1, k2, k3, k4, xt = w[0], w[1], w[2], w[3], w[4]
    k_deriv(pn, l2, rho, p, Ab, cb, x, tau1, tau2, k1)
    for i in range(n):
        xt[i] = x[i] + 0.5 * Ts * k1[i]
    k_deriv(pn, l2, rho, p, Ab, cb, xt, tau1, tau2, k2)
    for i in range(n):
        xt[i] = x[i] + 0.5 * Ts * k2[i]
    k_deriv(pn, l2, rho, p, Ab, cb, xt, tau1, tau2, k3)
    for i in range(n):
        xt[i] = x[i] + Ts * k3[i]
    k_deriv(pn, l2, rho, p, Ab, cb, xt, tau1, tau2, k4)
    for i in range(n):
        out[i] = x[i] + Ts / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@nb.njit(**_JIT)
def k_ekf_step(pn, l2, rho, Ab, cb, Qb, hb, x, P, tau1, tau2, z1, z2, y, use_gyro, Ts, s_tau1, s_tau2, s_m,
               r_enc, r_gyro, consider, work, F, Pn, out):
    """Time update from t_{k−1} to t_k with τ_{k−1} (Ts = 0: none), then the update with z_k.

    ``x`` (n,), ``P`` (n, n) are updated in place; ``work`` (9, n), ``F``, ``Pn`` (n, n) scratch.
    ``Qb``: the base model's discrete process noise over Ts. ``out`` (12): [ν1, ν2, ν3, NIS, σ_qb²,
    ln det S, q̂b, q̂̇b, q̂̈b, Δm̂2, P_m2, –]. Returns 0, 1 when the innovation covariance is not
    positive (the update is skipped) or 2 when the state or covariance became non-finite.
    """
    n = x.shape[0]
    nb_ = Ab.shape[0]
    im = n - 1
    p = np.empty(pn.shape[0])
    xn = work[6]
    xp = work[7]
    w = work[:5]
    if Ts > 0.0:
        # --- time update: RK4 map and its forward-difference Jacobian
        k_rk4(pn, l2, rho, p, Ab, cb, x, tau1, tau2, Ts, xn, w)
        for j in range(n):
            h = 1e-6 * max(1.0, abs(x[j])) if j != im else 1e-7
            for i in range(n):
                xp[i] = x[i]
            xp[j] += h
            k_rk4(pn, l2, rho, p, Ab, cb, xp, tau1, tau2, Ts, work[8], w)
            for i in range(n):
                F[i, j] = (work[8][i] - xn[i]) / h
        for i in range(n):
            for j in range(n):
                s = 0.0
                for k in range(n):
                    s += F[i, k] * P[k, j]
                Pn[i, j] = s
        for i in range(n):
            for j in range(i, n):
                s = 0.0
                for k in range(n):
                    s += Pn[i, k] * F[j, k]
                P[i, j] = s
                P[j, i] = s
        # process noise: joint torque noise through M⁻¹ (integrated white acceleration), base, payload
        k_payload(pn, l2, rho, x[im], p)
        M11, M12, M22 = k_mass(p, x[1])
        det = M11 * M22 - M12 * M12
        i11, i12, i22 = M22 / det, -M12 / det, M11 / det
        W11 = i11 * i11 * s_tau1 + i12 * i12 * s_tau2
        W12 = i11 * i12 * s_tau1 + i12 * i22 * s_tau2
        W22 = i12 * i12 * s_tau1 + i22 * i22 * s_tau2
        a, b, c = Ts * Ts * Ts / 3.0, Ts * Ts / 2.0, Ts
        P[0, 0] += a * W11
        P[0, 1] += a * W12
        P[1, 0] += a * W12
        P[1, 1] += a * W22
        P[0, 2] += b * W11
        P[2, 0] += b * W11
        P[0, 3] += b * W12
        P[3, 0] += b * W12
        P[1, 2] += b * W12
        P[2, 1] += b * W12
        P[1, 3] += b * W22
        P[3, 1] += b * W22
        P[2, 2] += c * W11
        P[2, 3] += c * W12
        P[3, 2] += c * W12
        P[3, 3] += c * W22
        for i in range(nb_):
            for j in range(nb_):
                P[4 + i, 4 + j] += Qb[i, j]
        P[im, im] += s_m * Ts
        if pn.shape[0] > 13:
            for i in range(int(pn[13])):
                P[4 + nb_ + i, 4 + nb_ + i] += pn[15] * Ts
        for i in range(n):
            x[i] = xn[i]
    # --- measurement update: rows q1, q2 and the gyro h_bᵀ x_b (only when ``use_gyro``)
    m = 3 if use_gyro else 2
    Hm = np.zeros((3, n))
    Hm[0, 0] = 1.0
    Hm[1, 1] = 1.0
    yh = 0.0
    for i in range(nb_):
        Hm[2, 4 + i] = hb[i]
        yh += hb[i] * x[4 + i]
    nu = np.array([z1 - x[0], z2 - x[1], y - yh])
    rr = np.array([r_enc, r_enc, r_gyro])
    for i in range(2):                       # a non-finite encoder reading carries no information
        if not math.isfinite(nu[i]):
            nu[i] = 0.0
            rr[i] = 1e30
    PH = np.zeros((n, 3))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for k in range(n):
                s += P[i, k] * Hm[j, k]
            PH[i, j] = s
    S = np.zeros((m, m))
    for i in range(m):
        for j in range(m):
            s = 0.0
            for k in range(n):
                s += Hm[i, k] * PH[k, j]
            S[i, j] = s
        S[i, i] += rr[i]
    for i in range(m):
        for j in range(m):
            if not math.isfinite(S[i, j]):
                out[3] = math.nan
                return 1
    if S[0, 0] <= 0.0 or S[1, 1] <= 0.0:
        out[3] = math.nan
        return 1
    Si = np.linalg.inv(S)
    out[5] = math.log(np.linalg.det(S))
    nis = 0.0
    for i in range(m):
        for j in range(m):
            nis += nu[i] * Si[i, j] * nu[j]
    if not (nis >= 0.0) or not math.isfinite(nis):
        out[3] = math.nan
        return 1
    K = np.zeros((n, 3))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for k in range(m):
                s += PH[i, k] * Si[k, j]
            K[i, j] = s
    if consider:
        for j in range(m):
            K[im, j] = 0.0
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += K[i, j] * nu[j]
        x[i] += s
    # Joseph form: P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ
    A = np.eye(n)
    for i in range(n):
        for k in range(n):
            s = 0.0
            for j in range(m):
                s += K[i, j] * Hm[j, k]
            A[i, k] -= s
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += A[i, k] * P[k, j]
            Pn[i, j] = s
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for k in range(n):
                s += Pn[i, k] * A[j, k]
            for k in range(m):
                s += K[i, k] * rr[k] * K[j, k]
            P[i, j] = s
            P[j, i] = s
    out[0], out[1], out[2] = nu[0], nu[1], nu[2]
    out[3] = nis
    out[4] = P[4, 4]
    dd = 0.0
    for i in range(nb_):
        dd += cb[i] * x[4 + i]
    out[6], out[7], out[8], out[9], out[10] = x[4], x[5], dd, x[im], P[im, im]
    for i in range(n):
        if not math.isfinite(x[i]):
            return 2
        for j in range(n):
            if not math.isfinite(P[i, j]):
                return 2
    return 0


@nb.njit(**_JIT)
def k_bank_step(pns, l2, rho, Abs, cbs, Qbs, hbs, X, P, tau1, tau2, z1, z2, y, use_gyro, Ts, s_tau1, s_tau2, s_m,
                r_enc, r_gyro, consider, works, Fs, Pns, outs, fails):
    """:func:`k_ekf_step` of every member of a bank whose members have one size, in one call (their
    arrays stacked along the first axis); ``fails[i]`` its return value."""
    for i in range(X.shape[0]):
        fails[i] = k_ekf_step(pns[i], l2, rho, Abs[i], cbs[i], Qbs[i], hbs[i], X[i], P[i], tau1, tau2, z1, z2, y,
                              use_gyro, Ts, s_tau1, s_tau2, s_m, r_enc, r_gyro, consider, works[i], Fs[i], Pns[i],
                              outs[i])


@nb.njit(**_JIT)
def k_combine(outs, fails, L, a_lik, res):
    """The bank's likelihood combination after one step of every member (rows of ``outs`` as written
    by :func:`k_ekf_step`): L_m ← a L_m − ½(NIS + ln det S) (a failed member gets min L), weights
    ∝ exp(L − max L). ``res`` ← [q̂b, q̂̇b, q̂̈b, Δm̂2, σ_qb², index of the highest weight, its NIS,
    its P_m2], the weights in ``res[8:]``."""
    M = outs.shape[0]
    lo = L[0]
    for i in range(M):
        lo = min(lo, L[i])
    for i in range(M):
        if fails[i]:
            L[i] = lo
        else:
            L[i] = a_lik * L[i] - 0.5 * (outs[i, 3] + outs[i, 5])
    mx = L[0]
    for i in range(M):
        mx = max(mx, L[i])
    tot = 0.0
    for i in range(M):
        res[8 + i] = math.exp(L[i] - mx)
        tot += res[8 + i]
    q = dq = dd = dm = 0.0
    best = 0
    for i in range(M):
        w = res[8 + i] / tot
        res[8 + i] = w
        q += w * outs[i, 6]
        dq += w * outs[i, 7]
        dd += w * outs[i, 8]
        dm += w * outs[i, 9]
        if w > res[8 + best]:
            best = i
    var = 0.0
    for i in range(M):
        var += res[8 + i] * (outs[i, 4] + (outs[i, 6] - q) ** 2)
    res[0], res[1], res[2], res[3], res[4] = q, dq, dd, dm, var
    res[5], res[6], res[7] = best, outs[best, 3], outs[best, 10]


@nb.njit(**_JIT)
def k_ekf_run(pn, l2, rho, Ab, cb, Qb, hb, x, P, tau, z, y, Ts, s_tau1, s_tau2, s_m, r_enc, r_gyro, consider,
              tau_max1, tau_max2, rec, k0, k1):
    """Samples k0 ≤ k < k1 of an offline run (0, K: all). ``tau`` (K, 2): the torque *commanded* at each
    sample (applied over the following period after clipping), ``z`` (K, 2) encoder readings, ``y`` (K,)
    gyro. ``rec`` (K, 7): q̂b, q̂̇b, q̂̈b, Δm̂2, σ_qb, NIS, ln det S per sample (rows k0…k1−1 written).
    Sample 0 is the measurement update only; a later k0 continues from ``x``, ``P`` at sample k0 − 1."""
    n = x.shape[0]
    nb_ = Ab.shape[0]
    work = np.zeros((9, n))
    F = np.zeros((n, n))
    Pn = np.zeros((n, n))
    out = np.zeros(12)
    for k in range(k0, k1):
        if k == 0:
            t1 = 0.0
            t2 = 0.0
            dt = 0.0
        else:
            t1 = min(max(tau[k - 1, 0], -tau_max1), tau_max1)
            t2 = min(max(tau[k - 1, 1], -tau_max2), tau_max2)
            dt = Ts
        yk = y[k]
        ok = math.isfinite(yk)
        k_ekf_step(pn, l2, rho, Ab, cb, Qb, hb, x, P, t1, t2, z[k, 0], z[k, 1], yk if ok else 0.0, ok, dt,
                   s_tau1, s_tau2, s_m, r_enc, r_gyro, consider, work, F, Pn, out)
        dd = 0.0
        for i in range(nb_):
            dd += cb[i] * x[4 + i]
        rec[k, 0] = x[4]
        rec[k, 1] = x[5]
        rec[k, 2] = dd
        rec[k, 3] = x[n - 1]
        rec[k, 4] = math.sqrt(max(P[4, 4], 0.0))
        rec[k, 5] = out[3]
        rec[k, 6] = out[5]


def jerk_model(s_jerk: float, Ts: float):
    """The estimator's base model: x_b = [qb, q̇b, q̈b], white jerk of intensity ``s_jerk`` [rad²/s⁵]:
    (A_b, c_b, Q_b over Ts, h_b)."""
    Ab = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    T = Ts
    Qb = s_jerk * np.array([[T ** 5 / 20, T ** 4 / 8, T ** 3 / 6], [T ** 4 / 8, T ** 3 / 3, T ** 2 / 2],
                            [T ** 3 / 6, T ** 2 / 2, T]])
    return Ab, np.array([0.0, 0.0, 1.0]), Qb, np.array([0.0, 1.0, 0.0])


def van_loan_q(Ab, G, Ts: float):
    """Discrete process-noise covariance over Ts of ẋ = A_b x + w, E[w wᵀ] = G δ (Van Loan)."""
    from scipy.linalg import expm
    n = Ab.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:], M[n:, n:] = -Ab, G, Ab.T
    E = expm(M * Ts)
    Phi = E[n:, n:].T
    Q = Phi @ E[:n, n:]
    return 0.5 * (Q + Q.T)


def band_model(omega_c: float, zeta_c: float, sigma_ddqb: float, Ts: float):
    """Base model with a band-limited acceleration: x_b = [qb, q̇b, q̈b, q⃛b],
    d(q⃛b)/dt = −ω_c² q̈b − 2 ζ_c ω_c q⃛b + w, the intensity chosen so that the stationary σ of q̈b is
    ``sigma_ddqb`` (S = 4 ζ_c ω_c³ σ²). (A_b, c_b, Q_b over Ts, h_b, P0_b)."""
    Ab = np.zeros((4, 4))
    Ab[0, 1] = Ab[1, 2] = Ab[2, 3] = 1.0
    Ab[3, 2], Ab[3, 3] = -omega_c ** 2, -2.0 * zeta_c * omega_c
    S = 4.0 * zeta_c * omega_c ** 3 * sigma_ddqb ** 2
    G = np.zeros((4, 4))
    G[3, 3] = S
    P0 = np.array([0.0, 1e-2, sigma_ddqb ** 2, (omega_c * sigma_ddqb) ** 2])
    return Ab, np.array([0.0, 0.0, 1.0, 0.0]), van_loan_q(Ab, G, Ts), np.array([0.0, 1.0, 0.0, 0.0]), P0


def roll_model(omega_0: float, zeta_0: float, omega_f: float, zeta_f: float, sigma_f: float, Ts: float):
    """Base model of a rolling hull: q̈b = −ω_0² qb − 2 ζ_0 ω_0 q̇b + f, the roll moment f a
    band-limited process (f̈ = −ω_f² f − 2 ζ_f ω_f ḟ + w, stationary σ_f). x_b = [qb, q̇b, f, ḟ];
    the structure of [7.29] linearised, with the hull's roll frequency and damping as parameters.
    (A_b, c_b, Q_b over Ts, h_b, P0_b)."""
    Ab = np.zeros((4, 4))
    Ab[0, 1] = 1.0
    Ab[1, 0], Ab[1, 1], Ab[1, 2] = -omega_0 ** 2, -2.0 * zeta_0 * omega_0, 1.0
    Ab[2, 3] = 1.0
    Ab[3, 2], Ab[3, 3] = -omega_f ** 2, -2.0 * zeta_f * omega_f
    G = np.zeros((4, 4))
    G[3, 3] = 4.0 * zeta_f * omega_f ** 3 * sigma_f ** 2
    P0 = np.array([0.0, 1e-2, sigma_f ** 2, (omega_f * sigma_f) ** 2])
    cb = np.array([-omega_0 ** 2, -2.0 * zeta_0 * omega_0, 1.0, 0.0])
    return Ab, cb, van_loan_q(Ab, G, Ts), np.array([0.0, 1.0, 0.0, 0.0]), P0
