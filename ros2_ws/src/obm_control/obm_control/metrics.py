"""Run metrics (OBM_SPEC §6): steady-state error ē, peak torques, saturation.

ē uses the true plant state and the *filtered* reference, as the spec asks. (The spec's remark that
the choice does not matter from 16 s on is not quite right: at 16 s the filter still lacks
e^-7.5 = 5.5e-4 of the step, 0.05° of rg2's 90°, which moves ē of a good controller by ~2 %.) Samples t = 16.00 … 20.00 s (401 per link, scaled to the run's Ts and duration: the last
4 s of the run). Attitude: ē = ‖e_s‖_F / √(2·401) over both links in the problem's coordinates
(global angles for attitude_global); position: e = distance of the payload centre from the final
goal, ē = ‖e_s‖_F / √401.
"""
from __future__ import annotations

import numpy as np

from obm_plant.kinematics import payload_position

STEADY_WINDOW_S = 4.0


def tracking_error(problem: str, params, log) -> np.ndarray:
    """Error samples in the problem's coordinates: (N, 2) [rad] for attitude, (N,) [m] for position."""
    q, qb, goal = log["q"], log["qb"], log["goal"]
    if problem == "attitude_local":
        return goal - q
    if problem == "attitude_global":
        qg = np.column_stack([qb + q[:, 0], qb + q[:, 0] + q[:, 1]])
        return goal - qg
    final = goal[-1]
    pos = payload_position(params, q.T, qb).T          # all samples at once (elementwise, as per sample)
    return np.linalg.norm(pos - final, axis=1)


def steady_state_slice(t: np.ndarray) -> slice:
    """Samples of the last ``STEADY_WINDOW_S`` seconds, both ends included (401 at Ts = 0.01, 20 s)."""
    t_end = t[-1]
    k0 = int(np.searchsorted(t, t_end - STEADY_WINDOW_S - 1e-9))
    return slice(k0, len(t))


#: the chattering measure's cutoff [Hz] (``torque_rms_above_20hz``)
CHATTER_CUTOFF_HZ = 20.0


def torque_rms_above(t, tau, cutoff_hz: float = CHATTER_CUTOFF_HZ) -> list[float]:
    """RMS [N m] per joint of the applied torque's content above ``cutoff_hz`` in the steady-state window
    (:func:`steady_state_slice`, the RMSE's samples): the chattering measure ``torque_rms_above_20hz``.

    Definition: x = the window's N torque samples minus their mean, X = DFT(x) (one-sided, bins
    f_m = m/(N Ts)); rms = √(Σ_{f_m > fc} w_m |X_m|²)/N with w_m = 2 except w = 1 at f = 0 and at the
    Nyquist bin of an even N. By Parseval this is the rms of the ideal high-pass of x (the bins above
    fc, no window); a sinusoid of amplitude A on a bin above fc contributes A/√2.
    """
    sl = steady_state_slice(np.asarray(t))
    x = np.asarray(tau, dtype=float)[sl]
    x = x - x.mean(axis=0)
    n = len(x)
    X = np.fft.rfft(x, axis=0)
    f = np.fft.rfftfreq(n, d=float(t[1] - t[0]))
    w = np.where((f == 0) | (f == f[-1]) & (n % 2 == 0), 1.0, 2.0)    # one-sided spectrum weights
    P = (w[:, None] * np.abs(X) ** 2 / n**2)[f > cutoff_hz].sum(axis=0)
    return np.sqrt(P).tolist()


def run_summary(scenario, res) -> dict:
    """A run's figures as ``obm simulate --json`` and a campaign row give them: the runner's metrics,
    the scenario's ``sampling_period`` and ``torque_limit_scale``, and ``torque_rms_above_20hz``."""
    return dict(res.metrics, sampling_period=scenario.Ts, torque_limit_scale=scenario.torque_limit_scale,
                torque_rms_above_20hz=torque_rms_above(res.log["t"], res.log["tau"], 20.0))


def window_metrics(problem: str, params, log, window) -> dict:
    """The ``rmse_window`` metric over t0 <= t <= t1 [s], clipped to the run.

    Keys: ``t0``, ``t1`` (the bounds used), ``samples``, ``rmse`` (ē as the ``rmse`` key, same unit;
    None when the window holds no sample) and ``base_rmse_deg``: rms of ``qb_ctrl`` − ``qb``, the error
    of the base angle the controller used (the estimate's with ``base_source: estimator``).
    """
    t = log["t"]
    t0, t1 = max(float(window[0]), float(t[0])), min(float(window[1]), float(t[-1]))
    s = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    out = {"t0": t0, "t1": t1, "samples": int(s.sum()), "rmse": None}
    if not s.any():
        return out
    if problem == "position_global":
        e = tracking_error(problem, params, {k: log[k][s] for k in ("q", "qb")} | {"goal": log["goal"]})
        out["rmse"] = float(np.linalg.norm(e) / np.sqrt(e.size)) * 1e3
    else:
        e = tracking_error(problem, params, {k: log[k][s] for k in ("q", "qb", "goal")})
        out["rmse"] = float(np.rad2deg(np.linalg.norm(e) / np.sqrt(e.size)))
    if "qb_ctrl" in log:
        out["base_rmse_deg"] = float(np.rad2deg(np.sqrt(np.mean((log["qb_ctrl"][s] - log["qb"][s]) ** 2))))
    return out


def compute_metrics(problem: str, params, log, tau_max, rmse_window=None) -> dict:
    """Metrics of a run log (dict of arrays with keys t, q, qb, goal, tau, tau_raw); with
    ``rmse_window = (t0, t1)`` [s] also ``rmse_window`` (:func:`window_metrics`)."""
    sl = steady_state_slice(log["t"])
    if problem == "position_global":
        e = tracking_error(problem, params, {k: log[k][sl] for k in ("q", "qb")} | {"goal": log["goal"]})
        rmse, unit = float(np.linalg.norm(e) / np.sqrt(e.size)) * 1e3, "mm"
    else:
        e = tracking_error(problem, params, {k: log[k][sl] for k in ("q", "qb", "goal")})
        rmse, unit = float(np.rad2deg(np.linalg.norm(e) / np.sqrt(e.size))), "deg"
    tau, tau_raw = log["tau"], log["tau_raw"]
    sat = np.abs(tau_raw) > np.asarray(tau_max) * (1 + 1e-12)
    out = {
        "rmse": rmse,
        "rmse_unit": unit,
        "peak_torque": np.abs(tau).max(axis=0).tolist(),
        "saturated_fraction": sat.mean(axis=0).tolist(),
        "saturated_fraction_any": float(sat.any(axis=1).mean()),
        "steady_state_samples": int(len(log["t"][sl])),
    }
    if rmse_window is not None:
        out["rmse_window"] = window_metrics(problem, params, log, rmse_window)
    return out
