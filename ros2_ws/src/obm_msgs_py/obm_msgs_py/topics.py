"""Topic names, message types and payload layouts of the OBM graph: the ONE place that names them.

Every node, the recorder, the replay and analysis tools import names from here; nothing else in the
workspace spells a topic string.  ``TOPICS`` is a read-only mapping ``name -> TopicSpec``.

Layouts (all angles rad, rates rad/s, accelerations rad/s², torques N m; ``header.stamp`` is the
sample time t_k in the graph's time base, i.e. simulated time in lockstep mode):

``/obm/joint_states`` (sensor_msgs/msg/JointState) — plant → controller
    name = ['qb', 'q1', 'q2'], position = encoder angles (quantised), velocity = effort = [].
``/obm/gyro`` (sensor_msgs/msg/Imu) — plant → estimator
    angular_velocity.z = base rate-gyro reading (q̇b + noise); x = y = 0;
    angular_velocity_covariance = diag(0, 0, σ²) when σ is known, else all zero ("unknown");
    orientation_covariance[0] = linear_acceleration_covariance[0] = -1 ("not provided",
    the sensor_msgs/Imu convention).
``/obm/ground_truth`` (sensor_msgs/msg/JointState) — plant → recorder
    name = ['q1', 'q2', 'qb'], position = [q1, q2, qb], velocity = [q̇1, q̇2, q̇b],
    effort = [τ1, τ2, q̈b]: the torque actually applied over the step (after saturation/hold; NaN
    when unknown) for the two links, and the base ACCELERATION in the qb slot (documented abuse of
    the effort field: the base is motion-driven, it has no effort).
``/obm/joint_command`` (sensor_msgs/msg/JointState) — controller → plant
    name = ['q1', 'q2'], effort = [τ1, τ2], position = velocity = []; ``header.stamp`` is the stamp
    of the /obm/joint_states sample this command answers (lockstep matching key).
``/obm/base_estimate`` (sensor_msgs/msg/JointState) — estimator → controller
    name = ['qb'], position = [q̂b], velocity = [q̂̇b], effort = []; stamp = sample answered.
``/obm/reference`` (sensor_msgs/msg/JointState) — controller → recorder
    name = ['r1', 'r2', *goal names], position = [r1, r2, *goal values] (joint references, then the
    problem's global goals under names the publisher chooses — controller_node uses 'g1', 'g2';
    make_reference(goals=...) keeps their order); velocity = [ṙ1, ṙ2, NaN...] and
    effort = [r̈1, r̈2, NaN...] when the filtered reference's derivatives are available, else [].
``/obm/controller_state`` (sensor_msgs/msg/JointState) — controller → recorder
    name = ['q1', 'q2', 'qb'], position = [NaN, NaN, qb used], velocity = [NaN, NaN, q̇b used],
    effort = [τ1, τ2, NaN] with τ the law's UNSATURATED output; the qb slot carries the base
    angle/rate the controller actually used (encoder+difference or estimator).  NaN marks
    "not part of this message" (JointState wants equal-length arrays).
``/diagnostics`` (diagnostic_msgs/msg/DiagnosticArray) — every node
    one DiagnosticStatus per reporting component; values are key/value strings.
``/clock`` (rosgraph_msgs/msg/Clock) — plant, lockstep mode only.
"""
from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module
from types import MappingProxyType
from typing import Mapping

__all__ = [
    "JOINT_STATES", "GYRO", "GROUND_TRUTH", "JOINT_COMMAND", "BASE_ESTIMATE", "REFERENCE",
    "CONTROLLER_STATE", "DIAGNOSTICS", "CLOCK", "TopicSpec", "TOPICS", "RECORDED_TOPICS",
    "JOINT_STATE_NAMES", "GROUND_TRUTH_NAMES", "COMMAND_NAMES", "BASE_ESTIMATE_NAMES",
    "REFERENCE_JOINT_NAMES", "CONTROLLER_STATE_NAMES", "topic", "message_class", "normalize_type",
]

# topic names
JOINT_STATES = "/obm/joint_states"
GYRO = "/obm/gyro"
GROUND_TRUTH = "/obm/ground_truth"
JOINT_COMMAND = "/obm/joint_command"
BASE_ESTIMATE = "/obm/base_estimate"
REFERENCE = "/obm/reference"
CONTROLLER_STATE = "/obm/controller_state"
DIAGNOSTICS = "/diagnostics"
CLOCK = "/clock"

# fixed JointState name layouts (tuples: immutable)
JOINT_STATE_NAMES: tuple[str, ...] = ("qb", "q1", "q2")
GROUND_TRUTH_NAMES: tuple[str, ...] = ("q1", "q2", "qb")
COMMAND_NAMES: tuple[str, ...] = ("q1", "q2")
BASE_ESTIMATE_NAMES: tuple[str, ...] = ("qb",)
REFERENCE_JOINT_NAMES: tuple[str, ...] = ("r1", "r2")
CONTROLLER_STATE_NAMES: tuple[str, ...] = ("q1", "q2", "qb")


def normalize_type(type_str: str) -> str:
    """'pkg/Type' or 'pkg/msg/Type' -> 'pkg/msg/Type' (the form rosbag2 stores)."""
    parts = type_str.strip().split("/")
    if len(parts) == 2 and all(parts):
        return f"{parts[0]}/msg/{parts[1]}"
    if len(parts) == 3 and all(parts):
        return type_str.strip()
    raise ValueError(f"not a ROS message type name: {type_str!r} (expected pkg/msg/Type)")


def message_class(type_str: str) -> type:
    """Import and return the Python message class of 'pkg/msg/Type'."""
    pkg, ns, name = normalize_type(type_str).split("/")
    try:
        module = import_module(f"{pkg}.{ns}")
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise LookupError(f"message type {type_str!r} is not importable: {exc}") from exc


@dataclass(frozen=True)
class TopicSpec:
    """One topic of the graph.

    ``qos`` names the QoS class used by :mod:`obm_msgs_py.qos` ('sample', 'diagnostics', 'clock').
    """

    name: str
    type: str            # 'pkg/msg/Type'
    qos: str
    publisher: str       # node that publishes it ('every node' for /diagnostics)
    description: str

    @property
    def msg_class(self) -> type:
        return message_class(self.type)


_SPECS = (
    TopicSpec(JOINT_STATES, "sensor_msgs/msg/JointState", "sample", "plant_node",
              "encoder angles: name=[qb,q1,q2], position=[qb,q1,q2]"),
    TopicSpec(GYRO, "sensor_msgs/msg/Imu", "sample", "plant_node",
              "base rate gyro: angular_velocity.z"),
    TopicSpec(GROUND_TRUTH, "sensor_msgs/msg/JointState", "sample", "plant_node",
              "true state: name=[q1,q2,qb], position, velocity, effort=[tau1,tau2,ddqb]"),
    TopicSpec(JOINT_COMMAND, "sensor_msgs/msg/JointState", "sample", "controller_node",
              "torque command: name=[q1,q2], effort=[tau1,tau2], stamp = sample answered"),
    TopicSpec(BASE_ESTIMATE, "sensor_msgs/msg/JointState", "sample", "estimator_node",
              "base estimate: name=[qb], position=[qb_hat], velocity=[dqb_hat]"),
    TopicSpec(REFERENCE, "sensor_msgs/msg/JointState", "sample", "controller_node",
              "references: name=[r1,r2,goals...], position, velocity=dr, effort=ddr"),
    TopicSpec(CONTROLLER_STATE, "sensor_msgs/msg/JointState", "sample", "controller_node",
              "controller internals: name=[q1,q2,qb], position/velocity=[nan,nan,qb/dqb used], "
              "effort=[tau1_raw,tau2_raw,nan]"),
    TopicSpec(DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", "diagnostics", "every node",
              "health, deadline misses, saturation, selected filters, active controller"),
    TopicSpec(CLOCK, "rosgraph_msgs/msg/Clock", "clock", "plant_node",
              "simulated time (lockstep mode)"),
)

TOPICS: Mapping[str, TopicSpec] = MappingProxyType({s.name: s for s in _SPECS})
"""Read-only table of every topic of the graph, in graph order."""

RECORDED_TOPICS: tuple[str, ...] = tuple(s.name for s in _SPECS)
"""What the recorder subscribes to by default (all of the above)."""


def topic(name: str) -> TopicSpec:
    """Look a topic up by name; KeyError with the known names if it is not one of ours."""
    try:
        return TOPICS[name]
    except KeyError:
        raise KeyError(f"unknown OBM topic {name!r}; known: {', '.join(TOPICS)}") from None
