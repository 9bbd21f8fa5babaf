"""Ship-roll base motion of chapter 7 (OBM_SPEC §4, [7.28]–[7.29]).

The base follows the roll of a ship driven by a Bretschneider wave force:

    q̈b + 0.50 q̇b + 5.0 qb + c qb³ = f_w(t)                                  [7.29]
    f_w(t) = Σ_i G_A A_i sin(θ_i(t)),   θ̇_i = G_w ω_i m(t),  θ_i(0) = φ_i     [7.28]

with A_i, ω_i, φ_i from :func:`obm_plant.oscillation.bretschneider_components` ([2.8]–[2.10],
unscaled ω_i), wave model 1 (G_w = 3, G_A = 3) or 2 (G_w = 1.5, G_A = 2), ship model A (c = 0),
B (c = 200, hard spring) or C (c = −30, soft spring), and m(t) the piecewise-linear
encounter-frequency multiplier (default: ×1 on 0–40 s, ramp to ×2 on 40–60 s, ×2 on 60–100 s,
ramp to ×1 on 100–120 s, ×1 on 120–160 s). The phase is accumulated, θ_i = φ_i + G_w ω_i ∫m dt,
(spec §4) and the integral of the piecewise-linear m is evaluated exactly.

The trajectory is integrated once at construction by fixed-step RK4 from rest on a fine grid;
``profile(t)`` interpolates qb, q̇b by cubic Hermite interpolation on that grid and returns q̈b
from the ODE [7.29] at the interpolated state and the exact force, so the three outputs are
mutually consistent to the grid's accuracy.
"""
from __future__ import annotations

import numpy as np

from .oscillation import bretschneider_components

#: Wave models [7.28]: name -> (G_w, G_A).
WAVE_MODELS = {"1": (3.0, 3.0), "2": (1.5, 2.0)}
#: Ship models [7.29]: name -> cubic stiffness c [1/(rad² s²)].
SHIP_MODELS = {"A": 0.0, "B": 200.0, "C": -30.0}
#: Case labels 'A1'…'C2' (ship model letter + wave model digit).
CASES = tuple(s + w for s in SHIP_MODELS for w in WAVE_MODELS)
#: Default encounter-frequency multiplier breakpoints (t [s], m [-]), spec §4.
DEFAULT_FREQ_PROFILE = ((0.0, 1.0), (40.0, 1.0), (60.0, 2.0), (100.0, 2.0), (120.0, 1.0), (160.0, 1.0))
#: Period boundaries [s] of the 160 s study (periods 1…5), spec §4/§10.
PERIOD_EDGES = (0.0, 40.0, 60.0, 100.0, 120.0, 160.0)

DAMPING = 0.50     # 1/s, [7.29]
STIFFNESS = 5.0    # 1/s², [7.29]


class FrequencyProfile:
    """Piecewise-linear multiplier m(t) on the wave frequencies and its exact integral.

    Parameters
    ----------
    breakpoints : sequence of (t [s], m [-])
        Strictly increasing times; m is held constant before the first and after the last point.
    """

    def __init__(self, breakpoints=DEFAULT_FREQ_PROFILE):
        bp = np.asarray(breakpoints, dtype=float)
        if bp.ndim != 2 or bp.shape[1] != 2 or bp.shape[0] < 1:
            raise ValueError("frequency profile must be a sequence of (t, multiplier) pairs")
        if np.any(np.diff(bp[:, 0]) <= 0.0):
            raise ValueError("frequency-profile times must be strictly increasing")
        if not np.all(np.isfinite(bp)) or np.any(bp[:, 1] <= 0.0):
            raise ValueError("frequency-profile multipliers must be finite and > 0")
        self.t = bp[:, 0].copy()
        self.m = bp[:, 1].copy()
        # integral of m from t[0] to each breakpoint (trapezoid is exact for piecewise-linear m)
        self._cum = np.concatenate(([0.0], np.cumsum(0.5 * (self.m[1:] + self.m[:-1]) * np.diff(self.t))))

    def __call__(self, t):
        """m(t) [-]."""
        return np.interp(t, self.t, self.m)

    def integral(self, t):
        """M(t) = ∫_0^t m(τ) dτ [s] (exact; m held outside the breakpoints)."""
        t = np.asarray(t, dtype=float)
        M = self._integral_from_t0(t) - self._integral_from_t0(np.zeros(()))
        return M

    def _integral_from_t0(self, t):
        t0, tn = self.t[0], self.t[-1]
        tc = np.clip(t, t0, tn)
        k = np.clip(np.searchsorted(self.t, tc, side="right") - 1, 0, max(len(self.t) - 2, 0))
        if len(self.t) == 1:
            inner = np.zeros_like(tc)
        else:
            tk, mk = self.t[k], self.m[k]
            slope = (self.m[k + 1] - mk) / (self.t[k + 1] - tk)
            d = tc - tk
            inner = self._cum[k] + mk * d + 0.5 * slope * d * d
        return inner + self.m[0] * np.minimum(t - t0, 0.0) + self.m[-1] * np.maximum(t - tn, 0.0)


class ShipRollMotion:
    """Ship roll [7.28]–[7.29] as a prescribed base motion with ``profile(t) -> (qb, dqb, ddqb)``.

    Parameters
    ----------
    A, w, phi : array_like
        Wave components: amplitudes [rad], unscaled angular frequencies [rad/s], phases [rad].
    G_w, G_A : float
        Wave-model frequency and amplitude gains [7.28].
    c : float
        Cubic stiffness of the ship model [1/(rad² s²)] [7.29].
    duration : float
        Length of the precomputed trajectory after onset [s]; ``profile`` rejects later times.
    onset : float
        Scenario time at which the ship starts from rest [s]; the base rests before it.
    freq_profile : FrequencyProfile or sequence of (t, m)
        Encounter-frequency multiplier (time measured from onset).
    grid_dt : float
        RK4 step and interpolation grid spacing [s].
    """

    def __init__(self, A, w, phi, *, G_w: float, G_A: float, c: float, duration: float = 160.0,
                 onset: float = 0.0, freq_profile=DEFAULT_FREQ_PROFILE, grid_dt: float = 0.005):
        self.A = np.asarray(A, dtype=float)
        self.w = np.asarray(w, dtype=float)
        self.phi = np.asarray(phi, dtype=float)
        self.G_w, self.G_A, self.c = float(G_w), float(G_A), float(c)
        self.onset, self.duration = float(onset), float(duration)
        self.freq = freq_profile if isinstance(freq_profile, FrequencyProfile) else FrequencyProfile(freq_profile)
        if not (duration > 0.0 and grid_dt > 0.0):
            raise ValueError("duration and grid_dt must be > 0")
        n = int(np.ceil(duration / grid_dt)) + 1
        self.h = duration / (n - 1)
        self._tg = np.linspace(0.0, duration, n)
        self._q, self._dq = self._integrate(n)

    # --- model -----------------------------------------------------------------------------
    def force(self, tau):
        """Wave force f_w [rad/s²] at time ``tau`` after onset [7.28] (phase-accumulated)."""
        tau = np.asarray(tau, dtype=float)
        theta = np.multiply.outer(self.G_w * self.freq.integral(tau), self.w) + self.phi
        return np.sin(theta) @ (self.G_A * self.A)

    def accel(self, q, dq, f):
        """q̈b from [7.29] given qb [rad], q̇b [rad/s] and force f [rad/s²]."""
        return f - DAMPING * dq - STIFFNESS * q - self.c * q**3

    def _integrate(self, n):
        h = self.h
        f_half = self.force(np.arange(2 * n - 1) * (0.5 * h))   # force on the half-step grid
        q = np.empty(n)
        dq = np.empty(n)
        x, v = 0.0, 0.0
        c, d, k = self.c, DAMPING, STIFFNESS
        q[0], dq[0] = x, v
        for i in range(n - 1):
            f0, f1, f2 = f_half[2 * i], f_half[2 * i + 1], f_half[2 * i + 2]
            k1x, k1v = v, f0 - d * v - k * x - c * x**3
            x2, v2 = x + 0.5 * h * k1x, v + 0.5 * h * k1v
            k2x, k2v = v2, f1 - d * v2 - k * x2 - c * x2**3
            x3, v3 = x + 0.5 * h * k2x, v + 0.5 * h * k2v
            k3x, k3v = v3, f1 - d * v3 - k * x3 - c * x3**3
            x4, v4 = x + h * k3x, v + h * k3v
            k4x, k4v = v4, f2 - d * v4 - k * x4 - c * x4**3
            x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            if not (abs(x) < 1e3):
                raise FloatingPointError("ship-roll integration diverged (check c and the wave gains)")
            q[i + 1], dq[i + 1] = x, v
        return q, dq

    # --- interface -------------------------------------------------------------------------
    def profile(self, t, left: bool = False):
        """(qb [rad], q̇b [rad/s], q̈b [rad/s²]) at scenario time ``t`` [s] (scalar or array).

        ``left=True`` gives the left limit: exactly at the onset the base is still at rest (q̈b
        jumps there from 0 to f_w(0); qb and q̇b are continuous).
        """
        t = np.asarray(t, dtype=float)
        tau = t - self.onset
        if np.any(tau > self.duration + 1e-9):
            raise ValueError(f"ship-roll profile requested at t = {float(np.max(t)):.6g} s beyond its "
                             f"precomputed end {self.onset + self.duration:.6g} s (raise 'duration')")
        on = tau > 0.0 if left else tau >= 0.0
        tc = np.clip(tau, 0.0, self.duration)
        h = self.h
        i = np.minimum((tc / h).astype(np.int64), len(self._tg) - 2)
        s = (tc - self._tg[i]) / h
        q0, q1, v0, v1 = self._q[i], self._q[i + 1], self._dq[i], self._dq[i + 1]
        s2, s3 = s * s, s * s * s
        h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
        qb = h00 * q0 + h * h10 * v0 + h01 * q1 + h * h11 * v1
        d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
        dqb = (d00 * q0 + d01 * q1) / h + d10 * v0 + d11 * v1
        ddqb = self.accel(qb, dqb, self.force(tc))
        qb, dqb, ddqb = qb * on, dqb * on, ddqb * on
        if qb.ndim == 0:
            return float(qb), float(dqb), float(ddqb)
        return qb, dqb, ddqb


def make_ship_roll(case: str = "A1", duration: float = 160.0, *, onset: float = 0.0, seed: int = 0,
                   freq_profile=DEFAULT_FREQ_PROFILE, grid_dt: float = 0.005) -> ShipRollMotion:
    """Ship-roll motion of a study case 'A1'…'C2' (ship model A/B/C, wave model 1/2), spec §4.

    Parameters
    ----------
    case : str
        Ship letter A (c = 0), B (c = 200), C (c = −30) followed by wave model 1 or 2.
    duration : float
        Precomputed length after onset [s].
    onset : float
        Scenario time of the start from rest [s].
    seed : int
        Seed of the Bretschneider phases.
    freq_profile : sequence of (t [s], m [-])
        Encounter-frequency multiplier breakpoints (time from onset).
    grid_dt : float
        RK4/interpolation grid step [s].
    """
    case = str(case).upper()
    if case not in CASES:
        raise ValueError(f"ship-roll case {case!r} is unknown; allowed: {', '.join(CASES)}")
    G_w, G_A = WAVE_MODELS[case[1]]
    A, w, phi = bretschneider_components(seed)
    return ShipRollMotion(A, w, phi, G_w=G_w, G_A=G_A, c=SHIP_MODELS[case[0]], duration=duration,
                          onset=onset, freq_profile=freq_profile, grid_dt=grid_dt)
