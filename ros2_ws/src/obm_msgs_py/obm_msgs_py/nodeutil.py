"""Small helpers shared by the OBM nodes: typed parameter declaration, parameter files, executors.

Parameters are declared from a table of :class:`Param` (name, default, description, range or
choices) so every node documents its parameters the same way. Parameter files use the standard
``<node_name>: ros__parameters: {...}`` layout (``/**`` applies to every node).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.parameter import Parameter
from .errors import UserError


class ParameterFileError(UserError, ValueError):
    """A malformed node parameter file (message names the file and the problem)."""


@dataclass(frozen=True)
class Param:
    name: str
    default: Any
    description: str
    lo: float | None = None
    hi: float | None = None
    choices: Sequence[str] | None = None
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(name=self.name, description=self.description, read_only=self.read_only)
        if self.choices:
            d.additional_constraints = "one of: " + ", ".join(repr(c) if c == "" else c for c in self.choices)
        if self.lo is not None and isinstance(self.default, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(self.lo), to_value=float(self.hi), step=0.0)]
        elif self.lo is not None and isinstance(self.default, int) and not isinstance(self.default, bool):
            d.integer_range = [IntegerRange(from_value=int(self.lo), to_value=int(self.hi), step=1)]
        return d


#: parameters every rclpy node has besides its own table (a parameter file may set them)
ROS_NODE_PARAMS = (Param("use_sim_time", False, "follow /clock (the ROS time source)"),
                   Param("start_type_description_service", True, "offer the type description service (start-up)"))


def read_only(params: Sequence[Param], *, writable: Sequence[str] = ()) -> tuple:
    """The table with every parameter except ``writable`` declared read-only (for nodes that read
    their parameters once, at start-up: a runtime change would be accepted and then ignored)."""
    return tuple(p if p.name in writable else dataclasses.replace(p, read_only=True) for p in params)


def declare(node, params: Sequence[Param]) -> dict:
    """Declare every parameter on ``node``; returns {name: value}. Choices are checked here, and an
    override (parameter file, ``--ros-args -p``) naming no parameter of the table is an error
    instead of being ignored."""
    known = {p.name for p in params} | {p.name for p in ROS_NODE_PARAMS}
    unknown = sorted(set(getattr(node, "_parameter_overrides", {}) or {}) - known)
    if unknown:
        raise ParameterFileError(f"parameter {node.get_name()}.{unknown[0]} is unknown; allowed: "
                                 + ", ".join(p.name for p in params))
    values = {}
    for p in params:
        value = node.declare_parameter(p.name, p.default, p.descriptor()).value
        if p.choices and value not in p.choices:
            allowed = ", ".join(repr(c) if c == "" else c for c in p.choices)
            raise ParameterFileError(f"parameter {node.get_name()}.{p.name} = {value!r}; allowed: {allowed}")
        values[p.name] = value
    return values


def load_parameter_file(path: str | Path, node_name: str) -> dict:
    """Parameters for ``node_name`` from a ``ros__parameters`` YAML file (``/**`` entries merged first)."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ParameterFileError(f"parameter file {path} does not exist") from None
    except yaml.YAMLError as exc:
        raise ParameterFileError(f"parameter file {path} is not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ParameterFileError(f"parameter file {path}: expected '<node>: ros__parameters: {{...}}' at top level")
    out: dict = {}
    for key in ("/**", node_name, "/" + node_name):
        block = data.get(key)
        if block is None:
            continue
        if not isinstance(block, dict) or not isinstance(block.get("ros__parameters"), dict):
            raise ParameterFileError(f"parameter file {path}: '{key}' must contain a 'ros__parameters' mapping")
        out.update(_flatten(block["ros__parameters"]))
    return out


def params_model(node_name: str, params: Sequence[Param]):
    """A pydantic model of a node's ``ros__parameters`` block built from its :class:`Param` table
    (types from the defaults, ranges from lo/hi, choices as a Literal); dotted names are nested
    mappings in the file (``controller: {type: ...}``)."""
    from typing import Annotated, Literal

    from pydantic import BeforeValidator, Field, create_model

    from .validation import StrictModel
    tree: dict = {}
    for p in params:
        parts = p.name.split(".")
        node = tree
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = p

    def build(name, branch):
        fields = {}
        for key, item in branch.items():
            if isinstance(item, dict):
                sub = build(f"{name}_{key}", item)
                fields[key] = (sub, sub())
                continue
            d = item.default
            if item.choices:
                ann = Literal[tuple(item.choices)]
            elif isinstance(d, bool):
                ann = bool
            elif isinstance(d, int):
                ann = Annotated[int, Field(ge=item.lo, le=item.hi)] if item.lo is not None else int
            elif isinstance(d, float):     # ROS parameters are typed: 1 is an INTEGER, not a DOUBLE
                ann = Annotated[float, BeforeValidator(_double), Field(ge=item.lo, le=item.hi)] \
                    if item.lo is not None else Annotated[float, BeforeValidator(_double)]
            elif isinstance(d, (list, tuple)):
                ann = list[type(d[0]) if d else str]
            else:
                ann = str
            fields[key] = (ann, d)
        return create_model(name, __base__=StrictModel, **fields)

    return build(f"{node_name}_parameters", tree)


def _double(v):
    if isinstance(v, int) and not isinstance(v, bool):
        raise ValueError(f"{v} is an integer; write {v}.0 (ROS parameters are typed: this one is a double)")
    return v


def validate_parameter_file(path: str | Path, tables: dict) -> dict:
    """Validate a whole ``ros__parameters`` file against the nodes' :class:`Param` tables
    ({node_name: params}); returns the parsed file. Any problem is one :class:`ParameterFileError`
    line naming the full key path and the allowed values."""
    from pydantic import create_model

    from .validation import FileFormatError, StrictModel, load_structured_text, read_text, validate
    path = Path(path)
    try:
        data = load_structured_text(read_text(path, "parameter file"), f"parameter file {path}")
    except FileFormatError as exc:
        raise ParameterFileError(str(exc)) from None
    tables = {name: (*params, *ROS_NODE_PARAMS) for name, params in tables.items()}
    every = [p for params in tables.values() for p in params]
    common = {p.name: p for p in every if all(p.name in {q.name for q in t} for t in tables.values())}
    blocks = {"/**": list(common.values())} | dict(tables)
    fields = {}
    for name, params in blocks.items():
        block = create_model(f"{name.strip('/*') or 'all'}_block", __base__=StrictModel,
                             ros__parameters=(params_model(name.strip("/*") or "all", params), ...))
        fields[name] = (block | None, None)
    model = create_model("ParameterFile", __base__=StrictModel, **fields)
    if isinstance(data, dict):
        data = {k.lstrip("/") if k.lstrip("/") in tables else k: _nested_parameters(v) for k, v in data.items()}
    validate(model, data, f"parameter file {path}", ParameterFileError)
    return data


def _nested_parameters(block):
    """``controller.type: x`` and ``controller: {type: x}`` are the same ROS parameter: nest the
    dotted names of a ``ros__parameters`` block so the schema sees one layout."""
    if not isinstance(block, dict) or not isinstance(block.get("ros__parameters"), dict):
        return block
    nested: dict = {}
    for name, value in _flatten(block["ros__parameters"]).items():
        node = nested
        *parents, leaf = str(name).split(".")
        for part in parents:
            nxt = node.setdefault(part, {})
            node = nxt if isinstance(nxt, dict) else {}
        node[leaf] = value
    return {**block, "ros__parameters": nested}


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def overrides(values: dict) -> list[Parameter]:
    """``parameter_overrides`` for a Node from a {name: value} mapping."""
    return [Parameter(k, value=v) for k, v in values.items()]


def make_executor(kind: str, context):
    """'events' (rclpy.experimental.EventsExecutor), 'single' or 'multi' threaded executor."""
    import rclpy.executors
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == "single":
        return rclpy.executors.SingleThreadedExecutor(context=context)
    if kind == "multi":
        return rclpy.executors.MultiThreadedExecutor(num_threads=2, context=context)
    raise ValueError(f"executor {kind!r} is unknown; allowed: events, single, multi")


def steady_clock():
    """A wall-clock (steady) ROS clock for timers that must not follow /clock."""
    from rclpy.clock import Clock, ClockType
    return Clock(clock_type=ClockType.STEADY_TIME)


def spin_until(executor, done=None, period: float = 1.0) -> None:
    """Spin until the rclpy Future ``done`` completes (never, if None) or the context shuts down.

    rclpy 7.1.6's EventsExecutor never returns from ``spin()`` / ``spin_until_future_complete``
    without a timeout and serves nothing while stuck, so this loops over finite waits.
    """
    from rclpy.task import Future
    fut = done if done is not None else Future()
    context = executor.context
    while context.ok() and not fut.done():
        executor.spin_until_future_complete(fut, timeout_sec=period)


ACK_TIMEOUT = 3.0      # s: at most this long a node's end waits for its subscribers' acknowledgements


def flush_publishers(nodes, timeout: float = ACK_TIMEOUT) -> list[str]:
    """Wait until every subscriber matched with a reliable publisher of ``nodes`` has acknowledged
    everything published (``wait_for_all_acked``), at most ``timeout`` s for all of them together;
    returns the topics still unacknowledged, sorted, each once (empty: every subscriber has every message).

    A node must not be destroyed before this: a reliable reader that lost messages in transit (a
    starved process whose receive queue overflowed) gets them again only from its writer, on the
    writer's next heartbeat, and a destroyed writer takes the repair with it (under load the live
    view lost the last seconds of a lockstep run this way). Readers acknowledge on the writer's
    heartbeat, every 50 ms with obm's middleware profile (:mod:`obm_msgs_py.middleware`; Fast DDS's
    own 3 s made this wait ~2 s per run). A reader that died without leaving the graph never
    acknowledges: the shared deadline bounds the wait."""
    import time

    from rclpy.duration import Duration
    from rclpy.qos import ReliabilityPolicy
    deadline = time.monotonic() + timeout
    late = []
    for node in nodes:
        for pub in list(node.publishers):
            if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE or pub.get_subscription_count() == 0:
                continue
            left = max(0.0, deadline - time.monotonic())
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                late.append(pub.topic_name)
    return sorted(set(late))


INPUTS_MATCHED = "inputs_matched"     # the service each loop node offers, ~/inputs_matched (std_srvs/Trigger)


def add_inputs_matched_service(node, subscriptions) -> None:
    """``~/inputs_matched`` (std_srvs/srv/Trigger) on ``node``: success once every one of
    ``subscriptions`` has paired with at least one publisher, seen from the reader's side
    (``get_publisher_count``); the message lists the counts.

    The reader's side is what a start handshake needs to ask for: a writer that has paired with a
    reader (its ``get_subscription_count``, the plant's ``require_matched``) sends to it, but a VOLATILE
    reader that has not yet paired with that writer can drop the sample and, after its own pairing, not
    ask for it (the likely cause, inferred, of what a clean clone showed once: a multi-process lockstep
    controller never got sample 0 and the plant waited its whole command timeout for the answer)."""
    from std_srvs.srv import Trigger

    def answer(_request, response):
        counts = {sub.topic_name: sub.get_publisher_count() for sub in subscriptions}
        response.success = all(n >= 1 for n in counts.values())
        response.message = ", ".join(f"{t}: {n}" for t, n in counts.items())
        return response
    node.create_service(Trigger, f"~/{INPUTS_MATCHED}", answer)


def log_final(node, how: str = "finished") -> None:
    """Log the node's last line once: ``<how>: <node.summary()>`` (samples, misses, ...) at INFO."""
    if getattr(node, "_final_logged", False):
        return
    node._final_logged = True
    summary = getattr(node, "summary", None)
    node.get_logger().info(f"{how}: {summary()}" if summary else how)


def run_node(make_node, argv=None, *, finished=None, linger: float = 0.0) -> int:
    """The ``main()`` of a node: init, build, spin until ``finished(node)`` (a Future) completes or
    SIGINT/SIGTERM arrives, then finish the work and shut down cleanly.

    On a signal the node's ``on_stop(reason)`` runs (the plant publishes its final diagnostics), the
    executor serves ``linger`` more seconds so the last messages go out, and the final log line
    (:func:`log_final`) says why the node stopped; the exit status is 0, with no traceback. rclpy's
    own signal handlers are not installed: they would shut the context down before that work.
    A bad scenario or parameter at start-up (ValueError, rclpy ParameterException) is reported in
    one line on stderr with exit status 2; ``node.exit_code`` (default 0) is returned otherwise.
    """
    import signal
    import sys

    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    from rclpy.task import Future

    stop: dict = {}

    def on_signal(signum, _frame):
        stop.setdefault("reason", f"stopped by {signal.Signals(signum).name}")

    rclpy.init(args=argv if argv is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = executor = None
    try:
        node = make_node()
        executor = make_executor("events", node.context)
        executor.add_node(node)
        done = finished(node) if finished else Future()
        # finite waits: the Python signal handler runs between them
        while node.context.ok() and not done.done() and not stop:
            executor.spin_until_future_complete(done, timeout_sec=0.1)
        if stop and hasattr(node, "on_stop"):
            node.on_stop(stop["reason"])
        if linger > 0 and node.context.ok():            # let the last messages go out
            executor.spin_until_future_complete(Future(), timeout_sec=linger)
        if node.context.ok():                           # every subscriber has every message
            late = flush_publishers([node])
            if late:
                node.get_logger().warning(f"subscribers did not acknowledge every message within "
                                          f"{ACK_TIMEOUT:g} s on {', '.join(late)}")
        log_final(node, stop.get("reason", "finished"))
        return int(getattr(node, "exit_code", 0))
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except (ValueError, ParameterException) as exc:
        name = node.get_name() if node is not None else getattr(make_node, "__name__", "node")
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    finally:
        if executor is not None:           # off the executor before destroyed (as graph.run)
            executor.remove_node(node)
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)
