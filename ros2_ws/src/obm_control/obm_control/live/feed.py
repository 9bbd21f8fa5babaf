"""From the rig's messages to the live channels: the raw bytes as they are, and the derived channels
(:mod:`.derived`) once a sample's ground truth and reference have both arrived. ROS-free apart from
deserialising; the live node (:mod:`.server`) and the bag replay (:mod:`.replay`) both feed it."""
from __future__ import annotations

from collections import OrderedDict

from obm_msgs_py import convert, topics
from obm_plant.actuators import torque_limits
from obm_plant.params import load_rig_params, with_payload

from . import channels as ch
from . import derived
from .cdr import joint_state

PENDING = 256          # samples kept while waiting for the other half (ground truth / reference)


class Feed:
    """Turn (topic, CDR bytes) into channel messages on ``out`` (:class:`.channels.Channels`).

    ``scenario``: the run's scenario (its problem, payload and torque-limit scale); ``nominal``: the
    rig parameters (default config/rig.yaml).
    """

    def __init__(self, out, scenario, nominal=None) -> None:
        from rclpy.serialization import deserialize_message
        self.out = out
        self.scenario = scenario
        nominal = nominal or load_rig_params()
        self.params = with_payload(nominal, scenario.payload_width_mm)
        self.tau_max = torque_limits(nominal, scenario.torque_limit_scale)
        self.problem = scenario.problem
        self._deserialize = deserialize_message
        self._classes = {t: topics.TOPICS[t].msg_class for t in ch.RAW_TOPICS}
        self._truth: OrderedDict = OrderedDict()
        self._ref: OrderedDict = OrderedDict()
        self._estimate: OrderedDict = OrderedDict()
        self.statuses: dict[str, dict] = {}
        self.counts: dict[str, int] = {}
        self.last_ns: dict[str, int] = {}        # the newest stamp seen per topic (a recording's stop drains to it)

    def reset(self) -> None:
        """Forget the half-joined samples (a replay seek)."""
        self._truth.clear()
        self._ref.clear()
        self._estimate.clear()

    def __call__(self, topic: str, data: bytes, t_ns: int | None = None) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        if t_ns is not None:
            self.last_ns[topic] = max(t_ns, self.last_ns.get(topic, t_ns))
        self.out.raw(topic, data, t_ns)
        if topic not in (topics.GROUND_TRUTH, topics.REFERENCE, topics.BASE_ESTIMATE, topics.DIAGNOSTICS):
            return
        if topic == topics.DIAGNOSTICS:
            msg = self._deserialize(bytes(data), self._classes[topic])
            t, statuses = convert.parse_diagnostics(msg)
            for st in statuses:
                self.statuses[st.name] = st.as_dict
            self.out.derived(ch.HEALTH, {"t": t * 1e-9, **derived.health(self.statuses)}, t)
            return
        msg = joint_state(data)                  # the three JointState topics, read from their CDR bytes
        if topic == topics.GROUND_TRUTH:
            s = convert.parse_ground_truth(msg)
            self._keep(self._truth, s)
            self.out.derived(ch.TORQUE, {"t": s.t_ns * 1e-9, **derived.torque_fractions(s.tau, self.tau_max)}, s.t_ns)
        elif topic == topics.REFERENCE:
            s = convert.parse_reference(msg)
            self._keep(self._ref, s)
        else:
            s = convert.parse_base_estimate(msg)
            self._keep(self._estimate, s)
        self._join(s.t_ns)

    @staticmethod
    def _keep(store: OrderedDict, sample) -> None:
        store[sample.t_ns] = sample
        while len(store) > PENDING:
            store.popitem(last=False)

    def _join(self, t_ns: int) -> None:
        gt, ref = self._truth.get(t_ns), self._ref.get(t_ns)
        if gt is None or ref is None:
            return
        est = self._estimate.get(t_ns) or (next(reversed(self._estimate.values())) if self._estimate else None)
        t = t_ns * 1e-9
        self.out.derived(ch.ARM, {"t": t, **derived.arm_points(self.params, gt.q, gt.qb, est.qb if est else None)}, t_ns)
        goal = (ref.goals.get("g1", float("nan")), ref.goals.get("g2", float("nan")))
        self.out.derived(ch.ERRORS, {"t": t, "stamp_ns": t_ns,
                                     **derived.link_errors(self.problem, self.params, gt.q, gt.qb, goal)}, t_ns)
        del self._truth[t_ns], self._ref[t_ns]
