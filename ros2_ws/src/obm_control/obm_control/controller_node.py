"""controller_node: references + control law + saturation (the headless runner's ControllerStep).

Subscribes to the encoder samples (and, with ``base_source: estimator``, the base estimate of the same
sample), publishes the torque command stamped with the sample it answers, the references and the
controller's internal view (base angle/rate used, unsaturated torque). In realtime the last two go
out in a task after the events the executor already holds, so that they do not delay the plant's
receipt of the command in one process (:meth:`ControllerNode._publish_outputs`).

Runtime swap: ``controller.type`` (pid | hinf | smc), ``controller.design`` (design name such as K22, or a
design file path; for smc an SMC law name or parameter-set file), ``controller.boundary_layer`` (smc φ)
and ``base_source`` (encoder | estimator) can be set while running through the
standard parameter services. From the start they hold the running values (the scenario's law, or
the one the node was started with), so a parameter get shows the law that runs. A request is
validated and the new law built in the parameter callback; an invalid one is rejected with the
reason and the running law continues. An accepted law takes over
at the next sample, reset bumplessly from the operating point; the torque step at the switch is
reported in /diagnostics.
"""
from __future__ import annotations

import sys
import threading
import time
from collections import deque

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from obm_msgs_py import convert, topics, wire
from obm_msgs_py.command_auth import CommandSigner, key_from_env
from obm_msgs_py.nodeutil import Param, add_inputs_matched_service, declare, log_final, run_node, steady_clock
from obm_msgs_py.qos import publisher_qos, subscription_qos
from obm_plant.actuators import torque_limits
from obm_plant.params import load_rig_params
from obm_plant.scenario import BASE_SOURCES, load_scenario
from obm_plant.stage_trace import CONTROLLER_STAGES, StageTrace

from .controller import ControllerStep
from .laws import LawError, law_from_parameters, law_parameters
from .warmup import warm_up_law

CONTROLLER_TYPES = ("pid", "hinf", "smc")
WARM_UP_FAMILIES = (("hinf", "K22"), ("hinf", "K1b1"), ("smc", "SMC-I"), ("smc", "SMC-RSSI"))
MAX_GAP_FILL = 50          # periods: longer realtime gaps restart the law instead of being filled

PARAMS = (
    Param("scenario", "", "scenario YAML path or name under config/scenarios/ ('' = default)"),
    Param("lockstep", True, "sample times are k*Ts of the plant's simulated clock (exact replay of headless)"),
    Param("controller.type", "", "control law family ('' = the scenario's; holds the running one from the start)",
          choices=("",) + CONTROLLER_TYPES),
    Param("controller.design", "", "H-infinity design name (K11..K23) or design file path; smc: SMC-RSSI, "
          "SMC-RSSI-robust, SMC-RSSI-example, SMC-I or a parameter-set file"),
    Param("controller.boundary_layer", 0.0, "smc boundary layer phi, sgn(s) -> sat(s/phi) (0 = off / the scenario's; "
          "holds the running one from the start)", lo=0.0, hi=1e6),
    Param("base_source", "", "base angle source ('' = the scenario's; holds the running one from the start)",
          choices=("",) + BASE_SOURCES),
    Param("diagnostics_period", 1.0, "diagnostics period [s of sample time]", lo=0.01, hi=3600.0),
    Param("require_subscribers", ["/obm/joint_command:1"],
          "publish nothing until the graph shows these 'topic:count' subscribers (a restarted "
          "controller waits for the plant and the recorder)"),
    Param("require_matched", [""],
          "publish nothing until this node's own publishers have matched these 'topic:count' "
          "subscriptions (the writer has paired with them, so reliable delivery covers every message "
          "from the first; the graph count can be ahead of the pairing, and a message published in "
          "between never reaches that subscriber)"),
)


def _topic_counts(items) -> list[tuple[str, int]]:
    """['topic:count', ...] -> [(topic, count), ...] ('' entries ignored)."""
    return [(name, int(count)) for name, _, count in (item.rpartition(":") for item in items if item)]


class ControllerNode(Node):
    def __init__(self, *, context=None, parameter_overrides=None, node_name: str = "controller_node",
                 command_key: str | None = None):
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides or [])
        key = command_key or key_from_env()          # the plant's binding (obm_msgs_py.command_auth)
        self.signer = CommandSigner(key) if key else None
        self.cfg = declare(self, PARAMS)
        self.scenario = load_scenario(self.cfg["scenario"] or None)
        self.nominal = load_rig_params()
        sc_type, sc_design = law_parameters(self.scenario.controller["name"])
        ctype = self.cfg["controller.type"] or sc_type
        # another family than the scenario's without a design: that family's default ('' for pid and
        # hinf, which then asks for one; SMC-RSSI for smc), not the scenario's design
        design = self.cfg["controller.design"] or (sc_design if ctype == sc_type else "")
        if ctype == "smc" and not design:
            design = "SMC-RSSI"
        self.base_source = self.cfg["base_source"] or self.scenario.base_source
        phi = self.cfg["controller.boundary_layer"] or float(self.scenario.controller.get("boundary_layer", 0.0))
        law = law_from_parameters(ctype, design, self.scenario, self.nominal, phi)
        self._warm_up(ctype, design, phi)
        if not self.cfg["lockstep"]:
            self._warm_up_families()
        self.active = {"controller.type": ctype, "controller.design": design, "controller.boundary_layer": phi}
        self._show_running()
        tau_max = torque_limits(self.nominal, self.scenario.torque_limit_scale)
        self.step = ControllerStep(self.scenario, self.nominal, tau_max, law=law)
        self.Ts_ns = convert.s_to_ns(self.scenario.Ts)
        self.trace = StageTrace(node_name, CONTROLLER_STAGES, self.scenario.n_steps)   # OBM_STAGE_TRACE
        self.pending_law = None
        self.switches = 0
        self.rejected_requests = 0
        self.last_switch_torque_step = None
        self._switch_sample = False
        self.samples = 0
        self.bad_inputs = 0
        self.errors = 0
        self.unmatched_samples = 0      # samples left unanswered until require_subscribers matched
        self._required = _topic_counts(self.cfg["require_subscribers"])
        self._required_matched = _topic_counts(self.cfg["require_matched"])
        self._matched = not (self._required or self._required_matched)
        self.gap_samples_filled = 0     # realtime: skipped sample instants the law was stepped through
        self.gap_resets = 0             # realtime: gaps too long to fill (law and differences restarted)
        self._last = None               # realtime: (k, t, encoders, base) of the last sample answered
        self._next_diag = 0.0
        self._joint = None          # encoder sample waiting for its base estimate
        self._estimates: dict[int, tuple] = {}
        self._outputs: deque = deque()      # (k, t_ns, r, obs, goal, tau_raw) not yet published
        self._outputs_lock = threading.Lock()
        self.pub_cmd = self._pub(topics.JOINT_COMMAND)
        self.pub_ref = self._pub(topics.REFERENCE)
        self.pub_state = self._pub(topics.CONTROLLER_STATE)
        self.pub_diag = self._pub(topics.DIAGNOSTICS)
        own = {topics.JOINT_COMMAND: self.pub_cmd, topics.REFERENCE: self.pub_ref,
               topics.CONTROLLER_STATE: self.pub_state, topics.DIAGNOSTICS: self.pub_diag}
        unknown = [name for name, _ in self._required_matched if name not in own]
        if unknown:
            raise ValueError(f"require_matched: {', '.join(unknown)} is not published by this node; "
                             f"allowed: {', '.join(own)}")
        self._own_publishers = own
        # lockstep: a sample that arrives before this node's writers have paired waits for the pairing
        # (the plant waits for its command); a steady timer, created before the node joins an executor
        # (docs/rig.md), answers it once matched, then cancels itself. Realtime drops it (watchdog).
        self._deferred = None
        self._match_timer = None
        if self.cfg["lockstep"] and not self._matched:
            self._match_timer = self.create_timer(0.002, self._answer_deferred, clock=steady_clock())
        # raw: the samples' CDR bytes are read by obm_msgs_py.wire (no rclpy message object per sample)
        inputs = [self.create_subscription(topics.TOPICS[topics.JOINT_STATES].msg_class, topics.JOINT_STATES,
                                           self._on_joint, subscription_qos(topics.JOINT_STATES), raw=True),
                  self.create_subscription(topics.TOPICS[topics.BASE_ESTIMATE].msg_class, topics.BASE_ESTIMATE,
                                           self._on_estimate, subscription_qos(topics.BASE_ESTIMATE), raw=True)]
        add_inputs_matched_service(self, inputs)        # the graph's start handshake asks it
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f"law {self.step.law.name} (controller.type {ctype}, design {design or '-'}), base source "
            f"{self.base_source}, {'lockstep' if self.cfg['lockstep'] else 'realtime'} at "
            f"{1.0 / self.scenario.Ts:g} Hz, scenario {self.scenario.name}")

    def _show_running(self) -> None:
        """Set the parameters whose default means 'from the scenario' to the values running, so
        ``param get`` shows the running law from the start (before the swap callback exists)."""
        running = {**self.active, "base_source": self.base_source}
        results = self.set_parameters([Parameter(name, value=value) for name, value in running.items()])
        failed = [f"{name}: {r.reason}" for name, r in zip(running, results) if not r.successful]
        if failed:
            raise ValueError(f"cannot show the running values: {'; '.join(failed)}")

    def _warm_up(self, ctype, design, phi=None) -> None:
        """Run one step of a throwaway copy of the law, so compiled kernels load before the first
        sample (a lockstep command must not miss its deadline on a JIT cache load)."""
        warm_up_law(law_from_parameters(ctype, design, self.scenario, self.nominal, phi), self.scenario, self.nominal)

    def _warm_up_families(self) -> None:
        """Realtime: load every law family's compiled kernel now, not in the parameter callback of the
        first swap to it (the executor thread would stall for the load: ~0.4 s for the first H-inf
        step in a fresh process). Families that cannot run at the scenario's Ts are skipped."""
        for ctype, design in WARM_UP_FAMILIES:
            try:
                self._warm_up(ctype, design, 0.0)
            except (LawError, ValueError, OSError, KeyError):
                pass

    def _pub(self, name):
        return self.create_publisher(topics.TOPICS[name].msg_class, name, publisher_qos(name))

    # ------------------------------------------------------------------ runtime swap
    def _on_set_parameters(self, params) -> SetParametersResult:
        request = dict(self.active)
        base_source = self.base_source
        for p in params:
            if p.name in ("controller.type", "controller.design", "controller.boundary_layer"):
                request[p.name] = p.value
            elif p.name == "base_source":
                if p.value not in BASE_SOURCES:
                    return self._reject(f"base_source {p.value!r} is unknown; allowed: {', '.join(BASE_SOURCES)}")
                base_source = p.value
            elif p.name in ("scenario", "lockstep"):
                return self._reject(f"{p.name} cannot change while running")
        law = None
        if request != self.active:
            if request["controller.type"] not in CONTROLLER_TYPES:
                return self._reject(f"controller.type {request['controller.type']!r} is unknown; "
                                    f"allowed: {', '.join(CONTROLLER_TYPES)}")
            try:
                law = law_from_parameters(request["controller.type"], request["controller.design"],
                                          self.scenario, self.nominal, request["controller.boundary_layer"])
            except (LawError, ValueError, OSError, KeyError) as exc:
                return self._reject(str(exc))
        if law is not None:
            self.pending_law = law
            self.active = request
            self.get_logger().info(f"accepted {law.name} ({', '.join(f'{k} {v}' for k, v in request.items())}): "
                                   "takes over at the next sample")
        if base_source != self.base_source:
            self.get_logger().info(f"base source {self.base_source} -> {base_source}")
        self.base_source = base_source
        return SetParametersResult(successful=True)

    def _reject(self, reason: str) -> SetParametersResult:
        self.rejected_requests += 1
        self.get_logger().warning(f"rejected parameter request: {reason}")
        return SetParametersResult(successful=False, reason=reason)

    # ------------------------------------------------------------------ samples
    def _on_joint(self, msg) -> None:
        t_recv = time.monotonic_ns() if self.trace.on else 0
        try:
            js = wire.parse_joint_states(msg)
        except ValueError:
            self.bad_inputs += 1
            return
        if t_recv:
            k = js.t_ns // self.Ts_ns
            self.trace.mark(k, 0, t_recv)           # joint_received
            self.trace.mark(k, 1)                   # parsed
        self._joint = js
        self._try_compute()

    def _on_estimate(self, msg) -> None:
        try:
            est = wire.parse_base_estimate(msg)
        except ValueError:
            self.bad_inputs += 1
            return
        self._estimates[est.t_ns] = (est.qb, est.dqb)
        if len(self._estimates) > 64:                        # bounded: drop the oldest
            self._estimates.pop(next(iter(self._estimates)))
        self._try_compute()

    def _try_compute(self) -> None:
        js = self._joint
        if js is None:
            return
        base = None
        if self.base_source == "estimator":
            base = self._estimates.pop(js.t_ns, None)
            if base is None:
                return                                       # wait for the estimate of this sample
        self._joint = None
        self._compute(js, base)

    def _outputs_matched(self) -> bool:
        """True once every required subscriber of this node's outputs is seen in the graph
        (require_subscribers) and matched by this node's own writer (require_matched); checked
        until then. Only the writer's match guarantees delivery: a sample published before the
        writer has paired with a volatile reader is never sent to it (the recorder's reader is
        transient-local, obm_msgs_py.qos, so it also gets what it paired too late for)."""
        if not self._matched:
            self._matched = all(self.count_subscribers(name) >= n for name, n in self._required) and all(
                self._own_publishers[name].get_subscription_count() >= n for name, n in self._required_matched)
        return self._matched

    def _answer_deferred(self) -> None:
        if not self._outputs_matched():
            return
        self._match_timer.cancel()
        deferred, self._deferred = self._deferred, None
        if deferred is not None:
            self._compute(*deferred)

    def _compute(self, js, base) -> None:
        if not self._outputs_matched():
            if self._match_timer is not None:
                self._deferred = (js, base)         # lockstep: answered once paired (_answer_deferred)
            else:
                self.unmatched_samples += 1         # realtime: the plant's watchdog covers these periods
            return
        k = round(js.t_ns / self.Ts_ns)
        t = k * self.scenario.Ts if self.cfg["lockstep"] else js.t_ns * 1e-9
        tau_before = self.step.tau_prev.copy()
        if self.pending_law is not None:
            self.step.switch(self.pending_law)
            self.pending_law = None
            self.switches += 1
            self._switch_sample = True
        enc = (js.qb, js.q1, js.q2)
        try:
            if not self.cfg["lockstep"]:
                self._bridge_gap(k, t, enc, base)
            out = self.step(t, enc, base)
        except (FloatingPointError, ValueError) as exc:
            self.errors += 1
            self.get_logger().error(f"control step failed at t = {t:.3f} s: {exc}")
            return
        trace = self.trace
        if trace.on:
            trace.mark(k, 2)                        # law_done
        if self._switch_sample:
            self.last_switch_torque_step = np.abs(out.tau - tau_before).tolist()
            self._switch_sample = False
            self.get_logger().info(f"switched to {self.step.law.name} at t = {t:.3f} s, "
                                   f"torque step {self.last_switch_torque_step}")
        frame = self.signer.tag(js.t_ns, out.tau) if self.signer is not None else ""
        cmd = wire.command_bytes(js.t_ns, out.tau, frame_id=frame)    # CDR bytes: a third of a message object's publish
        if trace.on:
            trace.mark(k, 3)                        # command_ready
        self.pub_cmd.publish(cmd)
        if trace.on:
            trace.mark(k, 4)                        # command_published
        # the outputs' bytes are built where they are published: in realtime after the plant's receipt
        self._outputs.append((k, js.t_ns, out.r, out.obs, out.goal, out.tau_raw.tolist()))
        executor = self.executor
        if self.cfg["lockstep"] or executor is None:
            self._publish_outputs()
        else:
            executor.create_task(self._publish_outputs)
        self.samples += 1
        if t + 1e-9 >= self._next_diag:
            self._next_diag = t + self.cfg["diagnostics_period"]
            self._diagnostics(js.t_ns)

    def _publish_outputs(self) -> None:
        """Publish the reference and controller state of the samples answered, in their order.

        Realtime: a task the executor runs after the events already queued, among them the plant's
        receipt of the command when it shares this process (the EventsExecutor serves its queue in
        order), so that these two messages' building (~30 µs median) and publishes (65 µs median,
        130 µs p99 here) are no longer between the command and the plant. Lockstep publishes them at
        once: a sample's cycle is the sum of its work, in whatever order."""
        with self._outputs_lock:            # the multi-threaded executor may run two at once
            while self._outputs:
                k, t_ns, r, obs, goal, tau_raw = self._outputs.popleft()
                goals = dict(zip(("g1", "g2"), goal))
                self.pub_ref.publish(wire.reference_bytes(t_ns, r, obs.dr, obs.ddr, goals=goals))
                self.pub_state.publish(wire.controller_state_bytes(t_ns, obs.qb, obs.dqb, tau_raw))
                if self.trace.on:
                    self.trace.mark(k, 5)           # outputs_published

    def _bridge_gap(self, k: int, t: float, enc, base) -> None:
        """Realtime: step the law through the sample instants the plant skipped (overruns) before
        answering sample ``k`` (:meth:`ControllerStep.fill_gap`), so a fixed-Ts law sees no
        multi-period jump; a gap longer than ``MAX_GAP_FILL`` periods (the plant's watchdog zeroed
        the torque long before) restarts the law and the velocity differences instead."""
        last, self._last = self._last, (k, t, enc, base)
        if last is None or k <= last[0] + 1:
            return
        missing = k - last[0] - 1
        if missing > MAX_GAP_FILL:
            self.gap_resets += 1
            self.step.enc_diff.reset()
            self.step.switch(self.step.law, bumpless=False)
            return
        self.step.fill_gap(last[1], last[2], t, enc, missing, last[3], base)
        self.gap_samples_filled += missing

    def status(self) -> dict:
        return {"controller": self.step.law.name, **self.active, "base_source": self.base_source,
                "samples": self.samples, "switches": self.switches, "rejected_requests": self.rejected_requests,
                "last_switch_torque_step": self.last_switch_torque_step, "bad_inputs": self.bad_inputs,
                "errors": self.errors, "gap_samples_filled": self.gap_samples_filled, "gap_resets": self.gap_resets,
                "unmatched_samples": self.unmatched_samples}

    def summary(self) -> str:
        return (f"{self.samples} samples, law {self.step.law.name}, base source {self.base_source}, "
                f"{self.switches} switches, {self.rejected_requests} rejected requests, {self.errors} errors, "
                f"{self.bad_inputs} bad inputs")

    def destroy_node(self):
        if self._outputs and self.context.ok():
            self._publish_outputs()         # a task the executor has not run: published, not lost
        self.trace.save()
        log_final(self)
        super().destroy_node()

    def _diagnostics(self, t_ns: int) -> None:
        self.pub_diag.publish(convert.make_diagnostics(t_ns, self.get_name(), "ERROR" if self.errors else "OK",
                                                       f"active law {self.step.law.name}", self.status()))


def main(argv=None) -> int:
    from obm_msgs_py.network import closed_by_default
    closed_by_default()                     # LOCALHOST discovery unless the environment says otherwise
    return run_node(ControllerNode, argv)


if __name__ == "__main__":
    sys.exit(main())
