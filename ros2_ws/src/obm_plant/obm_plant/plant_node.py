"""plant_node: the emulated rig (plant, encoders, gyro) as a ROS 2 node.

Lockstep (default): the node owns simulated time. For sample k it publishes /clock = t_k, the
encoder angles and the gyro reading stamped t_k, waits for the command answering t_k (a wall-clock
timeout counts a miss and holds the last torque; ``watchdog_periods`` consecutive misses drop the
torque to zero), publishes the ground truth of sample k with the torque applied, and integrates to
t_{k+1} with the same :class:`~obm_plant.plant.Plant` step and the same precomputed base samples as
the headless runner, so both give identical trajectories.

Realtime: a steady wall-clock timer ticks every Ts; each tick integrates the elapsed interval with
the commands in their order of arrival (zero-order hold from arrival), then publishes the samples
stamped with the elapsed time. Tick jitter, command latency and deadline misses are measured.
"""
from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.node import Node
from rclpy.task import Future

from obm_msgs_py import convert, topics
from obm_msgs_py.nodeutil import Param, declare, log_final, read_only, run_node, steady_clock
from obm_msgs_py.qos import publisher_qos, subscription_qos

from .integrator import base_stages
from .params import load_rig_params
from .plant import NonFiniteStateError
from .rig import CommandGate, TimingStats, Watchdog, advance_segments, build_rig
from .scenario import read_scenario

PARAMS = (
    Param("scenario", "", "scenario YAML path or name under config/scenarios/ ('' = default)"),
    Param("mode", "lockstep", "timing mode", choices=("lockstep", "realtime")),
    Param("duration", 0.0, "run length [s] (0 = the scenario's)", lo=0.0, hi=1e6),
    Param("command_timeout", 0.5, "lockstep: wall-clock wait for a command before a miss [s]", lo=1e-4, hi=60.0),
    Param("watchdog_periods", 5, "consecutive missed periods before the torque drops to zero", lo=1, hi=100000),
    Param("diagnostics_period", 1.0, "diagnostics period [s of sample time]", lo=0.01, hi=3600.0),
    Param("require_subscribers", ["/obm/joint_states:1"],
          "start when these 'topic:count' subscriber counts are reached (or after start_timeout)"),
    Param("autostart", True, "start by itself when require_subscribers is met; if false, wait for 'start'"),
    Param("start", False, "set true (parameter service) to start a plant with autostart false"),
    Param("start_timeout", 10.0, "wall-clock wait for the required subscribers [s]", lo=0.0, hi=600.0),
    Param("settle_time", 0.3, "wall-clock pause after the subscribers are seen, for discovery to settle [s]",
          lo=0.0, hi=60.0),
)
PARAMS = read_only(PARAMS, writable=("start",))   # read once at start-up; only start is read at runtime


class PlantNode(Node):
    """The rig; see the module docstring for the timing modes."""

    def __init__(self, *, context=None, parameter_overrides=None, node_name: str = "plant_node"):
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides or [])
        self.cfg = declare(self, PARAMS)
        self.scenario = read_scenario(self.cfg["scenario"] or None)
        if self.cfg["duration"] > 0:
            self.scenario = self.scenario.replace(duration=self.cfg["duration"])
        sc = self.scenario
        self.true_params, self.plant, self.gyro, self.tau_max = build_rig(sc, load_rig_params())
        self.plant.warmup()
        self.Ts, self.n = sc.Ts, sc.n_steps
        self.Ts_ns = convert.s_to_ns(sc.Ts)
        self.lockstep = self.cfg["mode"] == "lockstep"
        self.gate = CommandGate(self.tau_max)
        self.watchdog = Watchdog(self.cfg["watchdog_periods"])
        self.latency = TimingStats(self.n + 1)
        self.jitter = TimingStats(self.n + 1)
        self.deadline_misses = 0
        self.stale_commands = 0
        self.tau = np.zeros(2)
        self.k = 0
        self.done = False
        self.started = False
        self.error = ""
        self.on_finished = None            # in-process runners may hook the end of the run
        self._t_pub_wall = 0.0
        self._waiting = False
        self._ready_since = None
        self._created = time.monotonic()
        self._next_diag = 0.0
        if self.lockstep:   # the same base samples as the headless runner, bit for bit
            self.stages = base_stages(self.plant.base_motion, np.arange(self.n + 1) * self.Ts, self.Ts,
                                      self.plant.nsub)
        self.pub_clock = self.create_publisher(topics.message_class(topics.TOPICS[topics.CLOCK].type),
                                               topics.CLOCK, publisher_qos(topics.CLOCK))
        self.pub_joint = self._pub(topics.JOINT_STATES)
        self.pub_gyro = self._pub(topics.GYRO)
        self.pub_truth = self._pub(topics.GROUND_TRUTH)
        self.pub_diag = self._pub(topics.DIAGNOSTICS)
        self.sub_cmd = self.create_subscription(topics.TOPICS[topics.JOINT_COMMAND].msg_class, topics.JOINT_COMMAND,
                                                self._on_command, subscription_qos(topics.JOINT_COMMAND))
        self._arrivals: list = []          # realtime: (arrival time [s], torque) within the current tick
        self._answered = True
        period = 0.002 if self.lockstep else self.Ts
        self.timer = self.create_timer(period, self._on_timer, clock=steady_clock())
        self.get_logger().info(
            f"{self.cfg['mode']} at {1.0 / self.Ts:g} Hz for {sc.duration:g} s ({self.n} samples), scenario "
            f"{sc.name}, controller {sc.controller.get('name', '?')}, base source {sc.base_source}; "
            + ("waiting for 'start'" if not self.cfg["autostart"] else
               "starting when " + ", ".join(self.cfg["require_subscribers"]) + " subscribe"))

    def _pub(self, name):
        return self.create_publisher(topics.TOPICS[name].msg_class, name, publisher_qos(name))

    # ------------------------------------------------------------------ start-up
    def _ready(self) -> bool:
        for item in self.cfg["require_subscribers"]:
            name, _, count = item.rpartition(":")
            if self.count_subscribers(name) < int(count):
                return False
        return True

    def _try_start(self) -> None:
        now = time.monotonic()
        if not self.cfg["autostart"]:
            if self._ready_since is None and self.get_parameter("start").value:
                self._ready_since = now
        elif self._ready_since is None and (self._ready() or now - self._created > self.cfg["start_timeout"]):
            if not self._ready():
                self.get_logger().warning("starting without all required subscribers")
            self._ready_since = now
        if self._ready_since is not None and now - self._ready_since >= self.cfg["settle_time"]:
            self.started = True
            self._t0_wall = time.monotonic()
            self.get_logger().info(f"started ({self.cfg['mode']})")
            self._publish_sample(0)

    # ------------------------------------------------------------------ samples
    def _publish_sample(self, k: int) -> None:
        """Publish /clock, encoders and gyro of sample k (lockstep: t_k = k Ts)."""
        t = k * self.Ts if self.lockstep else self.plant.t
        t_ns = k * self.Ts_ns if self.lockstep else convert.s_to_ns(t)
        self.t_ns = t_ns
        if self.lockstep:
            qb, dqb, ddqb = self.stages[0][k, 0], self.stages[1][k, 0], self.stages[2][k, 0]
        else:
            qb, dqb, ddqb = self.plant.base(t)
        self.base_now = (qb, dqb, ddqb)
        enc = self.plant.measure(qb)
        y = self.gyro.sample(dqb, self.Ts)
        joint = convert.make_joint_states(t_ns, float(enc[0]), float(enc[1]), float(enc[2]))
        gyro = convert.make_gyro(t_ns, y, sigma=self.gyro.sigma)
        self.pub_clock.publish(convert.make_clock(t_ns))
        self._t_pub_wall = time.monotonic()
        self.pub_joint.publish(joint)        # first: the controller's input heads the executor's queue
        self.pub_gyro.publish(gyro)
        self._waiting = True
        self._answered = False

    def _truth_message(self):
        """Ground truth of the current sample with the torque applied from it."""
        qb, dqb, ddqb = self.base_now
        return convert.make_ground_truth(self.t_ns, self.plant.x[:2], self.plant.x[2:], qb, dqb, ddqb, tau=self.tau)

    def _on_command(self, msg) -> None:
        now = time.monotonic()
        try:
            cmd = convert.parse_command(msg)
            effort, stamp = cmd.tau, cmd.t_ns
        except (ValueError, TypeError):
            effort, stamp = None, getattr(getattr(msg, "header", None), "stamp", None)
            stamp = convert.stamp_to_ns(stamp) if stamp is not None else -1
        if self.done or not self.started:
            return
        if stamp != self.t_ns or self._answered:
            self.stale_commands += 1
            return
        self.latency.add((now - self._t_pub_wall) * 1e6)
        tau = self.gate.check(effort)           # a malformed message (effort None) counts as wrong length
        self._answered = True
        if tau is None:
            self._missed()
        else:
            if self.watchdog.tripped:
                self.get_logger().info(f"watchdog recovered at sample {self.k}: valid command, torque restored")
            self.watchdog.command()
            if self.lockstep:
                self.tau = tau
            else:
                self._arrivals.append((now - self._t0_wall, tau))
        if self.lockstep:
            self._finish_period()

    def _missed(self) -> None:
        was_tripped = self.watchdog.tripped
        if self.watchdog.miss():
            if not was_tripped:
                self.get_logger().warning(f"watchdog tripped at sample {self.k}: {self.watchdog.consecutive} "
                                          "missed periods, zero torque")
            self.tau = np.zeros(2)
            if not self.lockstep:
                self._arrivals.append((time.monotonic() - self._t0_wall, self.tau))

    def _finish_period(self) -> None:
        """Lockstep: integrate to k+1, publish sample k+1, then the ground truth of sample k."""
        self._waiting = False
        truth = self._truth_message()
        self._maybe_diagnostics(self.k * self.Ts)
        if self.k >= self.n:
            self.pub_truth.publish(truth)
            self._finish()
            return
        try:
            st = self.stages
            k = self.k
            self.plant.advance(self.tau, self.Ts, (st[0][k], st[1][k], st[2][k]))
        except NonFiniteStateError as exc:
            self.pub_truth.publish(truth)
            self._finish(str(exc))
            return
        self.plant.t = (self.k + 1) * self.Ts
        self.k += 1
        self._publish_sample(self.k)
        self.pub_truth.publish(truth)         # after the new sample: off the command's critical path

    def _on_timer(self) -> None:
        if self.done:
            return
        if not self.started:
            self._try_start()
            return
        now = time.monotonic()
        if self.lockstep:
            if self._waiting and now - self._t_pub_wall > self.cfg["command_timeout"]:
                self._answered = True
                self._missed()
                self._finish_period()
            return
        self._realtime_tick(now)

    def _realtime_tick(self, now: float) -> None:
        """Integrate the elapsed interval with ZOH from each command's arrival, then sample."""
        t_now = now - self._t0_wall
        self.jitter.add(abs(t_now - (self.k + 1) * self.Ts) * 1e6)
        if not self._answered:
            self.deadline_misses += 1
            self._missed()
        truth = self._truth_message()
        segments, t_seg, tau = [], self.plant.t, self.tau
        for t_arr, tau_new in self._arrivals:
            t_arr = min(max(t_arr, t_seg), t_now)
            segments.append((t_arr - t_seg, tau))
            t_seg, tau = t_arr, tau_new
        segments.append((t_now - t_seg, tau))
        self.tau = tau
        self._arrivals.clear()
        try:
            advance_segments(self.plant, segments, self.Ts / self.plant.nsub)
        except NonFiniteStateError as exc:
            self._finish(str(exc))
            return
        self.k += 1
        if self.plant.t >= self.scenario.duration - 1e-9:
            self.pub_truth.publish(truth)
            self._finish()
            return
        self._publish_sample(self.k)
        self.pub_truth.publish(truth)         # after the new sample: off the command's critical path
        self._maybe_diagnostics(self.plant.t)

    # ------------------------------------------------------------------ reporting
    def status(self) -> dict:
        return {"sample": self.k, "mode": self.cfg["mode"], "watchdog_trips": self.watchdog.trips,
                "missed_periods": self.watchdog.misses, "deadline_misses": self.deadline_misses,
                "stale_commands": self.stale_commands, **self.gate.counters(),
                "latency_us": self.latency.summary(), "tick_jitter_us": self.jitter.summary(),
                "finished": self.done, "error": self.error,
                "run_wall_time_s": (time.monotonic() - self._t0_wall) if self.started else 0.0}

    def _maybe_diagnostics(self, t: float, force: bool = False) -> None:
        if not force and t + 1e-9 < self._next_diag:
            return
        self._next_diag = t + self.cfg["diagnostics_period"]
        s = self.status()
        level = "ERROR" if self.error else ("WARN" if self.watchdog.tripped else "OK")
        msg = "finished" if self.done else ("watchdog tripped: zero torque" if self.watchdog.tripped else "running")
        values = {k: v for k, v in s.items() if k not in ("latency_us", "tick_jitter_us")}
        for key in ("latency_us", "tick_jitter_us"):
            for q, v in s[key].items():
                values[f"{key}.{q}"] = v
        self.pub_diag.publish(convert.make_diagnostics(self.t_ns, self.get_name(), level,
                                                       self.error or msg, values))

    def _finish(self, error: str = "") -> None:
        self.done = True
        self.error = error
        self.exit_code = 1 if error else 0
        self._waiting = False
        self._maybe_diagnostics(0.0, force=True)
        if self.on_finished is not None:
            self.on_finished()
        if error:
            self.get_logger().error(error)
        log_final(self, getattr(self, "_stop_reason", "finished"))

    def on_stop(self, reason: str) -> None:
        """SIGINT/SIGTERM (nodeutil.run_node): end the run here, with the final diagnostics."""
        self._stop_reason = reason
        if self.started and not self.done:
            self._finish()

    def summary(self) -> str:
        s = self.status()
        lat = s["latency_us"]
        p99 = f"{lat['p99'] / 1e3:.2f} ms" if lat["p99"] is not None else "n/a"
        return (f"{self.k} samples ({s['mode']}), {s['deadline_misses']} deadline misses, "
                f"{s['missed_periods']} missed periods, {s['watchdog_trips']} watchdog trips, "
                f"{s['stale_commands']} stale commands, command latency p99 {p99}"
                + (f", error: {self.error}" if self.error else ""))


def _finished(node: PlantNode) -> Future:
    fut = Future()
    node.on_finished = lambda: fut.set_result(True)
    return fut


def main(argv=None) -> int:
    return run_node(PlantNode, argv, finished=_finished, linger=0.5)


if __name__ == "__main__":
    sys.exit(main())
