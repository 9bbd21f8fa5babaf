"""Link-2 transmission compliance: a two-mass joint.

The motor (rotor inertia J_m [kg m²], angle θ_m) drives link 2 (angle q2) through a shaft/coupling of
stiffness k [N m/rad] and damping c [N m s/rad]:

    τ_s = k (θ_m − q2) + c (θ̇_m − q̇2)        torque into link 2 (replaces τ2 in [2.1])
    J_m θ̈_m = τ_motor − F_fric − τ_s          motor side (the joint friction acts on the motor)

The encoder is on the motor shaft (direct-drive DC servo) or on the link (``encoder: motor | link``).
Two free masses J_m, J_l coupled by k oscillate at

    ω_n = √(k (J_m + J_l) / (J_m J_l))        [rad/s]   (:func:`two_mass_frequency`)

In the arm, J_l is link 2's inertia about its joint seen through M(q) (the test checks the full
coupled arm against the generalised eigenvalue problem).
"""
from __future__ import annotations

import math

import numba as nb


@nb.njit(cache=True)
def k_shaft_torque(k, c, theta_m, omega_m, q2, dq2):
    """τ_s = k (θ_m − q2) + c (θ̇_m − q̇2) [N m]."""
    return k * (theta_m - q2) + c * (omega_m - dq2)


def two_mass_frequency(k: float, Jm: float, Jl: float) -> float:
    """ω_n = √(k (J_m + J_l)/(J_m J_l)) [rad/s] of two free inertias coupled by the stiffness k."""
    return math.sqrt(k * (Jm + Jl) / (Jm * Jl))
