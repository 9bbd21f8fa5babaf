"""Base-oscillation estimator: FFT harmonic model, Kalman/H-infinity filter bank, estimator_node.

ROS-free core (OBM_SPEC §10): :class:`BaseEstimator` (streaming, ``push(y) -> EstimatorOutput``) and
:func:`make_estimator` (from a scenario's ``estimator:`` block). See docs/estimation.md.
"""
from .config import EstimatorConfig
from .estimator import (ARM_METHODS, METHODS, STATUSES, BaseEstimator, EstimatorOutput, make_estimator, scenario_rig,
                        warm_up_estimator)

__all__ = ["ARM_METHODS", "EstimatorConfig", "BaseEstimator", "EstimatorOutput", "STATUSES", "METHODS",
           "make_estimator", "scenario_rig", "warm_up_estimator"]
