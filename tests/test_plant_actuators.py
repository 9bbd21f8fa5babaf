"""obm_plant.actuators: torque limits (Table 3.2 × torque_limit_scale) and the one saturation."""
import math

import numpy as np
from hypothesis import given, strategies as st

from obm_plant.actuators import saturate, torque_limits
from obm_plant.params import load_rig_params

LIMITS = (0.2625, 0.0269)
F = st.floats(-10.0, 10.0, allow_nan=False)


@given(F, F)
def test_saturate_is_a_clip(u1, u2):
    got = saturate((u1, u2), LIMITS)
    assert got == tuple(np.clip([u1, u2], -np.array(LIMITS), np.array(LIMITS)).tolist())
    assert abs(got[0]) <= LIMITS[0] and abs(got[1]) <= LIMITS[1]
    if abs(u1) <= LIMITS[0] and abs(u2) <= LIMITS[1]:
        assert got == (u1, u2)                      # inside the limits: untouched


def test_nan_stays_nan_and_limits_scale():
    t1, t2 = saturate((math.nan, 1.0), LIMITS)
    assert math.isnan(t1) and t2 == LIMITS[1]
    nominal = load_rig_params()
    np.testing.assert_array_equal(torque_limits(nominal, 0.5), 0.5 * np.array(nominal.tau_max))
    assert tuple(torque_limits(nominal).tolist()) == tuple(nominal.tau_max) == LIMITS
