"""estimator_node: base-angle estimate from the rate gyro (obm_estimation's streaming estimator).

Each /obm/gyro sample is pushed into :class:`~obm_estimation.estimator.BaseEstimator` (the same
object the headless runner uses with ``base_source: estimator``) and the estimate is published on
/obm/base_estimate with the gyro sample's stamp. Non-finite readings are skipped and counted by the
estimator itself; the selected filters and the estimator status go to /diagnostics. Parameter
``method`` ('' = the scenario's ``estimator.method``; ``proposed`` or ``resonant``) selects the
estimator; with ``resonant`` the diagnostics also carry ``omega`` (tracked roll frequency [rad/s]),
``R`` (identified gyro noise variance), ``bias`` [rad/s] and ``sigma_qb`` [rad].

With ``gravity_aided`` (the arm as an inclinometer) the node also subscribes to /obm/joint_states
(encoder q1, q2) and /obm/joint_command (the commanded torque): the sample at t_k is pushed once its
gyro and joint samples are both there (either may arrive first) and the command answering t_{k−1}
has come (it reaches this node by another path than the plant's samples; in lockstep the plant sent
t_k only after that command, so it comes, and the estimate equals the headless one); if a later
sample is complete first (realtime: a command lost or late), the waiting one is pushed with the
latest command before it. The diagnostics add ``m2`` [kg], ``sigma_qb`` [rad], ``nis``, ``saturated``,
``omega_c`` [rad/s] (the band centre).
"""
from __future__ import annotations

import sys

from rclpy.node import Node

from obm_msgs_py import convert, topics, wire
from obm_msgs_py.nodeutil import Param, add_inputs_matched_service, declare, log_final, read_only, run_node
from obm_msgs_py.qos import command_reader_qos, publisher_qos, subscription_qos
from obm_plant.scenario import load_scenario

from . import make_estimator, scenario_rig, warm_up_estimator

PARAMS = (
    Param("scenario", "", "scenario YAML path or name (its estimator: block and Ts are used)"),
    Param("diagnostics_period", 1.0, "diagnostics period [s of sample time]", lo=0.01, hi=3600.0),
    Param("method", "", "estimator method overriding the scenario's estimator.method: '' (scenario), "
                        "proposed, resonant or gravity_aided"),
)
PARAMS = read_only(PARAMS)   # read once at start-up: runtime changes would be ignored


class EstimatorNode(Node):
    def __init__(self, *, context=None, parameter_overrides=None, node_name: str = "estimator_node"):
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides or [])
        self.cfg = declare(self, PARAMS)
        sc = load_scenario(self.cfg["scenario"] or None)
        est_cfg = dict(sc.estimator)
        if self.cfg["method"]:
            est_cfg["method"] = self.cfg["method"]
        self.estimator = make_estimator(est_cfg, sc.Ts, rig=scenario_rig(sc))
        warm_up_estimator(est_cfg, sc.Ts)
        self.samples = 0
        self.bad_inputs = 0
        self.last = None
        self._next_diag = 0
        self._diag_ns = convert.s_to_ns(self.cfg["diagnostics_period"])
        self.pub = self.create_publisher(topics.TOPICS[topics.BASE_ESTIMATE].msg_class, topics.BASE_ESTIMATE,
                                         publisher_qos(topics.BASE_ESTIMATE))
        self.pub_diag = self.create_publisher(topics.TOPICS[topics.DIAGNOSTICS].msg_class, topics.DIAGNOSTICS,
                                              publisher_qos(topics.DIAGNOSTICS))
        # raw subscriptions read with obm_msgs_py.wire, the estimate published as its CDR bytes: no rclpy
        # message objects per sample (as the controller; docs/rig.md "What was cut")
        inputs = [self.create_subscription(topics.TOPICS[topics.GYRO].msg_class, topics.GYRO, self._on_gyro,
                                           subscription_qos(topics.GYRO), raw=True)]
        est = self.estimator
        self.arm = getattr(est, "needs_arm", False)
        self._gyro_wait: dict[int, float] = {}      # gyro samples waiting for their joint sample
        self._joint_wait: dict[int, tuple] = {}     # joint samples waiting for their gyro sample
        self._cmds: dict[int, list] = {}            # recent commands {stamp: tau}
        self._complete: dict[int, tuple] = {}       # (rate, enc) of samples waiting for the command before them
        self._Ts_ns = round(sc.Ts * 1e9)
        if self.arm:
            inputs.append(self.create_subscription(topics.TOPICS[topics.JOINT_STATES].msg_class, topics.JOINT_STATES,
                                                   self._on_joints, subscription_qos(topics.JOINT_STATES), raw=True))
            inputs.append(self.create_subscription(topics.TOPICS[topics.JOINT_COMMAND].msg_class,
                                                   topics.JOINT_COMMAND, self._on_command,
                                                   command_reader_qos(topics.JOINT_COMMAND), raw=True))
        add_inputs_matched_service(self, inputs)        # the graph's start handshake asks it
        method = est_cfg.get("method", "proposed")
        detail = (f"FFT window {est.Nw} samples, model rebuilt every {est.M} samples, {est.n_filters} filters"
                  if method == "proposed" else
                  f"{est.n_members} EKFs on the arm's dynamics (gyro, encoders q1 q2, commanded torque)"
                  if self.arm else f"{len(est.omega)} resonators, {est.n_members} filters")
        self.get_logger().info(f"gyro at {1.0 / sc.Ts:g} Hz, method {method}: {detail}, scenario {sc.name}")

    def _on_joints(self, msg) -> None:
        try:
            j = wire.parse_joint_states(msg)
        except ValueError:
            self.bad_inputs += 1
            return
        if j.t_ns in self._gyro_wait:
            self._ready(j.t_ns, self._gyro_wait.pop(j.t_ns), (j.q1, j.q2))
        else:
            self._joint_wait[j.t_ns] = (j.q1, j.q2)
            self._trim(self._joint_wait)

    def _on_command(self, msg) -> None:
        try:
            t_ns, _, tau, well_formed = wire.parse_command(msg)
        except ValueError:
            well_formed = False
        if not well_formed:
            self.bad_inputs += 1
            return
        self._cmds[t_ns] = [float(v) for v in tau]
        self._trim(self._cmds)
        for t in sorted(t for t in self._complete if t - self._Ts_ns <= t_ns):
            self._push(t, *self._complete.pop(t))

    @staticmethod
    def _trim(d: dict, keep: int = 64) -> None:
        while len(d) > keep:                 # a partner that never comes: drop the oldest
            del d[min(d)]

    def _on_gyro(self, msg) -> None:
        try:
            g = wire.parse_gyro(msg)
        except ValueError:
            self.bad_inputs += 1
            return
        if not self.arm:
            self._publish(g.t_ns, self.estimator.push(g.rate))
        elif g.t_ns in self._joint_wait:
            self._ready(g.t_ns, g.rate, self._joint_wait.pop(g.t_ns))
        else:
            self._gyro_wait[g.t_ns] = g.rate
            self._trim(self._gyro_wait)

    def _ready(self, t_ns: int, rate: float, enc) -> None:
        """Gyro and encoders of t_ns are here: push it now if the command answering t_{k−1} has come (or
        t_ns is the first sample), else when it comes; samples waiting before t_ns go first."""
        for t in sorted(t for t in self._complete if t < t_ns):      # their command never came
            self._push(t, *self._complete.pop(t))
        if self.samples == 0 or any(c >= t_ns - self._Ts_ns for c in self._cmds):
            self._push(t_ns, rate, enc)
        else:
            self._complete[t_ns] = (rate, enc)

    def _push(self, t_ns: int, rate: float, enc) -> None:
        """A gravity_aided sample: gyro and encoders of t_ns, the latest torque commanded before it."""
        before = [c for c in self._cmds if 0 <= c < t_ns]
        self._publish(t_ns, self.estimator.push(rate, enc, self._cmds[max(before)] if before else None))

    def _publish(self, t_ns: int, out) -> None:
        g_t_ns = t_ns
        self._log_changes(self.last, out, g_t_ns)
        self.last = out
        self.samples += 1
        self.pub.publish(wire.base_estimate_bytes(g_t_ns, out.qb, out.dqb))
        if g_t_ns >= self._next_diag:
            self._next_diag = g_t_ns + self._diag_ns
            self.pub_diag.publish(convert.make_diagnostics(
                g_t_ns, self.get_name(), "OK" if out.status in ("ok", "startup", "warmup") else "WARN", out.status,
                {"samples": self.samples, "selected": " ".join(map(str, out.selected)), "status": out.status,
                 "skipped_samples": out.n_skipped, "dropped_filters": out.n_dropped, "models": out.n_models,
                 "bad_inputs": self.bad_inputs,
                 **{k: float(getattr(out, k)) for k in ("omega", "R", "bias", "sigma_qb", "m2", "nis", "omega_c",
                                                        "nis_mean") if hasattr(out, k)},
                 **({"saturated": out.n_saturated} if hasattr(out, "n_saturated") else {}),
                 **({"guard_trips": out.n_guard_trips, "fallback": bool(out.fallback)}
                    if hasattr(out, "n_guard_trips") else {})}))

    def _log_changes(self, prev, out, t_ns: int) -> None:
        """Log the estimator's state changes: model rebuilt, filters dropped, status."""
        log = self.get_logger()
        t = f"t = {t_ns * 1e-9:.2f} s"
        if prev is None or out.n_models != prev.n_models:
            if out.n_models:
                n_m = getattr(out, "n_m", None)          # (the resonant method has no n_m window)
                log.info(f"model rebuilt (#{out.n_models}) at {t}" + (f": window n_m {n_m} samples" if n_m else "")
                         + (", no dominant mode: previous model kept" if out.kept_model else ""))
        if prev is not None and out.n_dropped > prev.n_dropped:
            log.warning(f"filter dropped at {t} (dropped this model period: mask {getattr(out, 'dropped_mask', 0):#x}, "
                        f"{out.n_dropped} drops so far)")
        trips = getattr(out, "n_guard_trips", 0)
        if prev is not None and trips > getattr(prev, "n_guard_trips", 0):
            log.warning(f"consistency guard tripped at {t} (#{trips}: windowed NIS {out.nis_mean:.3g}): the base "
                        "estimate is the gyro-only fallback's until the arm's model fits again")
        if prev is None or out.status != prev.status:
            log.debug(f"status {prev.status if prev else '-'} -> {out.status} at {t}")

    def summary(self) -> str:
        out = self.last
        return (f"{self.samples} samples, status {out.status if out else '-'}, {out.n_models if out else 0} models, "
                f"{out.n_dropped if out else 0} filter drops, {out.n_skipped if out else 0} skipped samples, "
                f"{self.bad_inputs} bad inputs")

    def destroy_node(self):
        log_final(self)
        super().destroy_node()


def main(argv=None) -> int:
    from obm_msgs_py.network import closed_by_default
    closed_by_default()                     # LOCALHOST discovery unless the environment says otherwise
    return run_node(EstimatorNode, argv)


if __name__ == "__main__":
    sys.exit(main())
