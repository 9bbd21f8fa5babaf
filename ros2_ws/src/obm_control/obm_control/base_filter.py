"""The controller's filter of the base encoder reading: one resonator of tracked frequency, and a guard.

At Ts = 10 ms a base oscillating at 10°, 1 Hz crosses about 3.5 counts of a 0.18° encoder per sample, so
the reading's quantisation error is white (variance res²/12 per sample) and lies under a 10 ms law's
closed-loop modes; on the global problems it enters every joint reference (r1 = rg1 − qb, ...).
docs/smc.md "The three misses are the base encoder's quantum in the references". No polynomial observer
removes white noise without lag; a model of the base motion can. This one models the reading as

    qb_k = c_k + y_k,    [y; z]_{k+1} = R(ω_k Ts) [y; z]_k,    c, ω random walks               [BF1]

(R the rotation by ω Ts: a sinusoid of any amplitude and phase at ω) and runs an extended Kalman filter
on x = (c, y, z, ω) with the reading's noise variance res²/12 [BF2]. Its normalised innovation
ν²/S is averaged exponentially over ``tau_nis_s`` [BF3], and so are the mean and the variance of the
tracked |ω| over ``TAU_OMEGA_S`` [BF3b]. The estimate c + y is used while both say "one line": it
engages when the innovation's mean is below ``nis_on`` and |ω|'s relative spread below ``OMEGA_SPREAD_ON``,
and lets go above ``nis_off`` or ``OMEGA_SPREAD_OFF`` [BF4]; otherwise the raw reading is used. So a base
motion the model does not fit gets the reading as it is, not a wrong estimate: two frequencies fail the
innovation test, and a broadband sea, which can pass it for seconds at a time, fails the frequency's
(docs/smc.md). The guard never feeds back into the EKF, which runs on every sample.

``BaseFilter(Ts, res)(reading) -> reading used``; ``res`` = 0 (an exact reading) passes the reading on.
Scenario key ``base_filter: {model: resonator}`` (:class:`obm_control.controller.ControllerStep`).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["BaseFilter"]

# defaults (docs/smc.md "A filter of the base reading"): process noise densities per second
Q_BIAS = 1e-10          # c [rad²/s]
Q_OSC = 1e-6            # y, z [rad²/s]
Q_OMEGA = 1e-2          # ω [(rad/s)²/s]
OMEGA0 = 3.0            # prior ω [rad/s] (the base at rest gives no frequency)
SIGMA_OMEGA0 = 3.0      # its σ [rad/s]
TAU_NIS_S = 1.0
NIS_ON = 5.0
NIS_OFF = 15.0
TAU_OMEGA_S = 1.0       # window of |ω|'s mean and variance [BF3b]
OMEGA_SPREAD_ON = 0.05  # relative std of |ω| below which the guard may engage
OMEGA_SPREAD_OFF = 0.10  # ... above which it lets go


class BaseFilter:
    """[BF1]–[BF4] for one encoder of quantum ``res`` [rad] read every ``Ts`` [s]."""

    def __init__(self, Ts: float, res: float, *, tau_nis_s: float = TAU_NIS_S, nis_on: float = NIS_ON,
                 nis_off: float = NIS_OFF) -> None:
        if not (Ts > 0.0 and res >= 0.0 and tau_nis_s > 0.0 and 0.0 < nis_on <= nis_off):
            raise ValueError(f"base filter: need Ts > 0, res >= 0, tau_nis_s > 0, 0 < nis_on <= nis_off "
                             f"(got {Ts}, {res}, {tau_nis_s}, {nis_on}, {nis_off})")
        self.Ts, self.res = float(Ts), float(res)
        self.R = self.res * self.res / 12.0                                   # [BF2]
        self.Q = np.diag((Q_BIAS, Q_OSC, Q_OSC, Q_OMEGA)) * self.Ts
        self.a = self.Ts / tau_nis_s
        self.a_w = self.Ts / TAU_OMEGA_S
        self.spread_on, self.spread_off = OMEGA_SPREAD_ON, OMEGA_SPREAD_OFF
        self.w_mean: float | None = None        # [BF3b]
        self.w_var = 0.0
        self.nis_on, self.nis_off = float(nis_on), float(nis_off)
        self.x: np.ndarray | None = None
        self.P: np.ndarray | None = None
        self.nis_mean = 1.0
        self.engaged = False
        self.samples = 0
        self.engaged_samples = 0

    @property
    def omega(self) -> float:
        """The tracked frequency |ω| [rad/s] (NaN before the first reading)."""
        return float("nan") if self.x is None else abs(float(self.x[3]))

    def __call__(self, reading: float) -> float:
        reading = float(reading)
        self.samples += 1
        if self.R == 0.0:                        # an exact reading: nothing to filter
            return reading
        if self.x is None:
            self.x = np.array((reading, 0.0, 0.0, OMEGA0))
            self.P = np.diag((self.R, 1e-4, 1e-4, SIGMA_OMEGA0 ** 2))
        c, y, z, w = self.x.tolist()
        cs, sn = math.cos(w * self.Ts), math.sin(w * self.Ts)
        F = np.array(((1.0, 0.0, 0.0, 0.0),
                      (0.0, cs, sn, self.Ts * (-sn * y + cs * z)),
                      (0.0, -sn, cs, self.Ts * (-cs * y - sn * z)),
                      (0.0, 0.0, 0.0, 1.0)))
        xp = np.array((c, cs * y + sn * z, -sn * y + cs * z, w))
        Pp = F @ self.P @ F.T + self.Q
        Hp = Pp[0] + Pp[1]                       # P Hᵀ with H = (1, 1, 0, 0)
        S = Hp[0] + Hp[1] + self.R
        K = Hp / S
        nu = reading - (xp[0] + xp[1])
        self.x = xp + K * nu
        self.P = Pp - np.outer(K, Hp)
        self.P = 0.5 * (self.P + self.P.T)
        self.nis_mean += self.a * (nu * nu / S - self.nis_mean)              # [BF3]
        w = abs(float(self.x[3]))
        if self.w_mean is None:
            self.w_mean = w
        self.w_mean += self.a_w * (w - self.w_mean)                          # [BF3b]
        self.w_var += self.a_w * ((w - self.w_mean) ** 2 - self.w_var)
        spread = math.sqrt(self.w_var) / self.w_mean if self.w_mean > 0.0 else math.inf
        if self.engaged:                                                     # [BF4]
            self.engaged = self.nis_mean < self.nis_off and spread < self.spread_off
        else:
            self.engaged = self.nis_mean < self.nis_on and spread < self.spread_on
        if not self.engaged:
            return reading
        self.engaged_samples += 1
        return float(self.x[0] + self.x[1])
