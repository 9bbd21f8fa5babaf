"""Kinematics ∘ inverse kinematics is the identity over the §6 workspace."""
import numpy as np
import pytest

from obm_plant.kinematics import inverse_kinematics, link_positions, payload_position


def test_home_position(nominal):
    np.testing.assert_allclose(payload_position(nominal, [0, 0], 0.0), [0.10, 0.20], atol=1e-15)


def test_intermediate_target_is_about_5_deg(nominal):
    r1, r2 = np.rad2deg(inverse_kinematics(nominal, 0.0826, 0.1988, 0.0))
    assert r1 == pytest.approx(5.0, abs=0.3) and r2 == pytest.approx(5.0, abs=0.5)


def test_final_target_needs_atan2_branch(nominal):
    """At (0.06, 0.13) ψ < 0, so r2 > 90° (the printed atan would give the wrong branch)."""
    r1, r2 = inverse_kinematics(nominal, 0.06, 0.13, 0.0)
    assert r2 > np.pi / 2
    np.testing.assert_allclose(payload_position(nominal, [r1, r2], 0.0), [0.06, 0.13], atol=1e-13)


def test_ik_fk_identity_over_workspace(nominal):
    rng = np.random.default_rng(0)
    for _ in range(300):
        qb = rng.uniform(-np.deg2rad(20), np.deg2rad(20))
        q = np.array([rng.uniform(-np.pi / 2, np.pi / 2), rng.uniform(0.02, np.pi - 0.02)])
        x, y = payload_position(nominal, q, qb)
        np.testing.assert_allclose(inverse_kinematics(nominal, x, y, qb), q, atol=1e-9)
        np.testing.assert_allclose(payload_position(nominal, inverse_kinematics(nominal, x, y, qb), qb), [x, y],
                                   atol=1e-12)


def test_link_lengths(nominal):
    p0, p1, pe, p2, pp = link_positions(nominal, [0.7, -1.2], 0.3)
    assert np.linalg.norm(pe - p0) == pytest.approx(nominal.l1)
    assert np.linalg.norm(pp - pe) == pytest.approx(nominal.l2)
    assert np.linalg.norm(p0) == pytest.approx(np.hypot(nominal.Lx, nominal.Ly))


def test_unreachable(nominal):
    with pytest.raises(ValueError, match="outside the workspace"):
        inverse_kinematics(nominal, 0.5, 0.5, 0.0)
