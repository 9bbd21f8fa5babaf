"""Joint friction with stick–slip: the LuGre model (Canudas de Wit et al., 1995).

Bristle deflection z [rad] of joint velocity v [rad/s]:

    g(v)  = F_c + (F_s − F_c) exp(−(v/v_s)²)                  Stribeck curve [N m]
    ż     = v − σ0 |v| z / g(v)                                bristle dynamics
    F     = σ0 z + σ1 ż + σ2 v                                 friction torque [N m]

F_c Coulomb torque, F_s breakaway (static) torque ≥ F_c, v_s Stribeck velocity, σ0 bristle stiffness
[N m/rad], σ1 bristle damping [N m s/rad], σ2 viscous coefficient [N m s/rad] (in the lab profile
the viscous part D of Table 3.1 is already in [2.1]: σ2 is an extra, 0 by default). At v = 0 there
is no sign(v): the torque is the bristles' spring σ0 z (sticking), bounded by g(0) = F_s; in steady
sliding z → sign(v) g(v)/σ0 and F → g(v) sign(v) + σ2 v.

Integration (:func:`k_lugre_update`) is stable at any step: over a sub-step h the velocity is held
and z follows the exact solution of the (then linear) bristle equation,

    z⁺ = z_ss + (z − z_ss) exp(−σ0 |v| h / g(v)),   z_ss = sign(v) g(v)/σ0,

(z⁺ = z at v = 0), so |z⁺| ≤ max(|z|, g/σ0) whatever λ = σ0|v|/g; the torque over the sub-step uses
z⁺ (semi-implicit in the bristle spring) and ż ≈ (z⁺ − z)/h. The bristle spring on a joint of
inertia J then has the explicit-coupling limit ω h < 2 with ω = √(σ0/J), which the lab values keep
far inside (ω h ≈ 0.2 at h = 1 ms).
"""
from __future__ import annotations

import math

import numba as nb


@nb.njit(cache=True)
def k_stribeck(v, Fc, Fs, vs):
    """g(v) = F_c + (F_s − F_c) exp(−(v/v_s)²) [N m] (v_s ≤ 0: g = F_c)."""
    if vs <= 0.0:
        return Fc
    r = v / vs
    return Fc + (Fs - Fc) * math.exp(-r * r)


@nb.njit(cache=True)
def k_lugre_update(z, v, h, Fc, Fs, vs, s0, s1, s2):
    """One sub-step of length h [s] at held velocity v [rad/s]: (z⁺ [rad], F [N m]) (module docstring)."""
    g = k_stribeck(v, Fc, Fs, vs)
    if g <= 0.0 or s0 <= 0.0:
        return 0.0, s2 * v
    av = abs(v)
    if av > 0.0:
        zss = math.copysign(g / s0, v)
        zn = zss + (z - zss) * math.exp(-s0 * av * h / g)
    else:
        zn = z
    return zn, s0 * zn + s1 * (zn - z) / h + s2 * v


def steady_friction(v, Fc, Fs, vs, s2=0.0):
    """Steady-sliding friction torque g(v) sign(v) + σ2 v [N m] (0 at v = 0)."""
    if v == 0.0:
        return 0.0
    return math.copysign(float(k_stribeck(float(v), Fc, Fs, vs)), v) + s2 * v
