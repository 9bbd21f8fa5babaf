"""``method: gravity_aided``: base angle from the gyro fused with the manipulator's own dynamics.

Gravity acts on the links through G(q, qb) [2.5]: the torque the controller applies and the motion
the encoders record carry the absolute link angles qb + q1, qb + q1 + q2. An EKF on [2.1]–[2.6] with
the base angle, rate, acceleration and the payload mass as states (:mod:`.kernel`) reads them.
See docs/estimation.md (section "Gravity-aided estimation").
"""
from .config import PAYLOAD_MODES, GravityAidedConfig
from .estimator import GRAVITY_STATUSES, GravityAidedEstimator, GravityAidedOutput

__all__ = ["GravityAidedConfig", "GravityAidedEstimator", "GravityAidedOutput", "GRAVITY_STATUSES",
           "PAYLOAD_MODES"]
