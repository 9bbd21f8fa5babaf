"""Motor torque limits and saturation (OBM_SPEC Table 3.2): the one definition, used by the
controller step, the plant and the plant node's command gate."""
from __future__ import annotations

import numpy as np


def torque_limits(nominal, scale: float = 1.0) -> np.ndarray:
    """|τ1|, |τ2| limits [N m]: the motors' peak torques (``nominal.tau_max``) × the scenario's
    ``torque_limit_scale``."""
    return np.asarray(nominal.tau_max, dtype=float) * float(scale)


def saturate(tau, tau_max) -> tuple[float, float]:
    """Clip a two-joint torque to ±tau_max, on Python floats (a control-loop hot path).

    NaN stays NaN (callers reject non-finite commands before or after, and say so).
    """
    (u1, u2), (m1, m2) = tau, tau_max
    return min(max(float(u1), -m1), m1), min(max(float(u2), -m2), m2)
