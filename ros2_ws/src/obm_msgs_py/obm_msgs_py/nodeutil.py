"""Small helpers shared by the OBM nodes: typed parameter declaration, parameter files, executors.

Parameters are declared from a table of :class:`Param` (name, default, description, range or
choices) so every node documents its parameters the same way. Parameter files use the standard
``<node_name>: ros__parameters: {...}`` layout (``/**`` applies to every node).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.parameter import Parameter


class ParameterFileError(ValueError):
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


def declare(node, params: Sequence[Param]) -> dict:
    """Declare every parameter on ``node``; returns {name: value}. Choices are checked here."""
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
    node = None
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
        log_final(node, stop.get("reason", "finished"))
        return int(getattr(node, "exit_code", 0))
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except (ValueError, ParameterException) as exc:
        name = node.get_name() if node is not None else getattr(make_node, "__name__", "node")
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)
