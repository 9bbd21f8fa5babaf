"""Start the ROS 2 rig graph (plant, estimator, controller, recorder), run a scenario, record a bag.

Layouts: ``single-process`` (all nodes in this process, one executor, one rclpy Context) or
``multi-process`` (one process per node started from Python, the recorder here). The run ends when
the plant reports 'finished' (or on SIGINT/SIGTERM, or ``stop`` set); the bag is finalised in every
case, and the metrics are recomputed from the bag (:mod:`obm_control.baglog`), so the figures printed
are those any later analysis of the bag gives.
"""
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
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node

from obm_msgs_py import convert, topics
from obm_msgs_py.bag import BagRecorder, BagWriter
from obm_msgs_py.command_auth import KEY_ENV, new_key
from obm_msgs_py.network import closed_by_default
from obm_msgs_py.nodeutil import load_parameter_file, make_executor, overrides, spin_until
from obm_plant.paths import config_dir

from .baglog import RIG_ATTACHMENT, RUN_RECORD, SCENARIO_RECORD, read_run, run_metrics, scenario_metadata
from .scenario import load_scenario

LAYOUTS = ("single-process", "multi-process")
EXECUTORS = ("events", "single", "multi")
MODES = ("lockstep", "realtime")
NODE_MODULES = {"plant_node": "obm_plant.plant_node", "estimator_node": "obm_estimation.estimator_node",
                "controller_node": "obm_control.controller_node"}


@dataclass
class GraphOptions:
    scenario: str | None = None
    mode: str = "lockstep"
    duration: float | None = None
    controller: str | None = None
    base_source: str | None = None
    bag: str | None = None
    layout: str = "single-process"
    executor: str = "events"
    domain_id: int | None = None
    params_file: str | None = None          # node parameter file (config/nodes/rig.yaml by default)
    node_params: dict = field(default_factory=dict)   # {node_name: {param: value}} overrides
    command_timeout: float | None = None     # plant's lockstep command timeout [s] (None: parameter file)
    during_run: object = None               # callable(graph) called once the plant has started
    network: str | None = None              # discovery: None (LOCALHOST unless the environment says), 'subnet'
    # extra start conditions, {topic: count}: e.g. an external monitor must be attached before sample 0
    require_subscribers: dict = field(default_factory=dict)
    require_publishers: dict = field(default_factory=dict)
    command_binding: bool = True            # False: the plant takes any command (only to show the attack)
    realtime_priority: int = 0              # realtime, opt-in: SCHED_FIFO priority of the rig's threads (0 = off)


class RigGraph:
    """One run of the graph; ``run()`` returns the metrics recomputed from the bag."""

    def __init__(self, opts: GraphOptions):
        if opts.layout not in LAYOUTS:
            raise ValueError(f"layout {opts.layout!r} is unknown; allowed: {', '.join(LAYOUTS)}")
        if opts.executor not in EXECUTORS:
            raise ValueError(f"executor {opts.executor!r} is unknown; allowed: {', '.join(EXECUTORS)}")
        if opts.mode not in MODES:
            raise ValueError(f"mode {opts.mode!r} is unknown; allowed: {', '.join(MODES)}")
        self.opts = opts
        self.scenario = load_scenario(opts.scenario, controller=opts.controller, duration=opts.duration,
                                      base_source=opts.base_source)
        self.scenario_file = self._write_effective_scenario()
        self.bag_path = Path(opts.bag) if opts.bag else self._default_bag_path()
        self.domain_id = opts.domain_id if opts.domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "0"))
        self.stop = threading.Event()
        self.node_params = self._node_parameters()
        self.nodes: dict[str, Node] = {}
        self.procs: dict[str, subprocess.Popen] = {}
        self.killed: set[str] = set()           # node processes killed on purpose (fault study)
        self.plant_finished = False
        self.plant_started = False
        # the plant applies only commands tagged with this run's key (obm_msgs_py.command_auth);
        # handed to the plant and the controller at start, never published or set as a parameter
        self.command_key = new_key() if opts.command_binding else None

    # ------------------------------------------------------------------ configuration
    def _default_bag_path(self) -> Path:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        return Path("runs") / f"{self.scenario.name}-{self.opts.mode}-{stamp}-{os.getpid()}.mcap"

    def _write_effective_scenario(self) -> Path:
        """The scenario with command-line overrides, as a file every node (and process) reads."""
        import tempfile
        import yaml
        fd, path = tempfile.mkstemp(prefix="obm-scenario-", suffix=".yaml")
        with os.fdopen(fd, "w") as fh:
            yaml.safe_dump(self.scenario.to_dict(), fh, sort_keys=False)
        return Path(path)

    def _node_parameters(self) -> dict:
        pfile = self.opts.params_file or (config_dir() / "nodes" / "rig.yaml")
        lockstep = self.opts.mode == "lockstep"
        out = {}
        for name in NODE_MODULES:
            vals = load_parameter_file(pfile, name) if Path(pfile).is_file() or self.opts.params_file else {}
            vals["scenario"] = str(self.scenario_file)
            if name != "plant_node":
                vals["use_sim_time"] = True
            out[name] = vals
        # the plant starts when run() has seen every publisher matched (_everyone_ready)
        out["plant_node"].update(mode=self.opts.mode, autostart=False)
        if self.opts.command_timeout is not None:
            out["plant_node"]["command_timeout"] = float(self.opts.command_timeout)
        out["controller_node"].update(lockstep=lockstep)
        for name, vals in self.opts.node_params.items():
            out.setdefault(name, {}).update(vals)
        return out

    # ------------------------------------------------------------------ run
    def run(self) -> dict:
        closed_by_default(self.opts.network)
        old_policy = self._raise_priority()
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=self.domain_id)
        writer = None
        executor = None
        old_handlers = self._install_signal_handlers()
        wall0 = time.perf_counter()
        try:
            self.bag_path.parent.mkdir(parents=True, exist_ok=True)
            writer = BagWriter(self.bag_path, metadata=None)
            writer.add_metadata(SCENARIO_RECORD, scenario_metadata(self.scenario))
            writer.add_attachment(RIG_ATTACHMENT, (config_dir() / "rig.yaml").read_bytes(), "application/yaml")
            self._attach_designs(writer)
            rec_node = Node("recorder", context=ctx, parameter_overrides=overrides({"use_sim_time": True}))
            # deferred: callbacks only queue bytes; the watch timer writes them between control samples
            recorder = BagRecorder(rec_node, topics.RECORDED_TOPICS, writer, canonicalize=True, deferred=True)
            self.recorder = recorder                 # during_run hooks may watch the counts
            self._diag_sub = rec_node.create_subscription(
                topics.TOPICS[topics.DIAGNOSTICS].msg_class, topics.DIAGNOSTICS, self._on_diagnostics, 10)
            self._start_client = rec_node.create_client(SetParameters, "/plant_node/set_parameters")
            self._start_client_node = rec_node
            done, watch = self._make_watch(rec_node, writer, recorder)
            executor = make_executor(self.opts.executor, ctx)
            executor.add_node(rec_node)
            if self.opts.layout == "single-process":
                self._start_in_process(ctx, executor)
            else:
                self._start_processes()
            wall0 = time.perf_counter()
            self._spin(executor, done, watch)
            wall = time.perf_counter() - wall0
            end = time.monotonic() + (0.3 if self.opts.layout == "single-process" else 1.0)
            while time.monotonic() < end:            # drain: last ground truth and diagnostics
                executor.spin_once(timeout_sec=0.02)
            recorder.drain()
            writer.add_metadata(RUN_RECORD, {"mode": self.opts.mode, "layout": self.opts.layout,
                                             "executor": self.opts.executor, "wall_time_s": repr(wall),
                                             # written after the run (no longer secret): lets any
                                             # analysis tell the controller's commands from foreign ones
                                             "command_key": self.command_key or "",
                                             "interrupted": str(self.stop.is_set() and not self.plant_finished)})
            counts = recorder.counts
        finally:
            self._stop_processes()
            if writer is not None:
                writer.close()
            for node in self.nodes.values():
                node.destroy_node()
            if executor is not None:
                executor.shutdown()
            ctx.try_shutdown()
            self._restore_signal_handlers(old_handlers)
            if old_policy is not None:
                os.sched_setscheduler(0, *old_policy)
            self.scenario_file.unlink(missing_ok=True)
        metrics = run_metrics(read_run(self.bag_path))
        metrics["recorded_counts"] = counts
        metrics["bag"] = str(self.bag_path)
        metrics["interrupted"] = self.stop.is_set() and not self.plant_finished
        return metrics

    def _raise_priority(self):
        """Opt-in (``realtime_priority`` > 0, realtime mode): SCHED_FIFO for this thread before the
        context, the executor, the DDS threads and the node processes exist, so all of them inherit
        it; the plant's sampling thread runs one level higher. Returns the policy to restore."""
        prio = int(self.opts.realtime_priority or 0)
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
        return old

    def _attach_designs(self, writer) -> None:
        """Every design file (a swap during the run may use any), and the scenario's own design file."""
        directory = config_dir() / "controllers"
        for f in sorted(directory.glob("*.json")) if directory.is_dir() else []:
            writer.add_attachment(f"config/controllers/{f.name}", f.read_bytes(), "application/json")
        design = self.scenario.controller.get("design")
        if design and Path(design).is_file():
            writer.add_attachment(f"design/{Path(design).name}", Path(design).read_bytes(), "application/json")

    def _start_in_process(self, ctx, executor) -> None:
        from obm_estimation.estimator_node import EstimatorNode
        from obm_plant.plant_node import PlantNode

        from .controller_node import ControllerNode
        classes = {"estimator_node": EstimatorNode, "controller_node": ControllerNode, "plant_node": PlantNode}
        for name, cls in classes.items():
            key = {"command_key": self.command_key} if name != "estimator_node" else {}
            node = cls(context=ctx, parameter_overrides=overrides(self.node_params[name]), **key)
            self.nodes[name] = node
            executor.add_node(node)

    def _start_processes(self) -> None:
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id))
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        env.setdefault("OBM_CONFIG_DIR", str(config_dir()))
        self._child_env = env
        for name in ("estimator_node", "controller_node", "plant_node"):
            self.start_process(name)

    def start_process(self, name: str, env: dict | None = None) -> subprocess.Popen:
        """Start (or restart: the rebind handshake) node ``name`` as a child process; only the plant
        and the controller receive the run's command key."""
        env = dict(self._child_env if env is None else env)
        env.pop(KEY_ENV, None)
        if name in ("plant_node", "controller_node") and self.command_key:
            env[KEY_ENV] = self.command_key
        args = [sys.executable, "-m", NODE_MODULES[name], "--ros-args"]
        for k, v in self.node_params[name].items():
            args += ["-p", f"{k}:={_ros_arg(v)}"]
        self.procs[name] = subprocess.Popen(args, env=env, stdin=subprocess.DEVNULL)
        return self.procs[name]

    def kill_process(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Fault injection: kill node process ``name`` (multi-process layout); the run goes on."""
        self.killed.add(name)
        self.procs[name].send_signal(sig)
        self.procs[name].wait()

    def restart_process(self, name: str) -> subprocess.Popen:
        """Restart a killed node process; the plant and the controller get the run's key again (the
        rebind handshake: a process the graph did not start is never bound)."""
        p = self.start_process(name)
        self.killed.discard(name)
        return p

    def _make_watch(self, rec_node, writer, recorder):
        """Future done when the plant finishes or stop is set; a wall-clock timer checks and flushes.

        (Created before the node joins the executor: rclpy's EventsExecutor does not see timers
        created on a node it already holds.)
        """
        from rclpy.task import Future

        from obm_msgs_py.nodeutil import steady_clock
        done = Future()
        state = {"called": False, "next_flush": time.monotonic() + 0.5}

        def watch():
            plant = self.nodes.get("plant_node")
            if not state.get("start_sent") and self._everyone_ready(recorder):
                state["start_sent"] = True
                self._send_start()
            if plant is not None:
                self.plant_started, self.plant_finished = plant.started, plant.done
            if self.plant_started and not state["called"] and self.opts.during_run is not None:
                state["called"] = True
                threading.Thread(target=self.opts.during_run, args=(self,), daemon=True).start()
            recorder.drain()
            if time.monotonic() > state["next_flush"]:      # a killed run still leaves a readable bag
                writer.flush()
                state["next_flush"] = time.monotonic() + 0.5
            for name, p in list(self.procs.items()):
                if name == "plant_node" and p.poll() == 0:
                    self.plant_finished = True       # its last diagnostics may still be in flight
                if p.poll() is not None and not self.plant_finished and name not in self.killed:
                    state["error"] = f"{name} exited early with status {p.returncode}"
                    self.stop.set()
            if (self.plant_finished or self.stop.is_set()) and not done.done():
                done.set_result(True)

        self._watch_timer = rec_node.create_timer(0.005, watch, clock=steady_clock())   # short bursts of writing
        self._watch_state = state
        return done, watch

    def _everyone_ready(self, recorder) -> bool:
        """The recorder has matched a publisher on every topic (3 on /diagnostics) and the plant is up."""
        need = {name: 1 for name in topics.RECORDED_TOPICS}
        need[topics.DIAGNOSTICS] = 3
        counts = recorder.publisher_counts()
        node = self._start_client_node
        return (all(counts.get(k, 0) >= v for k, v in need.items()) and self._start_client.service_is_ready()
                and all(node.count_subscribers(t) >= n for t, n in self.opts.require_subscribers.items())
                and all(node.count_publishers(t) >= n for t, n in self.opts.require_publishers.items()))

    def _send_start(self) -> None:
        from rclpy.parameter import Parameter
        req = SetParameters.Request()
        req.parameters = [Parameter("start", value=True).to_parameter_msg()]
        self._start_future = self._start_client.call_async(req)

    def _spin(self, executor, done, watch) -> None:
        plant = self.nodes.get("plant_node")
        if plant is not None and self.opts.mode == "lockstep":   # realtime: the plant's own thread ends
            plant.on_finished = watch                             # the run; the watch timer polls it
        spin_until(executor, done)
        if "error" in self._watch_state:
            raise RuntimeError(self._watch_state["error"])

    def _on_diagnostics(self, msg) -> None:
        _, statuses = convert.parse_diagnostics(msg)
        for st in statuses:
            if st.name == "plant_node":
                self.plant_started = True
                if st.message == "finished" or st.as_dict.get("finished") == "true":
                    self.plant_finished = True

    def _stop_processes(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 5.0
        for p in self.procs.values():
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    def _install_signal_handlers(self):
        if threading.current_thread() is not threading.main_thread():
            return None
        handler = lambda signum, frame: self.stop.set()       # noqa: E731
        return {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}

    def _restore_signal_handlers(self, old) -> None:
        for s, h in (old or {}).items():
            signal.signal(s, h)


def _ros_arg(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(f"'{x}'" if isinstance(x, str) else str(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def run_graph(**kw) -> dict:
    """Keyword form of ``RigGraph(GraphOptions(**kw)).run()``."""
    return RigGraph(GraphOptions(**kw)).run()
