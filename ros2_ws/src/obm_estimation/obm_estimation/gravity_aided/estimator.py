"""Streaming q̂b, q̂̇b by ``method: gravity_aided``: the arm as an inclinometer (docs/estimation.md).

Per control sample k the estimator takes the gyro reading y_k, the joint-encoder readings (q1, q2)_k
and the torque commanded at sample k − 1 (applied over [t_{k−1}, t_k] after clipping to the motor
limits, Table 3.2: a saturated torque is still known), runs the EKF of :mod:`.kernel` one step and
returns the base angle, rate and acceleration. Uses nothing else: not the base encoder, not the truth.
The model's parameters are the nominal rig (the payload's mass is a state, or carried as uncertainty).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..resonant import ResonantConfig, ResonantEstimator
from .config import OMEGA_TRACK_MAX, OMEGA_TRACK_MIN, OMEGA_TRACK_STEP, GravityAidedConfig
from .guard import RELEASE_RATIO, ConsistencyGuard
from .kernel import band_model, jerk_model, k_bank_step, k_combine, k_ekf_run, k_ekf_step, roll_model

GRAVITY_STATUSES = ("startup", "ok", "gyro-only", "skipped-sample", "reset", "gyro-fallback")
_GS = {s: i for i, s in enumerate(GRAVITY_STATUSES)}
#: σ of q̂b above which the arm pins nothing (status ``gyro-only``) [rad]
GYRO_ONLY_SIGMA = math.radians(1.0)
STARTUP_S = 1.0


def lowpass_step(y, x: float, a: float):
    """[GA-LP] one step of the output's first-order low pass: y_k = a y_{k−1} + (1 − a) x_k with
    y_0 = x_0 and a = exp(−Ts/τ); returns (output, state). A non-finite x passes as it is and
    restarts the filter (state None)."""
    if not math.isfinite(x):
        return x, None
    y = x if y is None else a * y + (1.0 - a) * x
    return y, y


@dataclass(frozen=True, slots=True)
class GravityAidedOutput:
    """Result of one :meth:`GravityAidedEstimator.push` (names shared with ``EstimatorOutput``).

    Attributes
    ----------
    t : float
        Sample time since the first pushed sample [s].
    qb, dqb, ddqb : float
        q̂b [rad] (the arm's through the output low pass [GA-LP], ``output_tau_s``; the fallback's as
        it is), q̂̇b [rad/s], q̂̈b [rad/s²] (a posteriori).
    status : str
        One of ``GRAVITY_STATUSES``: ``startup`` (first second), ``ok``, ``gyro-only`` (σ_qb > 1°: the arm
        carries no angle information, e.g. g = 0), ``skipped-sample`` (non-finite gyro: encoders only),
        ``reset`` (innovation covariance not positive: update skipped), ``gyro-fallback`` (the
        consistency guard holds: the EKF's NIS says its model is wrong, and ``qb``, ``dqb`` are the
        gyro-only fallback's; :mod:`.guard`).
    n_skipped, n_dropped : int
        Non-finite gyro samples; skipped updates.
    m2 : float
        Estimated link-2 mass (payload included) [kg].
    sigma_qb, sigma_m2 : float
        The filter's own standard deviations of q̂b [rad] and of m̂2 [kg].
    nis : float
        Normalised innovation squared of this sample (3 degrees of freedom).
    n_saturated : int
        Samples whose commanded torque was clipped to the limits (the clipped torque is used).
    omega_c : float
        The band model's current centre ω̂_c [rad/s] (tracked when ``omega_track_s`` > 0; NaN for the
        other base models).
    fallback : bool
        ``qb``, ``dqb`` come from the gyro-only fallback (the consistency guard holds, the first
        second, or σ_qb > 1°) and ``ddqb`` is NaN (the gyro-only methods do not estimate it);
        ``sigma_qb``, ``nis`` stay the EKF's.
    n_guard_trips : int
        Times the guard has tripped so far.
    nis_mean : float
        The guard's windowed NIS mean (NaN without a guard).
    """

    t: float
    qb: float
    dqb: float
    ddqb: float
    status: str
    n_skipped: int
    n_dropped: int
    m2: float
    sigma_qb: float
    sigma_m2: float
    nis: float
    n_saturated: int
    n_models: int = 0
    selected_mask: int = 0
    fallback: bool = False
    kept_model: bool = False
    omega_c: float = math.nan
    n_guard_trips: int = 0
    nis_mean: float = math.nan

    @property
    def selected(self) -> tuple:
        """No filter bank: always empty (attribute shared with ``EstimatorOutput``)."""
        return ()


#: [GA-SEA] the least roll-moment σ_f the gyro's variance may set [rad/s²]
SIGMA_F_MIN = 0.02
#: the tracked band centre's grid: ω̂_c = OMEGA_GRID^n
OMEGA_GRID = 1.005


@functools.lru_cache(maxsize=1024)
def _band_ab_qb(w: float, zeta: float, sigma: float, dt: float):
    """(A_b, Q_b) of :func:`.kernel.band_model` (cached; read-only arrays)."""
    Ab, _, Qb, _, _ = band_model(w, zeta, sigma, dt)
    Ab, Qb = np.ascontiguousarray(Ab), np.ascontiguousarray(Qb)
    Ab.flags.writeable = Qb.flags.writeable = False
    return Ab, Qb


class _Member:
    """One EKF of the bank: its base model and state."""

    def __init__(self, Ab, cb, Qb, hb, P0b, nf=0):
        self.Ab, self.cb, self.Qb, self.hb = (np.ascontiguousarray(a, dtype=float) for a in (Ab, cb, Qb, hb))
        self.P0b = np.asarray(P0b, dtype=float)
        self.nb = self.Ab.shape[0]
        self.nf = nf
        self.nx = 5 + self.nb + nf
        self.work = np.zeros((9, self.nx))
        self.F = np.zeros((self.nx, self.nx))
        self.Pn = np.zeros((self.nx, self.nx))
        self.out = np.zeros(6)
        self.x = np.zeros(self.nx)
        self.P = np.zeros((self.nx, self.nx))


class GravityAidedEstimator:
    """EKF on the arm's dynamics [2.1]–[2.6] with the base angle, rate, acceleration and the payload
    mass as states; measurements: the joint encoders and the gyro; input: the applied torque.

    With ``config.bank_sigma_jerk`` > 0 two EKFs run side by side — the configured base model and a
    white-jerk model of that intensity (for bases whose acceleration the band model does not cover,
    e.g. the double-frequency base) — and are combined by their running predictive likelihood
    L_m ← (1 − Ts/t_lik) L_m − ½ (ν'S⁻¹ν + ln det S), weights ∝ exp(L_m − max L) (t_lik = 2 s), as
    ``resonant``'s bank.

    Parameters
    ----------
    config : GravityAidedConfig
    dt : float
        Control / measurement period Ts [s].
    params : RigParams
        The model's (nominal) rig parameters.
    tau_max : (2,) array
        Motor torque limits [N m] (the commanded torque is clipped to them).
    encoder_res : float
        Encoder resolution [rad] (measurement noise res²/12).
    gyro_sigma : float
        Gyro noise σ per sample [rad/s] (``config.gyro_sigma`` overrides it when > 0).
    base_model : tuple, optional
        (A_b, c_b, Q_b, h_b, P0_b) of another linear base model (:mod:`.kernel`; the bounds' oracle);
        default: from ``config.base_model``. Given, there is no bank.
    """

    needs_arm = True
    T_LIK = 2.0

    def __init__(self, config: GravityAidedConfig, dt: float, *, params, tau_max, encoder_res: float,
                 gyro_sigma: float, base_model=None):
        self.config = config
        self.dt = float(dt)
        if not self.dt > 0.0:
            raise ValueError(f"sampling period dt must be > 0 (got {dt!r})")
        self.params = params
        p = params
        if config.m2_bias:      # the same [3.3]–[3.4] change as a real payload change
            dm = config.m2_bias
            a2 = params.a2 + dm * (params.l2 - params.a2) / (params.m2 + dm)
            J2 = params.M2 + dm * (params.rho + params.l2 ** 2) - (params.m2 + dm) * a2 ** 2
            p = params.replace(m2=params.m2 + dm, a2=a2, J2=J2)
        self.model_params = p
        nf = 2 if config.friction == "coulomb" else 0
        self.nf = nf
        self.pn = np.concatenate((p.packed(), [float(nf), config.friction_v, config.sigma_friction_rate ** 2]))
        self.l2, self.rho = float(p.l2), float(p.rho)
        self.tau_max = np.asarray(tau_max, dtype=float).copy()
        k2 = config.noise_inflation ** 2
        self.r_enc = k2 * float(encoder_res) ** 2 / 12.0 if encoder_res > 0 else 1e-12
        sg = config.gyro_sigma if config.gyro_sigma > 0.0 else float(gyro_sigma)
        if not sg > 0.0:
            raise ValueError("gravity_aided: the gyro noise σ must be > 0 (scenario sensors.gyro.sigma_deg_s "
                             "or estimator.gyro_sigma)")
        self.r_gyro = k2 * sg * sg
        c = config
        self.s = (c.sigma_tau1 ** 2, c.sigma_tau2 ** 2, c.sigma_m2_rate ** 2 if c.payload == "estimate" else 0.0)
        self.consider = c.payload == "consider"
        models = []
        if base_model is not None:
            models.append(base_model)
        else:
            if c.base_model == "jerk":
                Ab, cb, Qb, hb = jerk_model(c.sigma_jerk ** 2, self.dt)
                models.append((Ab, cb, Qb, hb, np.array([0.0, 1e-2, 1e-1])))
            elif c.base_model == "roll":           # one member per roll-moment band ω_f ([GA-SHIP])
                models += [roll_model(c.omega_0, c.zeta_0, w, c.zeta_f, c.sigma_f, self.dt) for w in c.omega_f]
            else:
                models.append(band_model(c.omega_c, c.zeta_c, c.sigma_ddqb, self.dt))
            if c.bank_sigma_jerk > 0.0:
                Ab, cb, Qb, hb = jerk_model(c.bank_sigma_jerk ** 2, self.dt)
                models.append((Ab, cb, Qb, hb, np.array([0.0, 1e-2, 1e-1])))
        self.members = [_Member(*m, nf=nf) for m in models]
        self._outs = np.zeros((len(self.members), 12))
        for i, m in enumerate(self.members):
            m.out = self._outs[i]                     # each member writes its row (k_ekf_step)
        self._fails = np.zeros(len(self.members), dtype=np.int64)
        self._res = np.zeros(8 + len(self.members))
        if base_model is None:
            for m in self.members:
                m.P0b = m.P0b.copy()
                m.P0b[0] = c.sigma_qb0 ** 2
        self.n_members = len(self.members)
        # ω_c tracking (band model): ω̂_c² = E[q̂̇b²] / E[(q̂b − E q̂b)²] on member 0's own estimates
        self.track = base_model is None and c.base_model == "band" and c.omega_track_s > 0.0
        # the hull's cubic stiffness [GA-SHIP] on the hull members (the roll bands, or a given base model)
        n_hull = 1 if base_model is not None else (len(c.omega_f) if c.base_model == "roll" else 0)
        for i, m in enumerate(self.members):
            m.pn = np.concatenate((self.pn, [c.cubic])) if c.cubic and i < n_hull else self.pn
        # a bank of one size (the roll bands): every member's arrays are views of stacked ones, stepped
        # in one compiled call (k_bank_step); the same arithmetic as one call per member
        M = self.members
        self._stack = None
        if len(M) > 1 and len({(m.nx, m.nb, m.pn.shape[0]) for m in M}) == 1:
            names = ("pn", "Ab", "cb", "Qb", "hb", "x", "P", "work", "F", "Pn")
            self._stack = {a: np.ascontiguousarray(np.stack([getattr(m, a) for m in M])) for a in names}
            for i, m in enumerate(M):
                for a in names:
                    setattr(m, a, self._stack[a][i])
        # [GA-SEA] the roll moment's σ_f from the gyro's variance (roll model, sigma_f_track_s > 0)
        self.sf_track = base_model is None and c.base_model == "roll" and c.sigma_f_track_s > 0.0
        if self.sf_track:
            from scipy.linalg import solve_continuous_lyapunov
            roll = self.members[:len(c.omega_f)]
            self._q_unit = [m.Qb / c.sigma_f ** 2 for m in roll]                 # Q_b ∝ σ_f²
            self._rate_gain = []                   # each band's stationary E[q̇b²] per unit σ_f² (linear hull)
            for m, w in zip(roll, c.omega_f):
                G = np.zeros((4, 4))
                G[3, 3] = 4.0 * c.zeta_f * w ** 3
                self._rate_gain.append(float(solve_continuous_lyapunov(m.Ab, -G)[1, 1]))
            self._a_sf = min(1.0, self.dt / c.sigma_f_track_s)
            self._r_rate = sg * sg                 # the gyro's own noise variance (not inflated)
        self._a_w = min(1.0, self.dt / c.omega_track_s) if self.track else 0.0
        self._n_upd = max(1, int(round(1.0 / self.dt)))
        self._t_track = c.omega_track_s
        self.a_lik = 1.0 - min(1.0, self.dt / self.T_LIK)
        self.startup_n = int(round(STARTUP_S / self.dt))
        # the consistency guard and the gyro-only estimator it falls back to (run on every sample, so
        # it is converged when needed); none for a given base model (the bounds' oracle)
        self.guard = self.fallback = None
        if c.guard_nis > 0.0 and base_model is None:
            nis0 = 3.0 / c.noise_inflation ** 2            # a consistent filter's mean NIS
            self.guard = ConsistencyGuard(c.guard_nis * nis0, RELEASE_RATIO * nis0, c.guard_window_s,
                                          c.guard_recover_s, self.dt, members=len(self.members))
            self.fallback = ResonantEstimator(ResonantConfig(), self.dt)     # the gyro-only method
        # [GA-LP] the delivered q̂b through a first-order low pass (not for a given base model: the oracle)
        self._lp_a = math.exp(-self.dt / c.output_tau_s) if c.output_tau_s > 0.0 and base_model is None else 0.0
        self.reset()

    @property
    def weights(self) -> np.ndarray:
        """The members' current likelihood weights."""
        return self._res[8:].copy()

    # the single-model view (the bounds' oracle changes the base model between samples)
    @property
    def x(self):
        return self.members[0].x

    @property
    def P(self):
        return self.members[0].P

    @property
    def Ab(self):
        return self.members[0].Ab

    @Ab.setter
    def Ab(self, v):
        self._set_member_array(0, "Ab", v)

    @property
    def Qb(self):
        return self.members[0].Qb

    @Qb.setter
    def Qb(self, v):
        self._set_member_array(0, "Qb", v)

    def _set_member_array(self, i: int, name: str, v) -> None:
        """A member's model array: copied into the stack when the bank is stacked (its arrays are
        views), else the member's own."""
        if self._stack is not None:
            getattr(self.members[i], name)[...] = v
        else:
            setattr(self.members[i], name, np.ascontiguousarray(v, dtype=float))

    def reset(self) -> None:
        """Back to the state before the first sample (counters cleared)."""
        c = self.config
        self.j = 0
        for m in self.members:                    # in place (the stacked bank's views)
            m.x[:] = 0.0
            m.P[:] = np.diag(np.concatenate(([1e-4, 1e-4, 1e-2, 1e-2], m.P0b, [c.sigma_friction0 ** 2] * m.nf,
                                             [c.sigma_m2 ** 2 if c.payload != "fixed" else 0.0])))
        self.L = np.zeros(self.n_members)
        self._res[:] = 0.0
        self._res[8:] = 1.0 / self.n_members
        self.n_skipped = self.n_dropped = self.n_saturated = 0
        self._qb_lp = None
        if self.sf_track:
            self._v_rate = None
            self._set_sea(c.sigma_f)
        if self.guard is not None:
            self.guard.reset()
            self.fallback.reset()
        if self.track:
            self.omega_c = c.omega_c
            v0 = math.radians(1.0) ** 2              # start: the ratio is the configured ω_c
            self._wstat = [0.0, v0, c.omega_c ** 2 * v0]
            self._set_band(c.omega_c)
        else:
            self.omega_c = c.omega_c if c.base_model == "band" else math.nan

    def _set_band(self, w: float) -> None:
        """Member 0's band model at centre ``w`` (A_b, Q_b; the states keep their meaning). The tracked
        centre is rounded to a log grid of OMEGA_GRID steps (0.5 %) (:meth:`_track`) whose models are
        cached, so the Van Loan ``expm`` runs once per grid point and process, not once per second."""
        c = self.config
        Ab, Qb = _band_ab_qb(w, c.zeta_c, c.sigma_ddqb, self.dt)
        self._set_member_array(0, "Ab", Ab)
        self._set_member_array(0, "Qb", Qb)
        self.omega_c = w

    def _set_sea(self, sigma_f: float) -> None:
        """Every roll member's Q_b for the roll moment's stationary σ_f [rad/s²]."""
        for m, q in zip(self.members, self._q_unit):
            np.multiply(q * sigma_f, sigma_f, out=m.Qb)          # in place: it may be a view of the stack
        self.sigma_f_hat = sigma_f

    def _track_sea(self, y: float, ok: bool, j: int) -> None:
        """[GA-SEA] after sample ``j``: the gyro's mean square over an exponential window of
        ``sigma_f_track_s``; once per second from t = that, σ̂_f² = (E[y²] − σ_g²) / g_b, g_b the
        stationary E[q̇b²] per unit σ_f² of the highest-weight band's linear model, for every band
        (at least SIGMA_F_MIN)."""
        if ok:
            v = y * y
            self._v_rate = v if self._v_rate is None else self._v_rate + self._a_sf * (v - self._v_rate)
        if (j + 1) % self._n_upd == 0 and (j + 1) * self.dt >= self.config.sigma_f_track_s \
                and self._v_rate is not None:
            n = len(self._q_unit)
            best = int(np.argmax(self._res[8:8 + n]))
            s2 = (self._v_rate - self._r_rate) / self._rate_gain[best]
            self._set_sea(math.sqrt(max(s2, SIGMA_F_MIN ** 2)))

    def _track(self, qb: float, dqb: float, j: int) -> None:
        """After sample ``j``: update the windows with member 0's a-posteriori q̂b, q̂̇b; once per second
        (from t = omega_track_s) move ω_c to the ratio."""
        a, s = self._a_w, self._wstat
        s[0] += a * (qb - s[0])
        d = qb - s[0]
        s[1] += a * (d * d - s[1])
        s[2] += a * (dqb * dqb - s[2])
        if (j + 1) % self._n_upd == 0 and (j + 1) * self.dt >= self._t_track and s[1] > 0.0:
            w0 = self.omega_c
            w = min(max(math.sqrt(s[2] / s[1]), w0 / OMEGA_TRACK_STEP, OMEGA_TRACK_MIN),
                    w0 * OMEGA_TRACK_STEP, OMEGA_TRACK_MAX)
            self._set_band(OMEGA_GRID ** round(math.log(w) / math.log(OMEGA_GRID)))

    def _restart(self, m: _Member, enc) -> None:
        """A member back to the prior around the current encoder readings (non-finite or non-positive
        innovation covariance: it diverged); the sample clock and counters continue."""
        c = self.config
        m.x[:] = 0.0
        m.P[:] = np.diag(np.concatenate(([1e-4, 1e-4, 1e-2, 1e-2], m.P0b, [c.sigma_friction0 ** 2] * m.nf,
                                         [c.sigma_m2 ** 2 if c.payload != "fixed" else 0.0])))
        e = [float(v) for v in enc[:2]]
        if all(math.isfinite(v) for v in e):
            m.x[0], m.x[1] = e

    def push(self, y: float, enc=None, tau_prev=None) -> GravityAidedOutput:
        """One control sample: gyro ``y`` [rad/s], encoder readings ``enc`` = (q1, q2) [rad] at t_k and
        the torque ``tau_prev`` [N m] commanded at t_{k−1} (None at the first sample)."""
        if enc is None:
            raise ValueError("method gravity_aided needs the joint-encoder readings and the commanded torque "
                             "(push(y, enc, tau_prev)); it cannot run on the gyro alone")
        y = float(y)
        e1, e2 = float(enc[0]), float(enc[1])
        if self.j == 0:
            for m in self.members:
                m.x[0], m.x[1] = e1, e2
            t1 = t2 = 0.0
            dt = 0.0
        else:
            u = (0.0, 0.0) if tau_prev is None else tau_prev
            m1, m2 = self.tau_max
            t1, t2 = min(max(float(u[0]), -m1), m1), min(max(float(u[1]), -m2), m2)
            if t1 != float(u[0]) or t2 != float(u[1]):
                self.n_saturated += 1
            dt = self.dt
        ok = math.isfinite(y)
        if not ok:
            self.n_skipped += 1
        s1, s2, sm = self.s
        fails = self._fails
        st = self._stack
        if st is not None:
            k_bank_step(st["pn"], self.l2, self.rho, st["Ab"], st["cb"], st["Qb"], st["hb"], st["x"], st["P"], t1,
                        t2, e1, e2, y if ok else 0.0, ok, dt, s1, s2, sm, self.r_enc, self.r_gyro, self.consider,
                        st["work"], st["F"], st["Pn"], self._outs, fails)
        else:
            for i, m in enumerate(self.members):
                fails[i] = k_ekf_step(m.pn, self.l2, self.rho, m.Ab, m.cb, m.Qb, m.hb, m.x, m.P, t1, t2, e1, e2,
                                      y if ok else 0.0, ok, dt, s1, s2, sm, self.r_enc, self.r_gyro, self.consider,
                                      m.work, m.F, m.Pn, m.out)
        fail_any = bool(fails.any())
        if fail_any:
            for i, m in enumerate(self.members):
                if fails[i]:
                    self.n_dropped += 1
                    if fails[i] == 2:
                        self._restart(m, enc)
        k_combine(self._outs, fails, self.L, self.a_lik, self._res)
        qb, dqb, ddqb, dm, var, best, nis, pm = self._res[:8].tolist()
        if self._lp_a:                      # [GA-LP] on the arm's estimate (the fallback's passes as it is)
            qb, self._qb_lp = lowpass_step(self._qb_lp, qb, self._lp_a)
        sq = math.sqrt(max(var, 0.0))
        held = gated = False
        trips, nis_mean = 0, math.nan
        if self.guard is not None:
            fb_qb, fb_dqb = self.fallback.step(y)
            held = self.guard.step(self._outs[:, 3].tolist())
            # while the arm pins nothing (σ_qb > 1°) or the EKF is starting, the gyro-only method's too
            gated = held or sq > GYRO_ONLY_SIGMA or self.j < self.startup_n
            trips, nis_mean = self.guard.trips, self.guard.mean
            if gated:
                qb, dqb, ddqb = fb_qb, fb_dqb, math.nan
        if held:
            st = "gyro-fallback"
        elif not ok:
            st = "skipped-sample"
        elif fail_any:
            st = "reset"
        elif sq > GYRO_ONLY_SIGMA:
            st = "gyro-only"
        elif self.j < self.startup_n:
            st = "startup"
        else:
            st = "ok"
        t = self.j * self.dt
        w_now = self.omega_c
        if self.track:
            x0 = self.members[0].x
            self._track(float(x0[4]), float(x0[5]), self.j)
        if self.sf_track:
            self._track_sea(y, ok, self.j)
        self.j += 1
        return GravityAidedOutput(t, qb, dqb, ddqb, st, self.n_skipped, self.n_dropped,
                                  self.model_params.m2 + dm, sq, math.sqrt(max(pm, 0.0)), nis, self.n_saturated,
                                  selected_mask=1 << int(best), omega_c=w_now, fallback=gated,
                                  n_guard_trips=trips, nis_mean=nis_mean)

    def _run_pushed(self, ys, z, tau) -> dict:
        """:meth:`run`'s result from :meth:`push` on every sample."""
        K = ys.shape[0]
        cols = {k: np.empty(K) for k in ("qb", "dqb", "ddqb", "m2", "sigma_qb", "nis", "omega_c")}
        W, fb = np.empty((K, self.n_members)), np.zeros(K, dtype=bool)
        for k in range(K):
            o = self.push(ys[k], z[k], tau[k - 1] if k else None)
            for name, col in cols.items():
                col[k] = getattr(o, name)
            W[k], fb[k] = self.weights, o.fallback
        return {"t": np.arange(K) * self.dt, **cols, "weights": W, "fallback": fb}

    def run(self, ys, enc, tau) -> dict:
        """Offline run of a whole record (the same EKF steps as :meth:`push`, one compiled loop per
        member, then the same likelihood combination): ``ys`` (K,) gyro, ``enc`` (K, 2) encoder readings
        q1, q2, ``tau`` (K, 2) the torque commanded at each sample. Returns arrays ``t``, ``qb``,
        ``dqb``, ``ddqb``, ``m2``, ``sigma_qb``, ``nis`` (of the highest-weight member), ``weights``,
        ``omega_c`` (the band centre in force at each sample), ``fallback`` (the samples whose ``qb``,
        ``dqb`` are the gyro-only fallback's, as :attr:`GravityAidedOutput.fallback`; ``ddqb`` NaN there)."""
        ys = np.ascontiguousarray(ys, dtype=float)
        z = np.ascontiguousarray(np.asarray(enc, dtype=float)[:, :2])
        tau = np.ascontiguousarray(tau, dtype=float)
        K = ys.shape[0]
        if z.shape[0] != K or tau.shape != (K, 2):
            raise ValueError(f"gravity_aided.run: {K} gyro samples need ({K}, 2) encoder and torque arrays "
                             f"(got {z.shape}, {tau.shape})")
        if self.j != 0:
            raise ValueError("gravity_aided.run starts from a fresh estimator (call reset())")
        if self.sf_track:                   # the bands' Q_b follow the combined weights: sample by sample
            return self._run_pushed(ys, z, tau)
        s1, s2, sm = self.s
        recs = []
        omega = np.full(K, self.omega_c)
        for i, m in enumerate(self.members):
            rec = np.zeros((K, 7))
            m.x[0], m.x[1] = z[0]
            step = self._n_upd if (self.track and i == 0) else K
            for k0 in range(0, K, step):          # member 0 tracking ω_c: one compiled chunk per update
                k1 = min(K, k0 + step)
                k_ekf_run(m.pn, self.l2, self.rho, m.Ab, m.cb, m.Qb, m.hb, m.x, m.P, tau, z, ys, self.dt, s1,
                          s2, sm, self.r_enc, self.r_gyro, self.consider, float(self.tau_max[0]),
                          float(self.tau_max[1]), rec, k0, k1)
                if step < K:
                    for k in range(k0, k1):
                        omega[k] = self.omega_c
                        self._track(float(rec[k, 0]), float(rec[k, 1]), k)
            recs.append(rec)
        self.j = K
        R = np.stack(recs)                                    # (members, K, 7)
        if self.n_members > 1:
            from scipy.signal import lfilter
            u = -0.5 * (R[:, :, 5] + R[:, :, 6])
            u[~np.isfinite(u)] = -1e6
            L = lfilter([1.0], [1.0, -self.a_lik], u, axis=1)
            W = np.exp(L - L.max(axis=0))
            W /= W.sum(axis=0)
        else:
            W = np.ones((1, K))
        self._res[8:] = W[:, -1]
        qb = np.sum(W * R[:, :, 0], axis=0)
        var = np.sum(W * (R[:, :, 4] ** 2 + (R[:, :, 0] - qb) ** 2), axis=0)
        best = np.argmax(W, axis=0)
        nis = R[best, np.arange(K), 5]
        dqb, ddqb = np.sum(W * R[:, :, 1], axis=0), np.sum(W * R[:, :, 2], axis=0)
        if self._lp_a:                      # [GA-LP], the same steps as push
            out, y, a = qb.tolist(), None, self._lp_a
            for k, x in enumerate(out):
                out[k], y = lowpass_step(y, x, a)
            qb, self._qb_lp = np.array(out), y
        gated = np.zeros(K, dtype=bool)
        sigma_qb = np.sqrt(var)
        if self.guard is not None:          # the same rules as push: guard, σ_qb > 1°, the first second
            gated = self.guard.run(R[:, :, 5]) | (sigma_qb > GYRO_ONLY_SIGMA) | (np.arange(K) < self.startup_n)
            fb = self.fallback.run(ys)
            qb, dqb = np.where(gated, fb["qb"], qb), np.where(gated, fb["dqb"], dqb)
            ddqb = np.where(gated, np.nan, ddqb)
        return {"t": np.arange(K) * self.dt, "qb": qb, "dqb": dqb,
                "ddqb": ddqb, "m2": self.model_params.m2 + np.sum(W * R[:, :, 3], axis=0),
                "sigma_qb": sigma_qb, "nis": nis, "weights": W.T, "omega_c": omega, "fallback": gated}
