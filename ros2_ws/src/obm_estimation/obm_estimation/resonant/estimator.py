"""Streaming q̂b, q̂̇b from rate-gyro samples by ``method: resonant``.

Per gyro sample: the bank (:mod:`.bank`) of adaptive multi-resonator Kalman filters (:mod:`.kalman`)
runs one step and combines its members; the spectrum trackers (:mod:`.tracker`) take the sample, and
every ``t_update`` seconds (from ``t_first`` on) their model fits become the members' models and the
frequency tracker ω̂ is updated. No offline tuning: the model is identified online.

Robustness: NaN/inf gyro samples → time update only (``skipped-sample``); a non-finite or
non-positive innovation variance resets the member to the model's stationary covariance
(``reset``, counted); the spectrum window stores the bank's predicted measurement for a missing
sample.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .bank import bank_step
from .config import ResonantConfig
from .kalman import FilterStack, ResonantKF
from .model import resonator_blocks
from .tracker import SpectrumTracker

RESONANT_STATUSES = ("startup", "ok", "skipped-sample", "reset")
_RS = {s: i for i, s in enumerate(RESONANT_STATUSES)}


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
        self.stack = FilterStack(M, self.K)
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
        bank_step(y if finite else 0.0, finite, st.X, st.P, self.Phi, st.Qb, st.qbias, st.R, self.L,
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

    def step(self, y: float) -> tuple[float, float]:
        """:meth:`push` without its output record: (q̂b [rad], q̂̇b [rad/s]) after sample ``y``."""
        self._step(float(y))
        return self._qb, self._dqb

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
