"""Sensitivity functions of the H∞ loops (spec §7.6, figures 4.18–4.21).

For the virtual plant P [4.62] and the error-feedback controller K (ū = K e):

    S = (1 + P K)⁻¹,   SP = S P,   Ta = K S (= K (1 + P K)⁻¹),   T = P Ta = 1 − S

With the nominal compensation [4.32] the joints are decoupled and identical, so the
per-joint functions of diag(P, P)·diag(K, K) coincide; :func:`peak_gains_per_joint`
still evaluates each joint of the MIMO loop.
"""
from __future__ import annotations

import control
import numpy as np

from . import plants
from .synthesis import hinf_norm

NAMES = ("S", "SP", "Ta", "T")


def loop_functions(K: control.StateSpace, P: control.StateSpace | None = None) -> dict:
    """State-space S, SP, Ta, T for plant P (default [4.62], F = [66, 24]) and controller K."""
    P = plants.virtual_plant() if P is None else P
    L = P * K
    S = control.feedback(control.ss([], [], [], [[1.0]]), L)
    return {"S": S, "SP": S * P, "Ta": K * S, "T": P * K * S}


def frequency_responses(K: control.StateSpace, w, P: control.StateSpace | None = None) -> dict:
    """Complex S, SP, Ta, T at s = jω, computed pointwise from P(jω), K(jω)."""
    P = plants.virtual_plant() if P is None else P
    s = 1j * np.asarray(w, float)
    Pj = np.asarray(P(s)).reshape(-1)
    Kj = np.asarray(K(s)).reshape(-1)
    S = 1.0 / (1.0 + Pj * Kj)
    return {"S": S, "SP": S * Pj, "Ta": Kj * S, "T": Pj * Kj * S}


def peak_gains(K: control.StateSpace, P: control.StateSpace | None = None) -> dict:
    """Peak gain (H∞ norm, exact by ab13dd) and its frequency of S, SP, Ta, T."""
    out = {}
    for k, sys in loop_functions(K, P).items():
        g, f = hinf_norm(sys)
        out[k] = {"peak": g, "w_peak": f}
    return out


def peak_gains_per_joint(K: control.StateSpace, P: control.StateSpace | None = None) -> dict:
    """{'joint1': {...}, 'joint2': {...}} from the MIMO loop diag(P, P)·diag(K, K) [4.89]."""
    P = plants.virtual_plant() if P is None else P
    P2, K2 = control.append(P, P), control.append(K, K)
    I2 = control.ss([], [], [], np.eye(2))
    S = control.feedback(I2, P2 * K2)
    funcs = {"S": S, "SP": S * P2, "Ta": K2 * S, "T": P2 * K2 * S}
    res = {}
    for j in range(2):
        res[f"joint{j + 1}"] = {}
        for k, sys in funcs.items():
            g, f = hinf_norm(control.ss(sys.A, sys.B[:, [j]], sys.C[[j], :], sys.D[[j]][:, [j]]))
            res[f"joint{j + 1}"][k] = {"peak": g, "w_peak": f}
    return res
