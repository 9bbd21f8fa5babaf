"""One run of the rig graph: :class:`RigGraph` ties the configuration, the nodes (in-process or
child processes), the recorder, the start handshake and the watch loop together."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import rclpy
from rclpy.node import Node

from obm_msgs_py import convert, topics
from obm_msgs_py.command_auth import new_key
from obm_msgs_py.network import closed_by_default
from obm_msgs_py.nodeutil import flush_publishers, make_executor, overrides, spin_until
from obm_msgs_py.qos import subscription_qos
from obm_plant.realtime import CpuLatencyRequest
from obm_plant.scenario import load_scenario

from ..baglog import RUN_RECORD, read_run, run_metrics
from .compose import start_in_process
from .domain import domain_lock
from .handshake import StartHandshake
from .options import GraphOptions, RunFiles, check_options, default_bag_path, node_parameters
from .processes import ProcessControl
from .relay import RECORDER_NODE
from .recording import READER_NODE, make_recorder, open_bag

COMMAND_PAIRING_WAIT = 15.0     # s: the longest the end of a run waits for the recorder's commands
WATCH_PERIOD_S = 0.005          # s: the watch timer's period
STALE_PERIODS = 3               # realtime: the watch timer writes if no sample has ended for this many periods
FLUSH_S = 0.5                   # s: the bag's chunk is closed at least this often (a killed run leaves a readable bag)
FLUSH_SAMPLES = 100             # ... and after this many sample periods if that is sooner (1 kHz: every 0.1 s)


@dataclass
class WatchState:
    """What the watch timer has done so far."""
    start_sent: bool = False            # the start request went to the plant
    during_run_called: bool = False     # the during_run hook was started
    next_flush: float = field(default_factory=lambda: time.monotonic() + FLUSH_S)   # monotonic [s]
    sample_ended: float = float("-inf")  # realtime: the last controller_state heard [monotonic s]
    error: str | None = None            # a node process exited early


class RigGraph(ProcessControl):
    """One run of the graph; ``run()`` returns the metrics recomputed from the bag."""

    def __init__(self, opts: GraphOptions):
        check_options(opts)
        self.opts = opts
        self.scenario = load_scenario(opts.scenario, controller=opts.controller, duration=opts.duration,
                                      base_source=opts.base_source)
        self.files = RunFiles(self.scenario)
        self.scenario_file = self.files.scenario_file
        try:
            self.bag_path = default_bag_path(self.scenario.name, opts.mode) if not opts.bag else \
                Path(opts.bag)
            self.domain_id = opts.domain_id if opts.domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "0"))
            self.node_params = node_parameters(opts, self.scenario_file)
        except BaseException:
            self.files.cleanup()            # no leaked scenario file when the parameters fail
            raise
        self.stop = threading.Event()
        self.nodes: dict[str, Node] = {}
        self.procs: dict[str, subprocess.Popen] = {}
        self.killed: set[str] = set()           # node processes killed on purpose (fault study)
        self.child_priority = 0                 # SCHED_FIFO of the node processes (multi-process; 0: inherit)
        self.kill_counts: dict[str, int] = {}   # kills per node over the run
        self.plant_finished = False
        self.plant_started = False
        # the plant applies only commands tagged with this run's key (obm_msgs_py.command_auth);
        # handed to the plant and the controller at start, never published or set as a parameter
        self.command_key = new_key() if opts.command_binding else None
        self.recorder = None
        self.relay = None                       # the live relay (opts.live_relay)
        self.plant_status: dict = {}
        self.recorder_received: dict[str, int] = {}
        self.bag_write_error: str | None = None
        self.unacknowledged: list[str] = []     # in-process publishers' topics not fully acknowledged at the end
        self.cpu_latency = "off"                # the CPU latency request the run held (CpuLatencyRequest.describe)

    # ------------------------------------------------------------------ run
    def run(self) -> dict:
        try:
            with domain_lock(self.domain_id):       # one rig graph per domain on this machine
                counts = self._run()
        finally:
            self.files.cleanup()            # also when the run raises before or during the spin
        metrics = run_metrics(read_run(self.bag_path))
        metrics["recorded_counts"] = counts
        # per sample topic: messages that reached the recorder but not the file (a write error)
        received = self.recorder_received
        metrics["bag_write_error"] = self.bag_write_error
        metrics["plant_status_heard"] = dict(self.plant_status)
        metrics["messages_received"] = received
        metrics["messages_not_in_bag"] = {
            t: n - metrics["completeness"][t]["recorded"] for t, n in received.items() if t in metrics["completeness"]}
        metrics["bag"] = str(self.bag_path)
        metrics["interrupted"] = self.stop.is_set() and not self.plant_finished
        metrics["unacknowledged_topics"] = self.unacknowledged
        metrics["cpu_latency"] = self.cpu_latency
        return metrics

    def _run(self) -> dict:
        closed_by_default(self.opts.network)
        latency_request = self._hold_cpu_latency()
        try:
            return self._run_nodes()
        finally:
            if latency_request is not None:
                latency_request.close()

    def _run_nodes(self) -> dict:
        old_policy = self._raise_priority()
        ctx = rclpy.Context()
        writer = None
        executor = None
        old_handlers = None
        try:
            rclpy.init(context=ctx, domain_id=self.domain_id)
            old_handlers = self._install_signal_handlers()
            writer = open_bag(self.bag_path, self.scenario)
            if self.opts.bag_free_bytes is not None:
                writer.limit_space(self.opts.bag_free_bytes)
            rec_node = Node(RECORDER_NODE, context=ctx, parameter_overrides=overrides({"use_sim_time": False}))
            if self.opts.live_relay:            # the live view reads the recorder's batches, not the loop's topics
                from rcl_interfaces.msg import ParameterDescriptor

                from .relay import RELAY_PARAMETER, LiveRelay
                self.relay = LiveRelay(rec_node)
                rec_node.declare_parameter(RELAY_PARAMETER, int(self.opts.live_relay),   # obm live --source auto
                                           ParameterDescriptor(read_only=True))
            # the recorder's subscriptions on a node no executor holds: its watch timer takes their messages
            reader_node = Node(READER_NODE, context=ctx, parameter_overrides=overrides({"use_sim_time": False}))
            recorder = make_recorder(reader_node, writer, tap=self.relay.add if self.relay else None)
            self.recorder = recorder                 # during_run hooks may watch the counts
            self._diag_sub = rec_node.create_subscription(
                topics.TOPICS[topics.DIAGNOSTICS].msg_class, topics.DIAGNOSTICS, self._on_diagnostics, 10)
            self.handshake = StartHandshake(rec_node, self.opts.require_subscribers, self.opts.require_publishers)
            done, watch = self._make_watch(rec_node, writer, recorder)
            executor = make_executor(self.opts.executor, ctx)
            executor.add_node(rec_node)
            if self.opts.layout == "single-process":
                self.nodes.update(start_in_process(ctx, executor, self.node_params, self.command_key))
            else:
                self._start_processes()
            wall0 = time.perf_counter()
            self._spin(executor, done, watch)
            wall = time.perf_counter() - wall0
            # drain: the last ground truth and diagnostics, and (bounded) every command the plant took
            t_drain = time.monotonic()
            end = t_drain + (0.3 if self.opts.layout == "single-process" else 1.0)
            while time.monotonic() < end or (not self._commands_at_recorder(recorder)
                                             and time.monotonic() < t_drain + COMMAND_PAIRING_WAIT):
                executor.spin_once(timeout_sec=0.02)
            # in-process nodes: every subscriber (a live view elsewhere too) has every message before the
            # writers go (node processes do this themselves, nodeutil.run_node)
            self.unacknowledged = flush_publishers(self.nodes.values())
            recorder.drain()
            if self.relay is not None:          # the last batch, acknowledged by the views before the node goes
                self.relay.flush()
                self.unacknowledged += flush_publishers([rec_node])
            writer.add_metadata(RUN_RECORD, {"mode": self.opts.mode, "layout": self.opts.layout,
                                             "executor": self.opts.executor, "wall_time_s": repr(wall),
                                             # written after the run (no longer secret): lets any
                                             # analysis tell the controller's commands from foreign ones
                                             "command_key": self.command_key or "",
                                             "cpu_latency": self.cpu_latency,
                                             "interrupted": str(self.stop.is_set() and not self.plant_finished)})
            return recorder.counts
        finally:
            self._stop_processes()
            if writer is not None:
                writer.close()
                self.bag_write_error = writer.write_error
                if self.recorder is not None:
                    self.recorder_received = self.recorder.received
            # off the executor before destroyed: the EventsExecutor's middleware callbacks hold the
            # entities, and a destroyed one it still serves can crash the process (ros2/rclpy#1644)
            if executor is not None:
                for node in self.nodes.values():
                    executor.remove_node(node)
                executor.shutdown()
            for node in self.nodes.values():
                node.destroy_node()
            ctx.try_shutdown()
            self._restore_signal_handlers(old_handlers)
            if old_policy is not None:
                os.sched_setscheduler(0, *old_policy)

    def _hold_cpu_latency(self) -> CpuLatencyRequest | None:
        """The run's CPU wake-up latency request (``cpu_latency_us``; None: none). On a host whose
        idle CPUs halt, each wake-up of a sleeping thread (the plant's sampling thread, the executor
        woken by a sample) waits for the CPU to come back; a target of 0 keeps them polling for the
        run. A refusal (not root) is a warning in realtime (in lockstep only the run's record says
        it): the run goes on with the system's idle states."""
        if self.opts.cpu_latency_us is None:
            return None
        req = CpuLatencyRequest(self.opts.cpu_latency_us)
        self.cpu_latency = req.describe()
        if not req.held and self.opts.mode == "realtime":
            print(f"warning: CPU latency request of {req.target_us} µs refused ({req.reason}); idle CPUs may "
                  f"halt between samples (--cpu-latency off: do not ask)", file=sys.stderr)
        return req

    def _raise_priority(self):
        """Opt-in (``realtime_priority`` > 0, realtime mode): SCHED_FIFO for this thread before the
        context, the executor and the DDS threads exist, so all of them inherit it; the plant's
        sampling thread runs one level higher. Returns the policy to restore. Multi-process: only the
        node processes get it (:func:`~obm_control.graph.processes.child_priority`); this process,
        the recorder's, keeps its policy."""
        prio = int(self.opts.realtime_priority or 0)
        self.child_priority = 0
        if prio <= 0 or self.opts.mode != "realtime":
            return None
        old = (os.sched_getscheduler(0), os.sched_getparam(0))
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(min(prio, 98)))
        except OSError as exc:
            print(f"warning: SCHED_FIFO priority {prio} refused ({exc}); running with the default policy",
                  file=sys.stderr)
            return None
        for vals in (self.node_params["plant_node"],):
            vals.setdefault("realtime_priority", min(prio + 1, 99))
        if self.opts.layout == "multi-process":
            os.sched_setscheduler(0, *old)      # the node processes only (processes.child_priority)
            self.child_priority = min(prio, 98)
            return None
        return old

    def _make_watch(self, rec_node, writer, recorder):
        """Future done when the plant finishes or stop is set; a wall-clock timer checks and flushes.

        The writing (the recorder's takes and writes, the live relay's batch, the bag's chunk flush)
        is the graph's bulk work between samples. In lockstep the timer does it. In realtime it runs
        when the controller's last message of a sample (/obm/controller_state) arrives, so it and the
        live view's work it starts fall just after a sample's command, with the rest of the period to
        finish before the next sample; the timer writes only if no sample has ended for
        :data:`STALE_PERIODS` periods (before the start, a killed controller, the end of the run). On
        the free-running timer the writing fell at a phase to the samples fixed for the run and random
        between runs, in some runs just before a sample, and in one process it holds the plant's
        interpreter. Except in the multi-process layout at periods below the timer's (1 kHz): there
        the timer writes, so that the graph's process, which shares no interpreter with the plant,
        is not woken every period (measured: docs/rig.md).

        (Created before the node joins the executor: rclpy's EventsExecutor does not see timers
        created on a node it already holds.)
        """
        from rclpy.task import Future

        from obm_msgs_py.nodeutil import steady_clock
        done = Future()
        state = WatchState()
        stale_s = STALE_PERIODS * self.scenario.Ts
        # closing a chunk holds the interpreter for its message index and compression, 0.15-0.35 µs a message:
        # at 1 kHz a 0.5 s chunk (4,000 messages) took 0.6-1.4 ms, more than a period
        flush_s = min(FLUSH_S, FLUSH_SAMPLES * self.scenario.Ts)

        def write(now):
            recorder.drain()
            if self.relay is not None:
                self.relay.due(now)
            if now > state.next_flush:
                writer.flush()
                state.next_flush = now + flush_s

        def sample_ended(_data):
            state.sample_ended = now = time.monotonic()
            write(now)

        if self.opts.mode == "realtime" and (self.opts.layout == "single-process"
                                             or self.scenario.Ts >= WATCH_PERIOD_S):
            self._sample_end_sub = rec_node.create_subscription(
                topics.TOPICS[topics.CONTROLLER_STATE].msg_class, topics.CONTROLLER_STATE, sample_ended,
                subscription_qos(topics.CONTROLLER_STATE), raw=True)

        def watch():
            plant = self.nodes.get("plant_node")
            if not state.start_sent and self.handshake.ready(recorder) and \
                    (self.relay is None or self.relay.readers() >= self.opts.live_relay):
                state.start_sent = True
                self.handshake.send()
            if plant is not None:
                self.plant_started, self.plant_finished = plant.started, plant.done
            if self.plant_started and not state.during_run_called and self.opts.during_run is not None:
                state.during_run_called = True
                threading.Thread(target=self.opts.during_run, args=(self,), daemon=True).start()
            now = time.monotonic()
            if now - state.sample_ended > stale_s:
                write(now)
            for name, p in list(self.procs.items()):
                if name == "plant_node" and p.poll() == 0:
                    self.plant_finished = True       # its last diagnostics may still be in flight
                # a killed process, or the one a restart has replaced since the snapshot, is no error
                if p.poll() is not None and not self.plant_finished and name not in self.killed \
                        and self.procs.get(name) is p:
                    state.error = f"{name} exited early with status {p.returncode}"
                    self.stop.set()
            if (self.plant_finished or self.stop.is_set()) and not done.done():
                done.set_result(True)

        self._watch_timer = rec_node.create_timer(WATCH_PERIOD_S, watch, clock=steady_clock())   # short bursts of writing
        self._watch_state = state
        return done, watch

    def _spin(self, executor, done, watch) -> None:
        plant = self.nodes.get("plant_node")
        if plant is not None and self.opts.mode == "lockstep":   # realtime: the plant's own thread ends
            plant.on_finished = watch                             # the run; the watch timer polls it
        spin_until(executor, done)
        if self._watch_state.error is not None:
            raise RuntimeError(self._watch_state.error)

    def _commands_at_recorder(self, recorder) -> bool:
        """The recorder has received as many commands as the plant's final status says it took
        (accepted + rejected), less one per controller kill (SIGKILL can fall between the dying
        controller's sends to the plant and to the recorder). A restarted controller's writer pairs
        with the plant's reader at once but, seen with Fast DDS, with the recorder's reader up to ~6 s
        later; its TRANSIENT_LOCAL history then delivers what it sent (docs/rig.md). True if there
        is nothing to compare (no final plant status, or commands not recorded)."""
        st = self.plant_status
        received = recorder.received
        if st.get("finished") != "true" or topics.JOINT_COMMAND not in received:
            return True
        taken = sum(int(st.get(k, 0)) for k in ("commands_accepted", "commands_rejected_nonfinite",
                                                 "commands_rejected_length"))
        return received[topics.JOINT_COMMAND] + self.kill_counts.get("controller_node", 0) >= taken

    def _on_diagnostics(self, msg) -> None:
        _, statuses = convert.parse_diagnostics(msg)
        for st in statuses:
            if st.name == "plant_node":
                self.plant_status = st.as_dict      # the last one heard, whatever reaches the bag
                self.plant_started = True
                if st.message == "finished" or st.as_dict.get("finished") == "true":
                    self.plant_finished = True

    def _install_signal_handlers(self):
        if threading.current_thread() is not threading.main_thread():
            return None
        handler = lambda signum, frame: self.stop.set()       # noqa: E731
        return {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}

    def _restore_signal_handlers(self, old) -> None:
        for s, h in (old or {}).items():
            signal.signal(s, h)


def run_graph(**kw) -> dict:
    """Keyword form of ``RigGraph(GraphOptions(**kw)).run()``."""
    return RigGraph(GraphOptions(**kw)).run()
