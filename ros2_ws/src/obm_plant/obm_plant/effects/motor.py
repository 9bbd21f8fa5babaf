"""The DC-servo motor and its amplifier (Table 3.2: peak 262.5 / 26.9 mN m, continuous 113 / 17 mN m).

Current loop (torque = k_t i, so currents are written as torques):

    T_m τ̇_m = κ τ_c − τ_m,   T_m = 1/(2π f_bw)                 first-order lag, bandwidth f_bw [Hz]

τ_c the commanded torque [N m] (after the controller's saturation at the peak torque), κ the ratio
of the true to the nominal torque constant (torque-constant error, 1 = exact). Over a sub-step h with
τ_c held, the exact solution τ_m⁺ = κτ_c + (τ_m − κτ_c) e^{−h/T_m} is used, and the torque applied to
the joint is its mean over the sub-step, κτ_c + (τ_m − κτ_c)(T_m/h)(1 − e^{−h/T_m}).

I²t foldback (the amplifier protecting the motor's winding): an accumulator

    Θ̇ = τ² − τ_cont²,   Θ ≥ 0,

and when Θ reaches Θ_max = (τ_peak² − τ_cont²) t_peak (the peak torque is allowed for t_peak
seconds from cold) the amplifier limits |κτ_c| to τ_cont until Θ falls below Θ_max again. For a
constant overload τ > τ_cont from cold, foldback comes after

    t_fold = t_peak (τ_peak² − τ_cont²) / (τ² − τ_cont²).
"""
from __future__ import annotations

import math

import numba as nb


@nb.njit(cache=True)
def k_current_loop(tau_m, target, h, T):
    """(τ_m at the end of the sub-step, mean torque over it) [N m] of the lag T [s] (T ≤ 0: no lag)."""
    if T <= 0.0:
        return target, target
    a = math.exp(-h / T)
    d = tau_m - target
    return target + d * a, target + d * (1.0 - a) * T / h


@nb.njit(cache=True)
def k_i2t_update(acc, tau, h, tau_cont, tau_peak, t_peak):
    """(Θ⁺ [N² m² s], folded back) after a sub-step h [s] at torque τ [N m] (module docstring)."""
    acc = acc + (tau * tau - tau_cont * tau_cont) * h
    if acc < 0.0:
        acc = 0.0
    return acc, acc >= (tau_peak * tau_peak - tau_cont * tau_cont) * t_peak


def lag_time_constant(bandwidth_hz: float) -> float:
    """T_m = 1/(2π f_bw) [s] of a current loop of bandwidth f_bw [Hz] (0: no lag)."""
    return 0.0 if bandwidth_hz <= 0.0 else 1.0 / (2.0 * math.pi * bandwidth_hz)
