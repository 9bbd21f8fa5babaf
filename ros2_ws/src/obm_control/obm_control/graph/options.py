"""Configuration of one rig-graph run: the options, the allowed values, the effective scenario file
and the node parameters every node (in-process or child process) is started with."""
from __future__ import annotations

import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from obm_msgs_py import topics
from obm_msgs_py.nodeutil import load_parameter_file
from obm_plant.paths import config_dir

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
    realtime_priority: int = 0              # realtime, opt-in: SCHED_FIFO priority of the nodes' threads (0 = off)
    # the CPUs' wake-up latency target [µs] held while the run lasts (Linux PM QoS, /dev/cpu_dma_latency:
    # 0 = idle CPUs poll instead of halting); None: no request, the system's idle states
    cpu_latency_us: int | None = 0
    bag_free_bytes: int | None = None       # fault injection: the bag's disk is full after this many more bytes
    live_relay: int = 0                     # > 0: the recorder relays what it writes to this many live views
    #                                         (obm_control.graph.relay), the run waiting at start for their readers


def check_options(opts: GraphOptions) -> None:
    """One clear ``ValueError`` naming the key and the allowed values."""
    for key, allowed in (("layout", LAYOUTS), ("executor", EXECUTORS), ("mode", MODES)):
        value = getattr(opts, key)
        if value not in allowed:
            raise ValueError(f"{key} {value!r} is unknown; allowed: {', '.join(allowed)}")
    if opts.cpu_latency_us is not None and not (isinstance(opts.cpu_latency_us, int) and opts.cpu_latency_us >= 0):
        raise ValueError(f"cpu_latency_us {opts.cpu_latency_us!r}: an integer >= 0 [µs], or None (no request)")


def default_bag_path(scenario_name: str, mode: str) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{scenario_name}-{mode}-{stamp}-{os.getpid()}.mcap"


class RunFiles:
    """The run's temporary directory: the effective scenario (the scenario with command-line
    overrides, read by every node and process) and the child processes' parameter files.
    ``cleanup()`` removes all of it; it is safe to call more than once."""

    def __init__(self, scenario) -> None:
        self.directory = Path(tempfile.mkdtemp(prefix="obm-run-"))
        self.scenario_file = self.directory / "scenario.yaml"
        try:
            with open(self.scenario_file, "w") as fh:
                yaml.safe_dump(scenario.to_dict(), fh, sort_keys=False)
        except BaseException:
            self.cleanup()
            raise

    def params_file(self, node_name: str, values: dict) -> Path:
        """A ROS parameter file (``ros__parameters`` layout) holding ``values`` for ``node_name``."""
        path = self.directory / f"{node_name}.params.yaml"
        with open(path, "w") as fh:
            yaml.safe_dump({"/**": {"ros__parameters": dict(values)}}, fh, sort_keys=False)
        return path

    def cleanup(self) -> None:
        shutil.rmtree(self.directory, ignore_errors=True)


def node_parameters(opts: GraphOptions, scenario_file: Path) -> dict:
    """{node_name: {param: value}}: the parameter file, the run's scenario and mode, the overrides."""
    pfile = opts.params_file or (config_dir() / "nodes" / "rig.yaml")
    lockstep = opts.mode == "lockstep"
    out = {}
    for name in NODE_MODULES:
        vals = load_parameter_file(pfile, name) if Path(pfile).is_file() or opts.params_file else {}
        vals["scenario"] = str(scenario_file)
        if name != "plant_node":        # no node reads the ROS clock (stamps carry k Ts): no /clock
            vals["use_sim_time"] = False  # subscription, hence no deserialisation and callback per sample
        out[name] = vals
    # the plant starts when run() has seen every publisher matched (handshake.StartHandshake.ready)
    # and sample 0 waits until the plant's writers have paired with the controller's, the estimator's
    # and the recorder's subscriptions (else, on a loaded machine, sample 0 can reach none of them)
    matched = {topics.JOINT_STATES: 2, topics.GYRO: 2, topics.GROUND_TRUTH: 1}
    for t, n in opts.require_subscribers.items():      # extra subscribers the run waits for (a live view)
        if t in matched or t == topics.DIAGNOSTICS:    # on the plant's own writers
            matched[t] = max(matched.get(t, 0), int(n))
    out["plant_node"].update(mode=opts.mode, autostart=False,
                             require_matched=[f"{t}:{n}" for t, n in matched.items()])
    if opts.command_timeout is not None:
        out["plant_node"]["command_timeout"] = float(opts.command_timeout)
    # a controller (re)started mid-run answers only once its writers have paired with the plant's
    # and the recorder's subscriptions (require_matched: the graph count of require_subscribers can
    # run ahead of the pairing, and what is published in between never reaches the recorder)
    outputs = [f"{topics.JOINT_COMMAND}:2", f"{topics.REFERENCE}:1", f"{topics.CONTROLLER_STATE}:1"]
    out["controller_node"].update(lockstep=lockstep, require_subscribers=list(outputs), require_matched=list(outputs))
    for name, vals in opts.node_params.items():
        out.setdefault(name, {}).update(vals)
    return out
