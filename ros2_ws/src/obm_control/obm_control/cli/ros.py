"""rclpy plumbing of the graph verbs: one short-lived hidden node, discovery waits with timeouts.

The node joins the domain the rig uses (``--domain-id`` or ``ROS_DOMAIN_ID``) with the rig's
discovery setting (``ROS_AUTOMATIC_DISCOVERY_RANGE``, LOCALHOST unless the environment says
otherwise). Its name starts with ``_`` so it is hidden, as ros2cli's own nodes are. The verbs spin a
SingleThreadedExecutor in short finite waits (see docs/rig.md for the EventsExecutor's quirks).
"""
from __future__ import annotations

import os
import signal
import threading
import time
from contextlib import contextmanager

from obm_msgs_py.errors import UsageError

DEFAULT_TIMEOUT = 5.0

# Ctrl-C while a verb holds a node only sets this flag; the verbs' loops look at it between rclpy
# calls, so the node and the context are shut down by normal code. (In one fresh-clone CI run
# `topic echo` twice did not exit within 60 s of SIGINT; a KeyboardInterrupt raised anywhere inside
# rclpy's executor is the suspect, not confirmed.)
_INTERRUPTED = threading.Event()


def interrupted() -> bool:
    """True once SIGINT arrived while :func:`cli_node` is active."""
    return _INTERRUPTED.is_set()


def check_interrupt() -> None:
    """Raise KeyboardInterrupt (at a safe point, outside rclpy) if SIGINT arrived."""
    if _INTERRUPTED.is_set():
        raise KeyboardInterrupt


def add_ros_arguments(parser, *, timeout: float = DEFAULT_TIMEOUT) -> None:
    parser.add_argument("--domain-id", type=int, metavar="N", help="ROS_DOMAIN_ID (default: the environment's)")
    parser.add_argument("--timeout", type=float, default=timeout, metavar="S",
                        help=f"discovery / answer timeout [s] (default {timeout:g})")


def domain_id(value: int | None) -> int:
    if value is not None:
        return value
    try:
        return int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    except ValueError:
        raise UsageError(f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']!r} is not an integer") from None


@contextmanager
def cli_node(args, name: str = "obm_cli"):
    """(node, executor) in an own Context on the graph's domain; everything shut down on exit."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    ctx = rclpy.Context()
    # no rclpy signal handlers: Ctrl-C sets a flag the verbs check between rclpy calls
    rclpy.init(context=ctx, domain_id=domain_id(getattr(args, "domain_id", None)),
               signal_handler_options=SignalHandlerOptions.NO)
    node = executor = old_handler = None
    _INTERRUPTED.clear()
    if threading.current_thread() is threading.main_thread():
        old_handler = signal.signal(signal.SIGINT, lambda signum, frame: _INTERRUPTED.set())
    try:
        node = rclpy.create_node(f"_{name}_{os.getpid()}", context=ctx, start_parameter_services=False)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        yield node, executor
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        ctx.try_shutdown()
        if old_handler is not None:
            signal.signal(signal.SIGINT, old_handler)


def wait_for(predicate, timeout: float, period: float = 0.05, executor=None):
    """Poll ``predicate()`` (spinning ``executor`` if given) until it returns a truthy value or
    ``timeout`` passes; returns the last value."""
    deadline = time.monotonic() + timeout
    while True:
        check_interrupt()
        value = predicate()
        if value or time.monotonic() >= deadline:
            return value
        if executor is not None:
            executor.spin_once(timeout_sec=period)
        else:
            time.sleep(period)


def settled(read, timeout: float, quiet: float = 0.5, period: float = 0.05):
    """Discovery handshake for graph listings: poll ``read()`` until it returns a non-empty value
    that has not changed for ``quiet`` seconds, or ``timeout`` passes; returns the last value.

    DDS has no "discovery complete" event (ros2cli without its daemon spins a fixed time instead).
    Fast DDS participants announce themselves every 3 s and a busy process answers late, so on a
    loaded machine a quiet period shorter than that can miss a process: ``--spin-time 4`` is thorough.
    """
    deadline = time.monotonic() + timeout
    last, since = read(), time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(period)
        check_interrupt()
        value = read()
        if value != last:
            last, since = value, time.monotonic()
        elif last and time.monotonic() - since >= quiet:
            break
    return last


def node_name(name: str) -> str:
    """'controller_node' or '/controller_node' -> '/controller_node'."""
    name = name.strip()
    if not name or name == "/":
        raise UsageError("a node name is required (e.g. controller_node)")
    return name if name.startswith("/") else "/" + name


def wait_for_node(node, name: str, timeout: float) -> str:
    """Fully qualified ``name`` once discovered; UsageError naming the nodes seen otherwise."""
    fq = node_name(name)
    if wait_for(lambda: fq in node.get_fully_qualified_node_names(), timeout):
        return fq
    seen = sorted(n for n in node.get_fully_qualified_node_names() if not n.split("/")[-1].startswith("_"))
    raise UsageError(f"node {fq} not found within {timeout:g} s (domain {node.context.get_domain_id()}); "
                   f"nodes seen: {', '.join(seen) if seen else 'none (is the rig running?)'}")


def call(node, executor, srv_type, service: str, request, timeout: float):
    """Call a service once it is available; the response, or UsageError after ``timeout``."""
    client = node.create_client(srv_type, service)
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            raise UsageError(f"service {service} is not available within {timeout:g} s (is the node running?)")
        check_interrupt()
        future = client.call_async(request)
        executor.spin_until_future_complete(future, timeout_sec=timeout)
        check_interrupt()
        if not future.done():
            raise UsageError(f"no answer from {service} within {timeout:g} s")
        return future.result()
    finally:
        node.destroy_client(client)
