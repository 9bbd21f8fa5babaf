"""plant_node: the emulated rig (plant, encoders, gyro) as a ROS 2 node.

Lockstep (default): the node owns simulated time. For sample k it publishes /clock = t_k, the
encoder angles and the gyro reading stamped t_k, waits for the command answering t_k (a wall-clock
timeout counts a miss and holds the last torque; ``watchdog_periods`` consecutive misses drop the
torque to zero), publishes the ground truth of sample k with the torque applied, and integrates to
t_{k+1} with the same :class:`~obm_plant.plant.Plant` step and the same precomputed base samples as
the headless runner, so both give identical trajectories.

Realtime: a dedicated thread sleeps to the absolute deadline t0 + k Ts of each sample
(:class:`~obm_plant.realtime.RealtimeClock`); the sample index comes from wall-clock time, so a late
wake-up skips the instants it passed (counted as ``overruns``) instead of drifting. Each sample
integrates the plant from the previous sample to k Ts with the commands in their order of arrival
(zero-order hold from arrival, :func:`~obm_plant.zoh.zoh_segments`) and is stamped k Ts. Tick
lateness, command latency, deadline misses and overruns are reported on /diagnostics. With the encoder
as the scenario's base source the sample's gyro reading goes out once its command has come (at the
latest min(Ts/2, 1 ms) after the sample), so the estimator's work does not delay the command
(docs/rig.md, latency breakdown).

The per-sample messages are canonical CDR bytes (:mod:`obm_msgs_py.wire`); the command subscription
is raw and TRANSIENT_LOCAL (``obm_msgs_py.qos.command_reader_qos``). With ``OBM_STAGE_TRACE=DIR``
the node stamps each sample's stages (:mod:`.stage_trace`).
"""
from __future__ import annotations

import gc
import sys
import threading
import time

import numpy as np
from rclpy.node import Node
from rclpy.task import Future

from obm_msgs_py import convert, topics, wire
from obm_msgs_py.command_auth import CommandSigner, key_from_env
from obm_msgs_py.nodeutil import Param, declare, log_final, read_only, run_node, steady_clock
from obm_msgs_py.qos import command_reader_qos, publisher_qos

from .faults import FaultConfig, FaultInjector
from .plant_side import PlantSide
from .params import load_rig_params
from .plant import NonFiniteStateError
from .build import build_rig
from .command_gate import CommandGate
from .realtime import RealtimeClock, set_realtime_priority, set_timer_slack, sleep_until
from .stage_trace import PLANT_STAGES, StageTrace
from .timing import TimingStats
from .watchdog import Watchdog
from .zoh import advance_segments, zoh_segments
from .scenario import load_scenario

PARAMS = (
    Param("scenario", "", "scenario YAML path or name under config/scenarios/ ('' = default)"),
    Param("mode", "lockstep", "timing mode", choices=("lockstep", "realtime")),
    Param("duration", 0.0, "run length [s] (0 = the scenario's)", lo=0.0, hi=1e6),
    Param("command_timeout", 0.5, "lockstep: wall-clock wait for a command before a miss; realtime: for the "
          "last sample's late answer before the run ends [s]", lo=1e-4, hi=60.0),
    Param("watchdog_periods", 5, "consecutive missed periods before the torque drops to zero", lo=1, hi=100000),
    Param("diagnostics_period", 1.0, "diagnostics period [s of sample time]", lo=0.01, hi=3600.0),
    Param("require_subscribers", ["/obm/joint_states:1"],
          "start when these 'topic:count' subscriber counts are reached (or after start_timeout)"),
    Param("require_matched", [""],
          "and sample 0 waits until this node's own publishers have matched these 'topic:count' "
          "subscriptions (the writer has paired with them, so every sample from the first reaches them; "
          "the graph count can run ahead of the pairing)"),
    Param("autostart", True, "start by itself when require_subscribers is met; if false, wait for 'start'"),
    Param("start", False, "set true (parameter service) to start a plant with autostart false"),
    Param("start_timeout", 10.0, "wall-clock wait for the required subscribers [s]", lo=0.0, hi=600.0),
    Param("settle_time", 0.3, "wall-clock pause after the subscribers are seen, for discovery to settle [s]",
          lo=0.0, hi=60.0),
    Param("gc_freeze", True, "realtime: gc.freeze() after warm-up, so collections skip the start-up objects"),
    Param("switch_interval", 0.0005, "realtime: sys.setswitchinterval [s], how soon the sampling thread gets "
          "the interpreter from a busy callback (Python's default 0.005)", lo=1e-5, hi=0.1),
    Param("lateness_trace", "", "realtime: write each wake-up's time.monotonic() [s] and lateness [us] (n x 2 .npy) at the end"),
    Param("latency_trace", "", "write each answered sample's command latency [us] (.npy, in arrival order) at the end"),
    Param("fault.command_drop", 0.0, "fault injection: fraction of received commands dropped", lo=0.0, hi=1.0),
    Param("fault.command_duplicate", 0.0, "fault injection: fraction of commands received twice", lo=0.0, hi=1.0),
    Param("fault.command_delay", 0.0, "fault injection: delay of delayed commands [s wall]", lo=0.0, hi=60.0),
    Param("fault.command_delay_fraction", 1.0, "fault injection: fraction of commands delayed", lo=0.0, hi=1.0),
    Param("fault.torque_spike", [0.0, 0.0], "fault injection: [t0, t1) s, received torques set to fault.spike_torque"),
    Param("fault.spike_torque", 100.0, "fault injection: requested spike torque [N m]", lo=-1e6, hi=1e6),
    Param("fault.gyro_dropout", [0.0, 0.0], "fault injection: [t0, t1) s without gyro messages"),
    Param("fault.gyro_nan", [0.0, 0.0], "fault injection: [t0, t1) s of NaN gyro readings"),
    Param("fault.encoder_stuck", [0.0, 0.0], "fault injection: [t0, t1) s of encoders stuck at their value"),
    Param("fault.seed", 0, "fault injection: seed of the random command faults", lo=0, hi=2**31 - 1),
    Param("realtime_priority", 0, "realtime: SCHED_FIFO priority of the sampling thread (0 = off; opt-in, "
          "needs CAP_SYS_NICE)", lo=0, hi=99),
)
PARAMS = read_only(PARAMS, writable=("start",))   # read once at start-up; only start is read at runtime
GYRO_WAIT = 0.001      # realtime: longest wait [s] for the command before the sample's gyro goes out


class PlantNode(Node):
    """The rig; see the module docstring for the timing modes."""

    def __init__(self, *, context=None, parameter_overrides=None, node_name: str = "plant_node",
                 command_key: str | None = None):
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides or [])
        key = command_key or key_from_env()     # the run's binding to its controller (command_auth)
        self.signer = CommandSigner(key) if key else None
        self.commands_foreign = 0
        self.cfg = declare(self, PARAMS)
        self.scenario = load_scenario(self.cfg["scenario"] or None, duration=self.cfg["duration"] or None)
        sc = self.scenario
        self.true_params, self.plant, self.gyro, self.tau_max = build_rig(sc, load_rig_params())
        self.plant.warmup()
        self.Ts, self.n = sc.Ts, sc.n_steps
        self.Ts_ns = convert.s_to_ns(sc.Ts)
        self.lockstep = self.cfg["mode"] == "lockstep"
        self.gate = CommandGate(self.tau_max)
        c = self.cfg
        self.faults = FaultInjector(FaultConfig(
            command_drop=c["fault.command_drop"], command_duplicate=c["fault.command_duplicate"],
            command_delay=c["fault.command_delay"], command_delay_fraction=c["fault.command_delay_fraction"],
            torque_spike=tuple(c["fault.torque_spike"]), spike_torque=c["fault.spike_torque"],
            gyro_dropout=tuple(c["fault.gyro_dropout"]), gyro_nan=tuple(c["fault.gyro_nan"]),
            encoder_stuck=tuple(c["fault.encoder_stuck"]), seed=c["fault.seed"]))
        self._delayed: list = []                # (release wall time, stamp, effort): fault.command_delay
        self.watchdog = Watchdog(self.cfg["watchdog_periods"])
        self.latency = TimingStats(self.n + 1, bin_us=1.0)
        self.lateness = TimingStats(self.n + 1, bin_us=1.0)     # realtime: wake-up minus deadline [us]
        self.wake_times = TimingStats(self.n + 1)   # realtime: time.monotonic() of each wake-up [s]
        self.trace = StageTrace(node_name, PLANT_STAGES, self.n)   # OBM_STAGE_TRACE: per-sample stage stamps
        self.clock = None
        self._lock = threading.Lock()            # realtime: command callback vs sampling thread
        self._answer_time = 0.0
        self._t_tau = 0.0                        # realtime: arrival time of the torque held [s]
        self._hold = self.cfg["watchdog_periods"] * self.Ts   # a torque is never held longer
        self.hold_expired = 0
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
        if self.lockstep:   # the same sample/advance as the headless runner, bit for bit
            self.side = PlantSide(self.plant, self.gyro, self.Ts, self.n)
        self.pub_clock = self.create_publisher(topics.message_class(topics.TOPICS[topics.CLOCK].type),
                                               topics.CLOCK, publisher_qos(topics.CLOCK))
        self.pub_joint = self._pub(topics.JOINT_STATES)
        self.pub_gyro = self._pub(topics.GYRO)
        self.pub_truth = self._pub(topics.GROUND_TRUTH)
        self.pub_diag = self._pub(topics.DIAGNOSTICS)
        self.t_ns = -1                      # no sample published yet: a command now is stale
        # raw: the command's CDR bytes are read by obm_msgs_py.wire (no rclpy message object per sample)
        self.sub_cmd = self.create_subscription(topics.TOPICS[topics.JOINT_COMMAND].msg_class, topics.JOINT_COMMAND,
                                                self._on_command, command_reader_qos(topics.JOINT_COMMAND), raw=True)
        self._arrivals: list = []          # realtime: (arrival time [s], torque) within the current tick
        # realtime with the encoder as the controller's base source: the gyro sample goes out once the
        # command has come (or GYRO_WAIT later), so in one process the estimator's callback does not queue
        # before the plant's command callback (a wait that releases the interpreter lock, too)
        self._gyro_after_answer = not self.lockstep and sc.base_source != "estimator"
        self._answer_event = threading.Event()
        # at most this long after the sample's publish: a controller swapped to base_source estimator at
        # runtime waits for the estimate, hence for the gyro, so its command comes at most this much later
        self._gyro_wait = min(0.5 * self.Ts, GYRO_WAIT)
        self._pending_gyro = None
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

    def _outputs_matched(self) -> bool:
        """Every 'topic:count' of require_matched paired with this node's writer of that topic."""
        own = {topics.JOINT_STATES: self.pub_joint, topics.GYRO: self.pub_gyro, topics.GROUND_TRUTH: self.pub_truth,
               topics.DIAGNOSTICS: self.pub_diag}
        for item in self.cfg["require_matched"]:
            if not item:
                continue
            name, _, count = item.rpartition(":")
            if name not in own:
                raise ValueError(f"require_matched: {name} is not published by plant_node; allowed: {', '.join(own)}")
            if own[name].get_subscription_count() < int(count):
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
        if self._ready_since is not None and now - self._ready_since >= self.cfg["settle_time"] \
                and self._outputs_matched():
            if not self.lockstep:               # process-wide changes, undone by destroy_node
                self._process_settings = (sys.getswitchinterval(), bool(self.cfg["gc_freeze"]))
                sys.setswitchinterval(self.cfg["switch_interval"])
                if self.cfg["gc_freeze"]:       # before t0: a full collection takes tens of ms
                    gc.collect()
                    gc.freeze()                 # warm-up objects leave the collector's generations
            self.started = True
            self.get_logger().info(f"started ({self.cfg['mode']})")
            if self.lockstep:
                self._t0_wall = time.monotonic()
                self._publish_sample(0)
            else:                               # sample 0 too comes from the sampling thread, on time
                self._t0_wall = time.monotonic() + 2 * self.Ts
                self._start_realtime()

    # ------------------------------------------------------------------ samples
    def _publish_sample(self, k: int) -> None:
        """Publish /clock, encoders and gyro of sample k, stamped t_k = k Ts (both modes)."""
        t_ns = k * self.Ts_ns
        if self.lockstep:
            enc, y = self.side.sample(k)
            self.base_now = self.side.base
        else:
            qb, dqb, ddqb = self.plant.base(k * self.Ts)
            self.base_now = (qb, dqb, ddqb)
            enc = self.plant.measure(qb)
            y = self.gyro.sample(dqb, self.Ts)
        if self.faults.cfg.active:
            enc = self.faults.encoder(k * self.Ts, enc)
            y = self.faults.gyro(k * self.Ts, y)
        # canonical CDR bytes written directly (obm_msgs_py.wire: the bytes convert.make_* + serialize give)
        joint = wire.joint_states_bytes(t_ns, float(enc[0]), float(enc[1]), float(enc[2]))
        gyro = wire.gyro_bytes(t_ns, y, sigma=self.gyro.sigma) if y is not None else None
        self.pub_clock.publish(wire.clock_bytes(t_ns))
        with self._lock:                     # before publishing: the answer may come at once
            self.t_ns = t_ns
            self._t_pub_wall = time.monotonic()
            self._waiting = True
            self._answered = False
            self._answer_event.clear()
        trace = self.trace
        if trace.on:
            trace.mark(k, 0)                 # sample_ready
        self.pub_joint.publish(joint)        # first: the controller's input heads the executor's queue
        if trace.on:
            trace.mark(k, 1)                 # joint_published
        if gyro is not None:
            if self._gyro_after_answer:
                self._pending_gyro = gyro     # realtime: published by _publish_gyro_after_answer
            else:
                self.pub_gyro.publish(gyro)

    def _publish_gyro_after_answer(self, t_sample: float) -> None:
        """Realtime (sampling thread): publish the sample's gyro once its command is in, at the
        latest ``_gyro_wait`` after the sample's publish, and never later than half a period after
        the sample instant ``t_sample`` (time.monotonic()): the thread has the next sample to take.

        (From the publish, not from the instant: the integration before the publish took 0.2-0.3 ms
        of a 1 ms wait at 100 Hz, and a command later than what was left found the estimator's
        gyro callback queued before it in one process.)"""
        gyro, self._pending_gyro = self._pending_gyro, None
        if gyro is None:
            return
        deadline = min(self._t_pub_wall + self._gyro_wait, t_sample + 0.5 * self.Ts)
        self._answer_event.wait(max(0.0, deadline - time.monotonic()))
        self.pub_gyro.publish(gyro)

    def _truth_message(self):
        """Ground truth of the current sample with the torque applied from it."""
        qb, dqb, ddqb = self.base_now
        return wire.ground_truth_bytes(self.t_ns, self.plant.x[:2], self.plant.x[2:], qb, dqb, ddqb, tau=self.tau)

    def _on_command(self, data: bytes) -> None:
        """A command's CDR bytes (raw subscription): tag first, then the layout (names, two torques)."""
        now = time.monotonic()
        self._recv_ns = time.monotonic_ns() if self.trace.on else 0
        try:
            stamp, frame_id, effort, well_formed = wire.parse_command(data)
        except ValueError:                      # not a JointState's bytes: malformed, no stamp
            stamp, frame_id, effort, well_formed = -1, "", (), False
        if self.signer is not None and not self.signer.verify(frame_id, stamp, effort):
            self._foreign()
            return
        effort = np.array(effort) if well_formed else None
        if self.done or not self.started:
            return
        if self.faults.cfg.active:
            action = self.faults.command()
            if action == "drop":
                return
            effort = self.faults.effort(self.t_ns * 1e-9, effort)
            if action == "delay":
                self._delayed.append((now + self.faults.cfg.command_delay, stamp, effort))
                return
            if action == "duplicate":
                self._dispatch(now, stamp, effort)
                if self.done:
                    return
        self._dispatch(now, stamp, effort)

    def _release_delayed(self, now: float) -> None:
        while self._delayed and self._delayed[0][0] <= now and not self.done:
            _, stamp, effort = self._delayed.pop(0)
            self._dispatch(now, stamp, effort)

    def _dispatch(self, now: float, stamp: int, effort) -> None:
        """The bound controller's command (valid or malformed) for the stamp it answers."""
        if not self.lockstep:
            self._on_command_realtime(now, stamp, effort)
            return
        if stamp != self.t_ns or self._answered:
            self.stale_commands += 1
            return
        self.latency.add((now - self._t_pub_wall) * 1e6)
        tau = self.gate.check(effort)           # a malformed message (effort None) counts as wrong length
        self._answered = True
        if self.trace.on:
            self.trace.mark(self.k, 2, self._recv_ns)    # command_received
            self.trace.mark(self.k, 3)                   # command_checked
        if tau is None:
            self._missed()
        else:
            if self.watchdog.tripped:
                self.get_logger().info(f"watchdog recovered at sample {self.k}: valid command, torque restored")
            self.watchdog.command()
            self.tau = tau
        self._finish_period()

    def _on_command_realtime(self, now: float, stamp: int, effort) -> None:
        """Queue the answer to the current sample with its arrival time (applied from arrival)."""
        with self._lock:
            if stamp != self.t_ns or self._answered:
                self.stale_commands += 1
                if stamp == self.t_ns:          # a late answer: the last sample's ends the run's wait
                    self._answer_event.set()
                return
            self.latency.add((now - self._t_pub_wall) * 1e6)
            tau = self.gate.check(effort)
            self._answered = True
            if self.trace.on:
                k = self.t_ns // self.Ts_ns
                self.trace.mark(k, 2, self._recv_ns)     # command_received
                self.trace.mark(k, 3)                    # command_checked
            self._answer_time = now - self._t0_wall
            if tau is None:
                if self.watchdog.miss():
                    self._arrivals.append((self._answer_time, np.zeros(2)))
            else:
                self.watchdog.command()
                self._arrivals.append((self._answer_time, tau))
            self._answer_event.set()

    def _foreign(self) -> None:
        """A command not from the bound controller: never applied, counted per publisher."""
        self.commands_foreign += 1
        if self.commands_foreign == 1 or self.commands_foreign % 100 == 0:   # graph query: not per message
            try:
                own = self.count_publishers(topics.JOINT_COMMAND)
                infos = self.get_publishers_info_by_topic(topics.JOINT_COMMAND)
            except Exception:  # noqa: BLE001 - reporting must not raise out of the callback
                return
            names = sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos)
            self.foreign_publishers = f"{own} publishers: " + ", ".join(names)
            self.get_logger().warning(f"rejected a command not from the bound controller "
                                      f"({self.commands_foreign} so far; {self.foreign_publishers})")

    def _missed(self) -> None:
        was_tripped = self.watchdog.tripped
        if self.watchdog.miss():
            if not was_tripped:
                self.get_logger().warning(f"watchdog tripped at sample {self.k}: {self.watchdog.consecutive} "
                                          "missed periods, zero torque")
            self.tau = np.zeros(2)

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
            self.side.advance(self.tau, self.k)     # t_k -> t_{k+1}, plant.t = (k + 1) Ts
        except NonFiniteStateError as exc:
            self.pub_truth.publish(truth)
            self._finish(str(exc))
            return
        if self.trace.on:
            self.trace.mark(self.k, 4)              # advanced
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
        if self._delayed:
            self._release_delayed(now)
        if self.lockstep:
            if self._waiting and now - self._t_pub_wall > self.cfg["command_timeout"]:
                self._answered = True
                self._missed()
                self._finish_period()

    # ------------------------------------------------------------------ realtime
    def _start_realtime(self) -> None:
        """Realtime: the samples come from a dedicated thread sleeping to absolute deadlines."""
        if not self.faults.cfg.command_delay:
            self.timer.cancel()                # the executor no longer wakes up every period
        self.clock = RealtimeClock(self.Ts, self._t0_wall, late_tolerance=0.5 * self.Ts)
        self._rt_thread = threading.Thread(target=self._realtime_loop, name="plant-realtime", daemon=True)
        self._rt_thread.start()

    def _realtime_loop(self) -> None:
        clock = self.clock
        set_timer_slack(1)                      # the sleeps end on time, not up to 50 µs late
        if self.cfg["realtime_priority"] > 0:
            set_realtime_priority(self.cfg["realtime_priority"], self.get_logger())
        try:
            sleep_until(self._t0_wall)
            now = time.monotonic()
            self.wake_times.add(now)
            self.lateness.add((now - self._t0_wall) * 1e6)
            self._publish_sample(0)
            self._publish_gyro_after_answer(self._t0_wall)
            while not self.done and self.context.ok():
                sleep_until(clock.deadline())
                now = time.monotonic()
                prev = clock.k
                k, skipped, lateness = clock.tick(now)
                if k > self.n:                  # instants after the last sample are not overruns
                    clock.overruns -= skipped - max(0, self.n - prev - 1 if prev < self.n else 0)
                self.lateness.add(lateness * 1e6)
                self.wake_times.add(now)
                if k <= self.n:                 # wall minus simulated time at the sample [s]
                    self.clock_offset = now - self._t0_wall - k * self.Ts
                self._realtime_tick(min(k, self.n), now)
        except Exception as exc:  # noqa: BLE001 - the run ends with the reason instead of a dead thread
            if not self.done:
                self._finish(f"realtime loop failed: {exc!r}")

    def _realtime_tick(self, k: int, now: float) -> None:
        """Sample k: integrate from the previous sample to t_k = k Ts with ZOH from each command's
        arrival (zoh.zoh_segments), then publish sample k (stamped k Ts)."""
        t_k = k * self.Ts
        with self._lock:
            answered, answer_time = self._answered, self._answer_time
            self._answered = True               # from now on a late answer only counts as stale
            arrivals, self._arrivals = self._arrivals, []
        if not answered or answer_time > t_k:   # no answer to the previous sample before t_k
            self.deadline_misses += 1
        truth = self._truth_message()
        if self.k >= self.n:                    # the last sample has been answered (or timed out)
            if not answered:                    # late: wait for it (bounded), so the final status counts
                self._answer_event.wait(self.cfg["command_timeout"])    # it (stale) like the recorder does
            self.pub_truth.publish(truth)
            self._finish()
            return
        segments, tau, later, self._t_tau, expired = zoh_segments(
            self.plant.t, t_k, self.tau, arrivals, t_tau0=self._t_tau, hold=self._hold)
        self.hold_expired += expired            # the drivers' watchdog cut a stale torque mid-interval
        try:
            advance_segments(self.plant, segments, self.Ts / self.plant.nsub)
        except NonFiniteStateError as exc:
            self.pub_truth.publish(truth)
            self._finish(str(exc))
            return
        self.plant.t = t_k                      # exactly k Ts: the pieces sum to it up to rounding
        if self.trace.on:
            self.trace.mark(self.k, 4)              # advanced (the interval after sample self.k)
        if not answered and self.watchdog.miss():
            tau = np.zeros(2)                   # tripped at t_k: zero torque from t_k on
        self.tau = tau
        if later:                               # arrived after t_k (late wake-up): next interval
            with self._lock:
                self._arrivals[:0] = later
        self.k = k
        self._publish_sample(k)
        self._publish_gyro_after_answer(self._t0_wall + t_k)
        self.pub_truth.publish(truth)           # after the new sample: off the command's critical path
        self._maybe_diagnostics(t_k)

    # ------------------------------------------------------------------ reporting
    def status(self) -> dict:
        return {"sample": self.k, "mode": self.cfg["mode"], "watchdog_trips": self.watchdog.trips,
                "missed_periods": self.watchdog.misses, "deadline_misses": self.deadline_misses,
                "stale_commands": self.stale_commands, **self.gate.counters(),
                **(self.faults.counts if self.faults.cfg.active else {}),
                "command_binding": "hmac" if self.signer else "none",
                "commands_foreign": self.commands_foreign,
                "command_publishers": getattr(self, "foreign_publishers", ""),
                "overruns": self.clock.overruns if self.clock else 0,
                "late_ticks": self.clock.late_ticks if self.clock else 0,
                "torque_hold_expired": self.hold_expired,
                "clock_offset_us": getattr(self, "clock_offset", 0.0) * 1e6,
                # while running (the periodic /diagnostics) from the histograms, at a cost that does
                # not grow with the run; once finished exact
                "latency_us": self.latency.summary(exact=self.done),
                "tick_lateness_us": self.lateness.summary(exact=self.done),
                "finished": self.done, "error": self.error,
                "run_wall_time_s": (time.monotonic() - self._t0_wall) if self.started else 0.0}

    def _maybe_diagnostics(self, t: float, force: bool = False) -> None:
        if not force and t + 1e-9 < self._next_diag:
            return
        self._next_diag = t + self.cfg["diagnostics_period"]
        s = self.status()
        level = "ERROR" if self.error else ("WARN" if self.watchdog.tripped else "OK")
        msg = "finished" if self.done else ("watchdog tripped: zero torque" if self.watchdog.tripped else "running")
        values = {k: v for k, v in s.items() if k not in ("latency_us", "tick_lateness_us")}
        for key in ("latency_us", "tick_lateness_us"):
            for q, v in s[key].items():
                values[f"{key}.{q}"] = v
        lab_status = getattr(self.plant, "status", None)      # the lab rig's amplifier (obm_plant.lab)
        if lab_status is not None:
            for key, v in lab_status().items():
                for j, x in enumerate(v if isinstance(v, list) else [v]):
                    values[f"lab.{key}" + (f".{j + 1}" if isinstance(v, list) else "")] = x
        self.pub_diag.publish(convert.make_diagnostics(self.t_ns, self.get_name(), level,
                                                       self.error or msg, values))

    def destroy_node(self):
        self.done = True                        # stops the realtime thread before the publishers go
        thread = getattr(self, "_rt_thread", None)
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=2.0)
        # undo a realtime start's process-wide changes, for a process that lives on (an in-process graph,
        # a test, a bench): frozen objects are never collected, and the run's rclpy context and its DDS
        # participant (8 threads, its discovery traffic) were among them, one left behind per run
        settings = getattr(self, "_process_settings", None)
        if settings is not None:
            self._process_settings = None
            sys.setswitchinterval(settings[0])
            if settings[1]:
                gc.unfreeze()
        return super().destroy_node()

    def _finish(self, error: str = "") -> None:
        self.done = True
        self.trace.save()
        if self.cfg["lateness_trace"] and self.lateness.n:   # per wake-up: monotonic time [s], lateness [us]
            n = min(self.lateness.n, self.n + 1)
            np.save(self.cfg["lateness_trace"], np.column_stack((self.wake_times.values[:n], self.lateness.values[:n])))
        if self.cfg["latency_trace"]:                        # what latency_us summarises, sample by sample
            np.save(self.cfg["latency_trace"], self.latency.values[:min(self.latency.n, len(self.latency.values))])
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
    from obm_msgs_py.network import closed_by_default
    closed_by_default()                     # LOCALHOST discovery unless the environment says otherwise
    return run_node(PlantNode, argv, finished=_finished, linger=0.5)


if __name__ == "__main__":
    sys.exit(main())
