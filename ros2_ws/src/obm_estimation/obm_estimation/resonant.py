"""Adaptive multi-resonator Kalman filter for the base angle from a rate gyro (issue 15).

Method ``resonant`` beside the monograph's ``proposed`` one (OBM_SPEC §10). The roll is modelled as
a sum of K damped oscillators on a fixed logarithmic frequency grid, each driven by white noise of
its own intensity, plus a random-walk gyro bias:

    ä_i + 2 ζ ω_i ȧ_i + ω_i² a_i = w_i,   E[w_i w_i] = s_i δ(t)        (i = 1…K)
    ḃ = w_b,                              E[w_b w_b] = s_b δ(t)
    q_b = Σ a_i,   y_k = Σ ȧ_i(t_k) + b(t_k) + v_k,   E[v_k²] = R

(continuous model discretised exactly: Φ_i = exp(A_i Δt), Q_i = s_i ∫₀^Δt e^{A_i τ} B Bᵀ e^{A_i τ}ᵀ dτ by
Van Loan's method). The rate ȧ_i of a damped oscillator has zero DC gain, so the angle a_i is
observable from the rate and the bias b is separable from the roll: the integral's drift, the
weakness of a pure integral ([7.26]–[7.27]), is replaced by the model's mean reversion.

Online identification (no offline tuning): every ``t_update`` seconds the Hann-windowed periodogram
of the last ``t_psd`` seconds of gyro samples is averaged exponentially (time constant ``t_avg``)
and the model's discrete-time rate spectrum

    S_y(ω) = Σ_i s_i G_i(ω) + R Δt,   G_i(ω) = Δt |c (e^{jωΔt} I − Φ_i)⁻¹|²_{Q_i/s_i}

is fitted to it by non-negative least squares on relative errors (unknowns s_1…s_K and R; the
white-noise floor R Δt is one more column). The Kalman filter keeps running through a model update
(x̂ and P are not reset, so q̂b has no steps); its Riccati recursion is time-varying, so P is the
error covariance of the current model at every sample. The bias intensity follows the rule
s_b = R Δt ω_b² (bias tracking bandwidth ω_b = ``bias_bw_ratio`` · ω_lo, far below the roll band).

Frequency tracker: ω̂ = the largest line of the averaged gyro periodogram with the longest window and
the fastest average (log-parabolic interpolation between bins); it is reported (output, diagnostics,
tests) and follows ×1 ↔ ×2 changes of the encounter frequency within about one window t_psd.

Robustness: NaN/inf gyro samples → time update only (``skipped-sample``); a non-finite or
non-positive innovation variance resets the filter to the model's stationary covariance
(``reset``, counted); the spectrum window stores the filter's predicted measurement for a
missing sample.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from numbers import Integral, Real

import numba as nb
import numpy as np
from scipy.linalg import expm

RESONANT_STATUSES = ("startup", "ok", "skipped-sample", "reset")
_RS = {s: i for i, s in enumerate(RESONANT_STATUSES)}
IRLS_PASSES = 3      # reweighted NNLS passes per spectrum fit


# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ResonantConfig:
    """Parameters of ``method: resonant`` (the scenario's estimator block; defaults are rules, not fits).

    ======================= ============ ======================================================
    key                     default      meaning
    ======================= ============ ======================================================
    omega_lo, omega_hi      1.0, 15.0    band of the resonator grid [rad/s] (ω_hi clipped to
                                         0.45 π/Δt); the default covers the rig's sea
                                         (Bretschneider 0.63–1.26 rad/s × G_w 1.5–3 × m 1–2)
    n_res                   16           number K of resonators (log-spaced)
    zeta                    0            damping ratio of each resonator; 0 = rule
                                         ζ = (r − 1)/2, r = (ω_hi/ω_lo)^{1/(K−1)} (half-power
                                         bands of neighbours touch)
    t_psd                   [6.4, 12.8]  periodogram windows [s] of the bank members
    t_avg                   [1.0, 4.0]   periodogram-average time constants [s] of the members
                                         (bank = every t_psd × t_avg pair)
    t_update                1.0          model update period [s]
    t_lik                   5.0          time constant of the members' running log-likelihood [s]
    bias_bw_ratio           0.05         gyro-bias tracking bandwidth ω_b / ω_lo [-]
    t_first                 3.0          first model fit after this time [s]
    ======================= ============ ======================================================
    """

    method: str = "resonant"
    omega_lo: float = 1.0
    omega_hi: float = 15.0
    n_res: int = 16
    zeta: float = 0.0
    t_psd: tuple = (6.4, 12.8)
    t_avg: tuple = (1.0, 4.0)
    t_update: float = 1.0
    t_lik: float = 5.0
    bias_bw_ratio: float = 0.05
    t_first: float = 3.0

    def __post_init__(self):
        if self.method != "resonant":
            raise ValueError(f"estimator.method must be 'resonant' for ResonantConfig (got {self.method!r})")
        for k in ("omega_lo", "omega_hi", "t_update", "t_lik", "bias_bw_ratio", "t_first"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, Real) or not (0.0 < float(v) < float("inf")):
                raise ValueError(f"estimator.{k} must be a finite number > 0 (got {v!r})")
            object.__setattr__(self, k, float(v))
        for k in ("t_psd", "t_avg"):
            v = getattr(self, k)
            vs = (v,) if isinstance(v, Real) and not isinstance(v, bool) else v
            if not isinstance(vs, (list, tuple)) or not vs or len(vs) > 4 or any(
                    isinstance(e, bool) or not isinstance(e, Real) or not (0.0 < float(e) < float("inf")) for e in vs):
                raise ValueError(f"estimator.{k} must be a number > 0 or a list of 1–4 numbers > 0 (got {v!r})")
            object.__setattr__(self, k, tuple(float(e) for e in vs))
        v = self.zeta
        if isinstance(v, bool) or not isinstance(v, Real) or not (0.0 <= float(v) < 1.0):
            raise ValueError(f"estimator.zeta must be a number in [0, 1) (0 = rule) (got {v!r})")
        object.__setattr__(self, "zeta", float(v))
        v = self.n_res
        if isinstance(v, bool) or not isinstance(v, Integral) or not (2 <= v <= 64):
            raise ValueError(f"estimator.n_res must be an integer in 2…64 (got {v!r})")
        object.__setattr__(self, "n_res", int(v))
        if not self.omega_hi > self.omega_lo:
            raise ValueError(f"estimator.omega_hi must be > omega_lo (got {self.omega_hi} <= {self.omega_lo})")

    @classmethod
    def from_dict(cls, cfg: dict | None) -> "ResonantConfig":
        """Build from a mapping; unknown keys raise ValueError naming the key and the allowed keys."""
        cfg = {} if cfg is None else dict(cfg)
        allowed = [f.name for f in fields(cls)]
        for k in cfg:
            if k not in allowed:
                raise ValueError(f"estimator: unknown key {k!r} for method 'resonant'; allowed keys: "
                                 f"{', '.join(allowed)}")
        return cls(**cfg)

    def grid(self, dt: float) -> tuple[np.ndarray, float]:
        """Resonator frequencies ω_i [rad/s] (K,) and damping ratio ζ at gyro period dt [s]."""
        hi = min(self.omega_hi, 0.45 * np.pi / dt)
        if not hi > self.omega_lo:
            raise ValueError(f"estimator.omega_lo = {self.omega_lo} rad/s is above 0.45 π/Δt = {hi:.3g} rad/s")
        w = np.geomspace(self.omega_lo, hi, self.n_res)
        r = (hi / self.omega_lo) ** (1.0 / (self.n_res - 1))
        zeta = self.zeta if self.zeta > 0.0 else 0.5 * (r - 1.0)
        return w, float(min(zeta, 0.9))

    def members(self) -> list[tuple[float, float]]:
        """(t_psd, t_avg) of each bank member."""
        return [(a, b) for a in self.t_psd for b in self.t_avg]


# ------------------------------------------------------------------------------------------------
def resonator_blocks(omega, zeta: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of ä + 2ζωȧ + ω²a = w (unit intensity) for each ω (Van Loan).

    Returns
    -------
    Phi : ndarray (K, 2, 2)
        exp(A_i Δt), A_i = [[0, 1], [−ω_i², −2ζω_i]], state [a, ȧ].
    Q1 : ndarray (K, 2, 2)
        ∫₀^Δt e^{A_i τ} B Bᵀ e^{A_i τ}ᵀ dτ with B = [0, 1]ᵀ (process-noise covariance per unit s_i).
    """
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    K = omega.size
    Phi, Q1 = np.empty((K, 2, 2)), np.empty((K, 2, 2))
    BBt = np.array([[0.0, 0.0], [0.0, 1.0]])
    for i, w in enumerate(omega):
        A = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
        M = np.zeros((4, 4))
        M[:2, :2], M[:2, 2:], M[2:, 2:] = -A, BBt, A.T
        E = expm(M * dt)
        Phi[i] = E[2:, 2:].T
        Q = Phi[i] @ E[:2, 2:]
        Q1[i] = 0.5 * (Q + Q.T)
    return Phi, Q1


def rate_psd_basis(Phi, Q1, dt: float, omega) -> np.ndarray:
    """Discrete-time PSD of each resonator's rate ȧ_i per unit s_i at frequencies ω [rad/s].

    S(ω) = Δt · c H Q1 Hᴴ cᵀ, H = (e^{jωΔt} I − Φ)⁻¹, c = [0, 1] (white noise of variance R has
    S = R Δt in this normalisation, the variance is (1/2π)∫ S dω over |ω| < π/Δt). Shape (len(ω), K).
    """
    z = np.exp(1j * np.asarray(omega, dtype=float) * dt)
    K = Phi.shape[0]
    out = np.empty((z.size, K))
    for i in range(K):
        a, b, c, d = Phi[i, 0, 0], Phi[i, 0, 1], Phi[i, 1, 0], Phi[i, 1, 1]
        det = (z - a) * (z - d) - b * c
        # row 1 of adj(zI − Φ) / det:  [c, z − a] / det  (c = Φ21)
        h0, h1 = c / det, (z - a) / det
        q = Q1[i]
        out[:, i] = dt * np.real(h0 * np.conj(h0) * q[0, 0] + 2.0 * np.real(h0 * np.conj(h1)) * q[0, 1]
                                 + h1 * np.conj(h1) * q[1, 1])
    return out


def stationary_cov(Phi, Q) -> np.ndarray:
    """Stationary covariance of each block: X = Φ X Φᵀ + Q (closed-form 2×2 solve), shape (K, 2, 2)."""
    K = Phi.shape[0]
    X = np.empty((K, 2, 2))
    for i in range(K):
        F = Phi[i]
        A = np.eye(4) - np.kron(F, F)
        X[i] = np.linalg.solve(A, Q[i].reshape(4)).reshape(2, 2)
        X[i] = 0.5 * (X[i] + X[i].T)
    return X


@nb.njit(cache=True)
def nnls_normal(AtA, Atb, tol=1e-12, maxiter=200):
    """Non-negative least squares min ‖Ax − b‖, x ≥ 0, from the normal equations AᵀA, Aᵀb
    (Lawson–Hanson active set in the form of Bro & de Jong's FNNLS; n ≤ ~30 unknowns).

    Returns x (n,). Checked against ``scipy.optimize.nnls`` in the tests.
    """
    n = Atb.size
    x = np.zeros(n)
    passive = np.zeros(n, dtype=np.bool_)
    w = Atb - AtA @ x
    scale = np.abs(Atb).max() + 1e-300
    it = 0
    while it < maxiter:
        j, wmax = -1, tol * scale
        for i in range(n):
            if not passive[i] and w[i] > wmax:
                j, wmax = i, w[i]
        if j < 0:
            break
        passive[j] = True
        while True:
            it += 1
            idx = np.nonzero(passive)[0]
            z = np.zeros(n)
            sub = np.linalg.solve(AtA[idx][:, idx], Atb[idx])
            z[idx] = sub
            if sub.min() > 0.0 or it >= maxiter:
                break
            alpha = 1.0
            for i in idx:
                if z[i] <= 0.0:
                    a = x[i] / (x[i] - z[i])
                    if a < alpha:
                        alpha = a
            for i in range(n):
                x[i] += alpha * (z[i] - x[i])
                if passive[i] and x[i] <= tol * (np.abs(x).max() + 1e-300):
                    passive[i] = False
                    x[i] = 0.0
        x[:] = z
        w = Atb - AtA @ x
    for i in range(n):
        if x[i] < 0.0:
            x[i] = 0.0
    return x


@nb.njit(cache=True)
def _fit_irls(G, pb, iters):
    """min Σ_j w_j² (pb_j − (G x)_j)², x ≥ 0, with w = 1/S: first S = 5-bin moving mean of pb, then
    S = G x of the previous pass (iteratively reweighted; floor 1e-3 mean(pb))."""
    m, n = G.shape
    wgt = np.empty(m)
    for j in range(m):
        a, c = max(0, j - 2), min(m, j + 3)
        wgt[j] = 1.0 / max(pb[a:c].sum() / 5.0, 1e-300)
    floor = 1e-3 * pb.mean()
    x = np.zeros(n)
    for _ in range(iters):
        Gw = G * wgt.reshape(m, 1)
        AtA = Gw.T @ Gw
        Atb = Gw.T @ (pb * wgt)
        x = nnls_normal(AtA, Atb)
        v = G @ x
        for j in range(m):
            wgt[j] = 1.0 / max(v[j], floor)
    return x


# ------------------------------------------------------------------------------------------------
@nb.njit(cache=True)
def _kf_step(y, x, P, Phi, Qb, qbias, R, have_y):
    """One Kalman step on the block-diagonal model (time update, then measurement update).

    State x = [a_1, ȧ_1, …, a_K, ȧ_K, b]; y = Σ ȧ_i + b + v. x, P hold x̂_{k−1|k−1}, P_{k−1|k−1} on
    entry and x̂_{k|k}, P_{k|k} on return. Returns (innovation, its variance S, predicted measurement Cx̂⁻, Σ â_i, Σ â̇_i);
    with have_y False only the time update is done (innovation NaN).
    """
    K = Phi.shape[0]
    n = 2 * K + 1
    # x ← Φ x
    for i in range(K):
        a, v = x[2 * i], x[2 * i + 1]
        x[2 * i] = Phi[i, 0, 0] * a + Phi[i, 0, 1] * v
        x[2 * i + 1] = Phi[i, 1, 0] * a + Phi[i, 1, 1] * v
    # P ← Φ P Φᵀ + Q: rows (left multiply) then columns (right multiply), block by block
    for i in range(K):
        r0, r1 = 2 * i, 2 * i + 1
        f00, f01, f10, f11 = Phi[i, 0, 0], Phi[i, 0, 1], Phi[i, 1, 0], Phi[i, 1, 1]
        for j in range(n):
            p0, p1 = P[r0, j], P[r1, j]
            P[r0, j] = f00 * p0 + f01 * p1
            P[r1, j] = f10 * p0 + f11 * p1
    for i in range(K):
        c0, c1 = 2 * i, 2 * i + 1
        f00, f01, f10, f11 = Phi[i, 0, 0], Phi[i, 0, 1], Phi[i, 1, 0], Phi[i, 1, 1]
        for j in range(n):
            p0, p1 = P[j, c0], P[j, c1]
            P[j, c0] = f00 * p0 + f01 * p1
            P[j, c1] = f10 * p0 + f11 * p1
    for i in range(K):
        for a in range(2):
            for b in range(2):
                P[2 * i + a, 2 * i + b] += Qb[i, a, b]
    P[n - 1, n - 1] += qbias
    # prediction of the measurement
    yp = x[n - 1]
    for i in range(K):
        yp += x[2 * i + 1]
    if not have_y:
        qa, qd = 0.0, 0.0
        for i in range(K):
            qa += x[2 * i]
            qd += x[2 * i + 1]
        return np.nan, np.nan, yp, qa, qd
    # PCᵀ
    pc = np.empty(n)
    for r in range(n):
        s = P[r, n - 1]
        for i in range(K):
            s += P[r, 2 * i + 1]
        pc[r] = s
    S = pc[n - 1] + R
    for i in range(K):
        S += pc[2 * i + 1]
    nu = y - yp
    if not (S > 0.0) or not np.isfinite(S):
        return nu, S, yp, np.nan, np.nan
    for r in range(n):
        x[r] += pc[r] / S * nu
    for r in range(n):
        g = pc[r] / S
        for c in range(n):
            P[r, c] -= g * pc[c]
    for r in range(n):         # symmetrise
        for c in range(r + 1, n):
            m = 0.5 * (P[r, c] + P[c, r])
            P[r, c] = m
            P[c, r] = m
    qa, qd = 0.0, 0.0
    for i in range(K):
        qa += x[2 * i]
        qd += x[2 * i + 1]
    return nu, S, yp, qa, qd


@nb.njit(cache=True)
def _bank_step(y, have_y, X, P, Phi, Qb, qbias, R, L, a_lik, w, out):
    """One sample for every bank member (:func:`_kf_step`) and their likelihood-weighted combination.

    X (M, n), P (M, n, n), Qb (M, K, 2, 2), qbias (M,), R (M,) per member; L (M,) running log
    likelihoods (updated: L ← (1 − a) L − ½(ν²/S + ln S)), w (M,) receives the weights. ``out`` (8,)
    receives q̂b, q̂̇b, predicted measurement, b̂, σ²(q̂b), weighted ν²/S, and per member failure bits
    (out[6], as a float bitmask), out[7] the index of the largest weight. A member whose innovation
    variance or state is not finite is flagged and left for the caller to restart.
    """
    M = X.shape[0]
    K = Phi.shape[0]
    fail = 0
    nis = np.empty(M)
    qa = np.empty(M)
    qd = np.empty(M)
    yp = np.empty(M)
    for m in range(M):
        nu, S, ypm, a, d = _kf_step(y, X[m], P[m], Phi, Qb[m], qbias[m], R[m], have_y)
        yp[m] = ypm
        if have_y:
            if S > 0.0 and np.isfinite(S) and np.isfinite(a) and np.isfinite(d):
                nis[m] = nu * nu / S
                L[m] = (1.0 - a_lik) * L[m] - 0.5 * (nis[m] + np.log(S))
            else:
                fail |= 1 << m
                nis[m] = 0.0
                a, d = 0.0, 0.0
        else:
            nis[m] = np.nan
            L[m] = (1.0 - a_lik) * L[m]
        qa[m], qd[m] = a, d
    lmax = L[0]
    for m in range(1, M):
        if L[m] > lmax:
            lmax = L[m]
    tot = 0.0
    for m in range(M):
        w[m] = np.exp(L[m] - lmax)
        tot += w[m]
    best = 0
    for m in range(M):
        w[m] /= tot
        if w[m] > w[best]:
            best = m
    q = dq = ypc = b = var = ni = rr = 0.0
    n = 2 * K + 1
    for m in range(M):
        rr += w[m] * R[m]
        q += w[m] * qa[m]
        dq += w[m] * qd[m]
        ypc += w[m] * yp[m]
        b += w[m] * X[m, n - 1]
        ni += w[m] * nis[m]
        v = 0.0
        for i in range(K):
            for j in range(K):
                v += P[m, 2 * i, 2 * j]
        var += w[m] * v
    out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7], out[8] = q, dq, ypc, b, var, ni, fail, best, rr


# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class ResonantOutput:
    """Result of one :meth:`ResonantEstimator.push` (attribute names shared with ``EstimatorOutput``).

    Attributes
    ----------
    t : float
        Sample time since the first pushed sample [s].
    qb, dqb : float
        q̂b [rad] = Σ â_i and q̂̇b [rad/s] = Σ â̇_i (bias excluded), a posteriori.
    status : str
        One of ``RESONANT_STATUSES``.
    n_skipped : int
        Non-finite gyro samples skipped so far.
    n_dropped : int
        Filter resets so far (non-finite or non-positive innovation variance).
    n_models : int
        Model fits so far.
    omega : float
        Tracked dominant roll frequency ω̂ [rad/s] (NaN before the first fit).
    R : float
        Identified gyro noise variance [(rad/s)²].
    bias : float
        Estimated gyro bias b̂ [rad/s].
    sigma_qb : float
        √P of q̂b [rad] (the filter's own error standard deviation).
    nis : float
        Normalised innovation squared ν²/S of this sample (NaN when skipped).
    """

    t: float
    qb: float
    dqb: float
    status: str
    n_skipped: int
    n_dropped: int
    n_models: int
    omega: float
    R: float
    bias: float
    sigma_qb: float
    nis: float
    selected_mask: int = 0
    fallback: bool = False
    kept_model: bool = False

    @property
    def selected(self) -> tuple:
        """No filter bank: always empty (attribute shared with ``EstimatorOutput``)."""
        return ()


class SpectrumTracker:
    """Running gyro periodogram (one window length, several averages) and its model fits.

    Parameters
    ----------
    omega : ndarray (K,)
        Resonator frequencies [rad/s].
    Phi, Q1 : ndarray (K, 2, 2)
        Resonator transition and unit process-noise blocks.
    dt : float
        Sampling period [s].
    t_psd : float
        Periodogram window [s].
    t_avgs : sequence of float
        Time constants [s] of the exponential periodogram averages (one fit per average).
    t_update : float
        Update period [s].
    """

    def __init__(self, omega, Phi, Q1, dt: float, t_psd: float, t_avgs, t_update: float):
        self.dt = dt
        self.N = max(16, int(round(t_psd / dt)))
        self.U = max(1, int(round(t_update / dt)))
        self.lam = np.minimum(1.0, t_update / np.asarray(t_avgs, dtype=float))
        self.win = np.hanning(self.N + 2)[1:-1]
        f = 2.0 * np.pi * np.fft.rfftfreq(self.N, dt)
        fmax = min(np.pi / dt, 3.0 * omega[-1])
        self.sel = np.nonzero((f >= 0.5 * omega[0]) & (f <= fmax))[0]
        self.wbins = f[self.sel]
        G = rate_psd_basis(Phi, Q1, dt, self.wbins)
        self.G = np.column_stack((G, np.full(self.sel.size, dt)))   # last column: white noise, S = R Δt
        self.buf = np.zeros(self.N)
        self.irls = IRLS_PASSES
        self.reset()

    def reset(self) -> None:
        self.buf[:] = 0.0
        self.head = 0
        self.count = 0
        self.pbar = None

    def push(self, y: float) -> None:
        self.buf[self.head] = y
        self.head = (self.head + 1) % self.N
        self.count += 1

    def periodogram(self) -> np.ndarray:
        """Hann-windowed periodogram of the last min(count, N) samples at the fit bins (S = R Δt for white noise)."""
        n = min(self.count, self.N)
        yw = np.concatenate((self.buf[self.head:], self.buf[:self.head]))[self.N - n:]
        w = self.win if n == self.N else np.hanning(n + 2)[1:-1]
        yw = yw - yw.mean()
        F = np.fft.rfft(w * yw, self.N)
        return self.dt * np.abs(F[self.sel]) ** 2 / np.sum(w * w)

    def fit_spectrum(self, pb) -> tuple[np.ndarray, float]:
        """Non-negative fit S ≈ Σ s_i G_i + R Δt of a periodogram pb, weights 1/S by IRLS (≈ Whittle)."""
        sol = _fit_irls(self.G, pb, self.irls)
        return sol[:-1], float(sol[-1])

    def update(self) -> list[tuple[np.ndarray, float]]:
        """New periodogram into every average; returns the fit (s, R) of each average."""
        p = self.periodogram()
        if self.pbar is None:
            self.pbar = np.tile(p, (self.lam.size, 1))
        else:
            self.pbar += self.lam[:, None] * (p - self.pbar)
        return [self.fit_spectrum(pb) for pb in self.pbar]

    def peak_frequency(self, which: int = 0) -> float:
        """Frequency tracker: the largest line of averaged periodogram ``which`` [rad/s].

        The peak bin of P̄ over the fit band, refined by the parabola through the log powers of it and
        its two neighbours (exact for a Gaussian-shaped peak; a Hann-windowed line is within ~2 % of a
        bin spacing). NaN before the first update.
        """
        if self.pbar is None:
            return math.nan
        p = self.pbar[which]
        k = int(np.argmax(p))
        if 0 < k < p.size - 1 and np.all(p[k - 1:k + 2] > 0.0):
            l0, l1, l2 = np.log(p[k - 1:k + 2])
            den = l0 - 2.0 * l1 + l2
            d = 0.5 * (l0 - l2) / den if den < 0.0 else 0.0
            return float(self.wbins[k] + d * (self.wbins[k + 1] - self.wbins[k]))
        return float(self.wbins[k])


class _Stack:
    """Stacked per-member arrays of a bank (contiguous, for :func:`_bank_step`)."""

    def __init__(self, M: int, K: int):
        n = 2 * K + 1
        self.X = np.zeros((M, n))
        self.P = np.zeros((M, n, n))
        self.Qb = np.zeros((M, K, 2, 2))
        self.qbias = np.zeros(M)
        self.R = np.ones(M)


class ResonantKF:
    """One multi-resonator Kalman filter with its current model (s, R) (a bank member).

    Parameters
    ----------
    Phi, Q1 : ndarray (K, 2, 2)
        Resonator blocks (:func:`resonator_blocks`).
    dt : float
        Sampling period [s].
    wb : float
        Bias tracking bandwidth ω_b [rad/s] (bias intensity s_b = R Δt ω_b²).
    stack, m : _Stack, int, optional
        Member m of a bank's stacked arrays (default: a private stack of one).
    """

    def __init__(self, Phi, Q1, dt: float, wb: float, stack: _Stack | None = None, m: int = 0):
        self.Phi, self.Q1, self.dt, self.wb = Phi, Q1, dt, wb
        self.K = Phi.shape[0]
        self.n = 2 * self.K + 1
        self.stack = stack if stack is not None else _Stack(1, self.K)
        self.m = m
        self.x = self.stack.X[m]          # views: the bank kernel updates them in place
        self.P = self.stack.P[m]
        self.Qb = self.stack.Qb[m]
        var1 = stationary_cov(Phi, Q1)[:, 1, 1]
        self.s_prior = (np.deg2rad(10.0) ** 2 / self.K) / var1
        self.reset()

    @property
    def R(self) -> float:
        return float(self.stack.R[self.m])

    @property
    def qbias(self) -> float:
        return float(self.stack.qbias[self.m])

    def reset(self) -> None:
        """x̂ = 0, P = 0 for the roll (base at rest), bias σ = 1 °/s; start-up prior model: flat rate
        spectrum (10 °/s rms shared by the K resonators), R = (1 °/s)², until the first fit."""
        self.x[:] = 0.0
        self.P[:] = 0.0
        self.P[-1, -1] = np.deg2rad(1.0) ** 2
        self.set_model(self.s_prior, np.deg2rad(1.0) ** 2)
        self.n_resets = 0
        self.qb = self.dqb = 0.0
        self.nis = self.S = math.nan

    def set_model(self, s, R) -> None:
        """Process-noise intensities s_i (K,) and gyro noise variance R [(rad/s)²].

        s_i is floored at 1e-9 max(s) + 1e-20: a resonator with s_i = 0 would let its covariance block
        decay geometrically into subnormal numbers (a 10–20× slowdown of the arithmetic); the floor
        is far below any fitted intensity and does not change the estimates measurably.
        """
        s = np.asarray(s, dtype=float)
        self.s = np.maximum(s, 1e-9 * s.max() + 1e-20)
        R = max(float(R), 1e-12)
        self.Qb[:] = self.Q1 * self.s[:, None, None]
        self.stack.R[self.m] = R
        self.stack.qbias[self.m] = R * self.dt * self.wb ** 2 * self.dt     # s_b Δt

    def step(self, y: float, finite: bool = True) -> bool:
        """One sample (y ignored when not finite); False if the filter had to be restarted."""
        nu, S, yp, qa, qd = _kf_step(y if finite else 0.0, self.x, self.P, self.Phi, self.Qb, self.qbias,
                                     self.R, finite)
        self.yp, self.S = yp, S
        if not finite:
            self.nis = math.nan
        elif not (S > 0.0 and math.isfinite(S) and math.isfinite(qa) and math.isfinite(qd)):
            self.restart()
            return False
        else:
            self.nis = nu * nu / S
        self.qb, self.dqb = qa, qd
        return True

    def restart(self) -> None:
        """Reset after a numerical failure: x̂ = 0, P = the model's stationary covariance."""
        self.n_resets += 1
        self.x[:] = 0.0
        self.P[:] = 0.0
        X = stationary_cov(self.Phi, self.Qb)
        for i in range(self.K):
            self.P[2 * i:2 * i + 2, 2 * i:2 * i + 2] = X[i]
        self.P[-1, -1] = np.deg2rad(1.0) ** 2
        self.qb = self.dqb = 0.0
        self.nis = math.nan

    def sigma_qb(self) -> float:
        """√(C_a P C_aᵀ), C_a = Σ of the angle states: the filter's own q̂b standard deviation [rad]."""
        return float(math.sqrt(max(self.P[0:-1:2, 0:-1:2].sum(), 0.0)))


class ResonantEstimator:
    """Streaming q̂b, q̂̇b from rate-gyro samples: a bank of adaptive multi-resonator Kalman filters.

    The members differ only in how fast their spectrum estimate forgets (``t_psd`` × ``t_avg``);
    the output is the mean of the members' estimates weighted by exp(L_m − max L), L_m the running
    log predictive likelihood Σ −½(ν²/S + ln S) with forgetting time ``t_lik`` (a causal
    multiple-model combination: the member whose innovations fit best dominates).

    Parameters
    ----------
    config : ResonantConfig
    dt : float
        Gyro sampling period Δt [s].
    """

    def __init__(self, config: ResonantConfig, dt: float):
        self.config = config
        self.dt = float(dt)
        if not self.dt > 0.0:
            raise ValueError(f"sampling period dt must be > 0 (got {dt!r})")
        self.omega, self.zeta = config.grid(self.dt)
        self.K = self.omega.size
        self.Phi, self.Q1 = resonator_blocks(self.omega, self.zeta, self.dt)
        self.trackers = [SpectrumTracker(self.omega, self.Phi, self.Q1, self.dt, tp, config.t_avg, config.t_update)
                         for tp in config.t_psd]
        self.wb = config.bias_bw_ratio * self.omega[0]
        M = len(config.members())
        self.stack = _Stack(M, self.K)
        self.members = [ResonantKF(self.Phi, self.Q1, self.dt, self.wb, self.stack, m) for m in range(M)]
        self.n_members = M
        self._out = np.zeros(9)
        self.first = max(2, int(round(config.t_first / self.dt)))
        self.U = max(1, int(round(config.t_update / self.dt)))
        self.a_lik = min(1.0, self.dt / config.t_lik)
        self.L = np.zeros(self.n_members)
        self.weights = np.full(self.n_members, 1.0 / self.n_members)
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first sample (counters cleared)."""
        self.j = 0
        for tr in self.trackers:
            tr.reset()
        for m in self.members:
            m.reset()
        self.L[:] = 0.0
        self.weights[:] = 1.0 / self.n_members
        self.n_skipped = 0
        self.n_models = 0
        self._n_resets = 0
        self.omega_hat = math.nan
        self._qb = self._dqb = 0.0
        self._status = _RS["startup"]

    @property
    def n_resets(self) -> int:
        return self._n_resets

    @property
    def R(self) -> float:
        """Likelihood-weighted identified gyro noise variance [(rad/s)²]."""
        return float(self._out[8])

    def _step(self, y: float) -> None:
        finite = math.isfinite(y)
        if not finite:
            self.n_skipped += 1
        st, out = self.stack, self._out
        _bank_step(y if finite else 0.0, finite, st.X, st.P, self.Phi, st.Qb, st.qbias, st.R, self.L,
                   self.a_lik, self.weights, out)
        fail = int(out[6])
        if fail:
            for m in range(self.n_members):
                if fail >> m & 1:
                    self.members[m].restart()
                    self._n_resets += 1
        self._qb, self._dqb = float(out[0]), float(out[1])
        if not finite:
            self._status = _RS["skipped-sample"]
        elif fail:
            self._status = _RS["reset"]
        else:
            self._status = _RS["ok"] if self.n_models > 0 else _RS["startup"]
        v = y if finite else float(out[2])        # the spectrum window gets the prediction for a gap
        for tr in self.trackers:
            tr.push(v)
        self.j += 1
        if self.j >= self.first and (self.j - self.first) % self.U == 0:
            self._update_models()

    def _update_models(self) -> None:
        nA = len(self.config.t_avg)
        for it, tr in enumerate(self.trackers):
            for ia, (s, R) in enumerate(tr.update()):
                if np.all(np.isfinite(s)) and math.isfinite(R) and R > 0.0:
                    self.members[it * nA + ia].set_model(s, R)
        # tracker: the finest frequency resolution (longest window) with the fastest average
        it = int(np.argmax(self.config.t_psd))
        self.omega_hat = self.trackers[it].peak_frequency(int(np.argmin(self.config.t_avg)))
        self.n_models += 1

    # --------------------------------------------------------------------------------------------
    def push(self, y: float) -> ResonantOutput:
        """Process one gyro sample y [rad/s] (NaN/inf are skipped and counted)."""
        t = self.j * self.dt
        self._step(float(y))
        out = self._out
        return ResonantOutput(t, self._qb, self._dqb, RESONANT_STATUSES[self._status], self.n_skipped,
                              self.n_resets, self.n_models, self.omega_hat, self.R, float(out[3]),
                              math.sqrt(max(float(out[4]), 0.0)), float(out[5]), selected_mask=1 << int(out[7]))

    def run(self, ys) -> dict:
        """Push every sample (same code path as :meth:`push`) and record arrays ``t``, ``qb`` [rad],
        ``dqb`` [rad/s], ``status`` (indices into ``RESONANT_STATUSES``), ``omega`` [rad/s] (tracker),
        ``bias`` [rad/s], ``weights`` (K, members)."""
        ys = np.asarray(ys, dtype=float)
        K = ys.shape[0]
        rec = {"t": self.j * self.dt + np.arange(K) * self.dt, "qb": np.empty(K), "dqb": np.empty(K),
               "status": np.empty(K, dtype=np.int8), "omega": np.empty(K), "bias": np.empty(K),
               "weights": np.empty((K, self.n_members))}
        for k in range(K):
            self._step(float(ys[k]))
            rec["qb"][k], rec["dqb"][k], rec["status"][k] = self._qb, self._dqb, self._status
            rec["omega"][k] = self.omega_hat
            rec["bias"][k] = self._out[3]
            rec["weights"][k] = self.weights
        return rec
