"""Streaming base-angle estimator from a rate gyro (OBM_SPEC §10, [7.1]–[7.27]).

Per gyro sample y_k [rad/s] (period Δt): the filter bank of :mod:`.filters` on the current FFT model
of :mod:`.fft_model` estimates the rate, :mod:`.selection` combines the filters whose innovations
are consistent, and :mod:`.integration` integrates the combined rate to q̂b with drift compensation.
All buffers are preallocated (ring buffers); the cost per sample does not depend on the run length
(the model rebuild, O(N_w log N_w + N_w n), happens once every Δt_FFT).

Timeline (j = 0, 1, … sample index; N_w = round(T_FFT/Δt), M = round(Δt_FFT/Δt)):

* ``startup`` (j < N_w): no model yet. q̂̇b = the raw gyro sample, q̂b = trapezoidal integral of
  the raw gyro from q̂b = 0 at j = 0 (the base is assumed at rest at the start, as the ship-roll
  model's initial state). No drift compensation (ω_max unknown); the error grows like σ √(Δt t).
* After sample j = N_w − 1 + iM (i = 0, 1, …) the model is rebuilt from the last N_w samples; the
  filters restart from the model (x̂_{0|−1}, P_0, R of §10 item 2) with the time origin at the next
  sample.
* ``warmup``: filters running, compensation not yet active (j < N_w + n_m − 1, spec item 5).
* ``ok``: filters running, selective combination, compensated integral (with ``comp_fade_s`` > 0
  the compensation is faded in over that time when it first switches on).
* ``kept-model``: the last rebuild window had no dominant mode (base at rest); the previous model
  and the filters' states are kept until a rebuild finds a mode again.
* ``no-model``: no window so far had a dominant mode; behaves like start-up but with the moving
  mean over n_m = N_w samples (the whole window) subtracted.
* ``fallback``: no filter passed the selection test; the filter with the smallest α̂ − α is used.
* ``all-dropped``: every filter was dropped (non-finite or non-positive-definite P); the raw gyro
  is integrated until the next rebuild.
* ``skipped-sample``: y_k was NaN/inf: it is counted and ignored; the filters only do the time
  update, the FFT window stores the combined prediction, the integrators use the combined prediction
  (the raw-gyro channel holds the last finite sample).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import EstimatorConfig
from .fft_model import HarmonicModel, identify_modes, initial_conditions
from .filters import FilterBank
from .integration import DriftCompensatedIntegrator
from .selection import SelectiveCombiner

STATUSES = ("startup", "no-model", "warmup", "ok", "kept-model", "fallback", "all-dropped",
            "skipped-sample")
_ST = {s: i for i, s in enumerate(STATUSES)}


@dataclass(frozen=True, slots=True)
class EstimatorOutput:
    """Result of one :meth:`BaseEstimator.push`.

    Attributes
    ----------
    t : float
        Time of the sample since the first pushed sample [s] (j Δt).
    qb : float
        Base-angle estimate q̂b [rad].
    dqb : float
        Base-rate estimate q̂̇b [rad/s].
    selected_mask : int
        Bitmask of the filters used (bit m = filter m, β_m = (m/N)²; bit N = Kalman).
    status : str
        One of ``STATUSES`` (see module docstring).
    n_skipped : int
        Non-finite gyro samples skipped so far.
    n_dropped : int
        Filter drop events so far (a filter dropped for one model period counts once).
    dropped_mask : int
        Filters dropped in the current model period.
    kept_model : bool
        The last rebuild found no dominant mode and kept the previous model.
    fallback : bool
        No filter passed the selection test at this sample (§10 Note fallback).
    n_models : int
        Number of models built so far.
    n_m : int
        Current innovation/drift window n_m [samples].
    """

    t: float
    qb: float
    dqb: float
    selected_mask: int
    status: str
    n_skipped: int
    n_dropped: int
    dropped_mask: int
    kept_model: bool
    fallback: bool
    n_models: int
    n_m: int

    @property
    def selected(self) -> tuple:
        """Indices of the filters used at this sample."""
        m, out, i = self.selected_mask, [], 0
        while m:
            if m & 1:
                out.append(i)
            m >>= 1
            i += 1
        return tuple(out)


class BaseEstimator:
    """Streaming estimator of qb, q̇b from rate-gyro samples (§10).

    Parameters
    ----------
    config : EstimatorConfig
        Parameters (T_FFT, Δt_FFT, n, N, detection threshold).
    dt : float
        Gyro sampling period Δt [s].
    """

    def __init__(self, config: EstimatorConfig, dt: float):
        self.config = config
        self.dt = float(dt)
        self.Nw, self.M = config.samples(self.dt)
        self.bank = FilterBank(config.n_modes, config.n_hinf)
        F = self.bank.n_filters
        self.n_filters = F
        self.combiner = SelectiveCombiner(F, self.Nw)
        # channels: 0 = combination, 1..F = single filters, F+1 = raw gyro
        self.integrator = DriftCompensatedIntegrator(F + 2, self.Nw, self.dt)
        self._window = np.zeros(self.Nw)
        self._rates = np.zeros(F + 2)
        self._n_fade = max(1, int(round(config.comp_fade_s / self.dt)))
        self.reset()

    # ------------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the state before the first sample (counters cleared)."""
        self.j = 0
        self._head = 0
        self._window[:] = 0.0
        self.model: HarmonicModel | None = None
        self.n_models = 0
        self.n_m = self.Nw
        self.kept_model = False
        self.comp_start = None
        self.n_skipped = 0
        self.n_dropped = 0
        self.dropped_mask = 0
        self.last_y = 0.0
        self.integrator.reset()
        self.integrator.set_window(self.Nw)
        self.bank.active[:] = False
        self._qb = 0.0
        self._dqb = 0.0
        self._mask = 0
        self._fallback = False
        self._status = 0

    # ------------------------------------------------------------------------------------------
    def _step(self, y: float) -> None:
        finite = bool(np.isfinite(y))
        F = self.n_filters
        rates = self._rates
        fallback = False
        if finite:
            self.last_y = y
        else:
            self.n_skipped += 1
        if self.model is None:
            r = y if finite else self.last_y
            rates[:] = r
            mask = 0
            status = _ST["startup"] if self.n_models == 0 and self.comp_start is None else _ST["no-model"]
        else:
            bank = self.bank
            dropped = bank.step(y if finite else np.nan)
            if dropped:
                self.n_dropped += bin(dropped).count("1")
                self.dropped_mask |= dropped
            r, mask, fallback, nact = self.combiner.step(bank)
            if nact == 0:
                r = y if finite else self.last_y
                rates[1:F + 1] = r
                status = _ST["all-dropped"]
            else:
                rp = bank.rate_post
                rates[1:F + 1] = np.where(bank.active, rp, r)
                if not finite:
                    status = _ST["skipped-sample"]
                elif self.kept_model:
                    status = _ST["kept-model"]
                elif fallback:
                    status = _ST["fallback"]
                else:
                    status = -1   # decided after integration (warmup / ok)
            rates[0] = r
            rates[F + 1] = y if finite else self.last_y
        if self.comp_start is not None and self.j >= self.comp_start:
            compensate = min(1.0, (self.j - self.comp_start + 1) / self._n_fade)
        else:
            compensate = 0.0
        out = self.integrator.step(rates, compensate)
        if status == -1:
            status = _ST["ok"] if compensate > 0.0 else _ST["warmup"]
        self._qb, self._dqb, self._mask, self._fallback, self._status = float(out[0]), float(r), mask, \
            bool(fallback), status
        # FFT window (ring buffer): the sample, or the combined estimate when it is missing
        self._window[self._head] = y if finite else r
        self._head = (self._head + 1) % self.Nw
        self.j += 1
        if self.j >= self.Nw and (self.j - self.Nw) % self.M == 0:
            self._rebuild()

    def _rebuild(self) -> None:
        """Identify a new model from the last N_w samples (§10 item 1) and restart the filters."""
        yw = np.concatenate((self._window[self._head:], self._window[:self._head]))
        model = identify_modes(yw, self.dt, self.config.n_modes, self.config.detect_pfa)
        if model is None:
            if self.model is not None:
                self.kept_model = True
            elif self.comp_start is None:
                self.comp_start = self.j          # no-model: compensate over the whole window
            return
        model0, x0, P0, R = initial_conditions(model, yw, self.dt)
        self.bank.reset(model0.transition_blocks(self.dt), x0, P0, R)
        n_m = int(round(2.0 * np.pi / (model.omega_max * self.dt)))
        self.n_m = min(max(n_m, 1), self.Nw)
        self.combiner.reset(self.n_m)
        self.integrator.set_window(self.n_m)
        if self.comp_start is None:
            self.comp_start = self.j + self.n_m - 1      # j ≥ T_FFT/Δt + n_m − 1 (spec item 5)
        self.model = model0
        self.n_models += 1
        self.kept_model = False
        self.dropped_mask = 0

    # ------------------------------------------------------------------------------------------
    def push(self, y: float) -> EstimatorOutput:
        """Process one gyro sample y [rad/s] (NaN/inf are skipped and counted)."""
        t = self.j * self.dt
        self._step(float(y))
        return EstimatorOutput(t, self._qb, self._dqb, self._mask, STATUSES[self._status],
                               self.n_skipped, self.n_dropped, self.dropped_mask, self.kept_model,
                               self._fallback, self.n_models, self.n_m)

    def run(self, ys) -> dict:
        """Push every sample of ``ys`` (same code path as :meth:`push`) and record arrays.

        Returns
        -------
        dict
            ``t`` [s], ``qb`` [rad], ``dqb`` [rad/s], ``qb_single`` (K, N+1) [rad] (each filter's own
            rate integrated and compensated like the combination), ``qb_raw`` [rad] (raw gyro,
            compensated), ``selected_mask`` (K,), ``status`` (K,) indices into ``STATUSES``.
        """
        ys = np.asarray(ys, dtype=float)
        K, F = ys.shape[0], self.n_filters
        rec = {"t": self.j * self.dt + np.arange(K) * self.dt, "qb": np.empty(K), "dqb": np.empty(K),
               "qb_single": np.empty((K, F)), "qb_raw": np.empty(K),
               "selected_mask": np.empty(K, dtype=np.int64), "status": np.empty(K, dtype=np.int8)}
        out = self.integrator.out
        for k in range(K):
            self._step(float(ys[k]))
            rec["qb"][k], rec["dqb"][k] = self._qb, self._dqb
            rec["qb_single"][k] = out[1:F + 1]
            rec["qb_raw"][k] = out[F + 1]
            rec["selected_mask"][k], rec["status"][k] = self._mask, self._status
        return rec


def warm_up_estimator(cfg: dict | None, dt: float) -> None:
    """Run a throwaway estimator through start-up, a model build and filtering on a synthetic roll,
    so every compiled kernel is loaded (or compiled, on a fresh checkout) before the first real
    sample: in a single-process lockstep graph a kernel compiled mid-run would stall the executor
    past the plant's command timeout."""
    est = make_estimator(cfg, dt)
    t = np.arange(getattr(est, "Nw", 0) + 1000) * dt
    ys = 0.2 * np.cos(2.0 * t) + 0.01 * np.sin(7.0 * t)
    if getattr(est, "needs_arm", False):
        z = np.zeros((t.size, 2))
        est.run(ys, z, z)
        est.reset()
        est.push(ys[0], (0.0, 0.0), None)
        return
    est.run(ys)


METHODS = ("proposed", "resonant", "gravity_aided")
#: methods that also need the joint encoders and the commanded torque (``push(y, enc, tau_prev)``)
ARM_METHODS = ("gravity_aided",)


def scenario_rig(scenario, nominal=None) -> dict:
    """The ``rig`` of :func:`make_estimator` for a scenario: what a model-based estimator
    (``gravity_aided``) may know — the nominal parameters (not the run's payload; default
    ``config/rig.yaml``), the scenario's torque limits, encoder resolution and gyro σ."""
    if nominal is None:
        from obm_plant.params import load_rig_params
        nominal = load_rig_params()
    return {"params": nominal, "tau_max": np.asarray(nominal.tau_max, dtype=float) * scenario.torque_limit_scale,
            "encoder_res": float(np.deg2rad(scenario.encoder_resolution_deg)),
            "gyro_sigma": float(np.deg2rad(scenario.gyro.get("sigma_deg_s", 8.0)))}


def make_estimator(cfg: dict | None, dt: float, *, rig=None):
    """Estimator from a scenario's ``estimator:`` block at gyro period dt [s].

    ``method`` selects it: ``proposed`` (default; §10, keys of :class:`EstimatorConfig`),
    ``resonant`` (:class:`~obm_estimation.resonant.ResonantEstimator`, keys of
    :class:`~obm_estimation.resonant.ResonantConfig`) or ``gravity_aided``
    (:class:`~obm_estimation.gravity_aided.GravityAidedEstimator`, keys of
    :class:`~obm_estimation.gravity_aided.GravityAidedConfig`). ``rig``: the model's rig for
    ``gravity_aided``, a mapping with ``params`` (RigParams, nominal payload), ``tau_max`` [N m],
    ``encoder_res`` [rad], ``gyro_sigma`` [rad/s]; missing entries default to the nominal rig
    (``config/rig.yaml``), its limits and resolution and σ = 8 °/s.
    """
    cfg = {} if cfg is None else cfg
    if not isinstance(cfg, dict):
        raise ValueError(f"estimator block must be a mapping (got {type(cfg).__name__})")
    method = cfg.get("method", "proposed")
    if method == "proposed":
        return BaseEstimator(EstimatorConfig.from_dict({k: v for k, v in cfg.items() if k != "method"}), dt)
    if method == "resonant":
        from .resonant import ResonantConfig, ResonantEstimator
        return ResonantEstimator(ResonantConfig.from_dict(cfg), dt)
    if method == "gravity_aided":
        from .gravity_aided import GravityAidedConfig, GravityAidedEstimator
        rig = dict(rig or {})
        params = rig.get("params")
        if params is None:
            from obm_plant.params import load_rig_params
            params = load_rig_params()
        return GravityAidedEstimator(GravityAidedConfig.from_dict(cfg), dt, params=params,
                                     tau_max=rig.get("tau_max", params.tau_max),
                                     encoder_res=rig.get("encoder_res", params.encoder_res),
                                     gyro_sigma=rig.get("gyro_sigma", float(np.deg2rad(8.0))))
    raise ValueError(f"estimator.method must be one of {', '.join(METHODS)} (got {method!r})")
