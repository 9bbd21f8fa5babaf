"""Position reference with an estimated base angle (issue 15): obm_control.references._reachable."""
import math

import numpy as np
import pytest

from obm_control.references import Reference, _reachable
from obm_plant.kinematics import inverse_kinematics, payload_position
from obm_plant.params import load_rig_params


def test_reachable_projects_onto_the_ray_and_is_identity_inside():
    p = load_rig_params()
    L, beta = math.hypot(p.Lx, p.Ly), math.atan2(p.Ly, p.Lx)
    for qb in (-0.05, 0.0, 0.03):
        bx, by = L * math.cos(qb + beta), L * math.sin(qb + beta)
        # a target 5 % beyond full reach along some direction
        for ang in (0.3, 1.2, 2.0):
            x, y = bx + 1.05 * (p.l1 + p.l2) * math.cos(ang), by + 1.05 * (p.l1 + p.l2) * math.sin(ang)
            with pytest.raises(ValueError):
                inverse_kinematics(p, x, y, qb)
            xr, yr = _reachable(p, x, y, qb)
            assert math.hypot(xr - bx, yr - by) == pytest.approx(p.l1 + p.l2, rel=1e-8)
            assert math.atan2(yr - by, xr - bx) == pytest.approx(ang)      # same ray
            r1, r2 = inverse_kinematics(p, xr, yr, qb)
            pos = payload_position(p, np.array([r1, r2]), qb)
            assert np.allclose(pos, [xr, yr], atol=1e-9)
        xi, yi = bx + 0.8 * p.l1, by + 0.5 * p.l2
        assert _reachable(p, xi, yi, qb) == pytest.approx((xi, yi), abs=1e-15)


def test_joint_reference_survives_a_base_estimate_at_the_straight_arm_start():
    """The position_global start target is the straight arm: with qb = 0 it is on the boundary, with an
    estimated qb of a few tenths of a degree it was out of reach (ValueError in the closed loop)."""
    p = load_rig_params()
    ref = Reference("position_global", p)
    r0, _, _ = ref.joint(0.0, 0.0, 0.0, 0.0, 0.0)
    (g1, g2), _, _ = ref.goal(0.0)
    clipped = 0
    for qb in (-0.01, 0.01):
        (r1, r2), _, _ = ref.joint(0.0, qb, 0.0, 0.0, 0.0)
        assert np.isfinite(r1) and r2 >= 0.0
        try:
            assert (r1, r2) == pytest.approx(inverse_kinematics(p, g1, g2, qb))     # reachable: unchanged
        except ValueError:
            clipped += 1
            assert r2 == pytest.approx(0.0, abs=1e-3)                              # straight arm
    assert clipped == 1
    assert r0[1] == pytest.approx(0.0, abs=1e-4)
