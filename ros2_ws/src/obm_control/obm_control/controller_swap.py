"""Swap the running controller through the controller node's standard parameter service: the
request a law name implies (:func:`request_for`), sent atomically (:func:`set_parameters`), the
node's verdict (:func:`run`) and the line that reports it (:func:`result_line`). The one swap both
``obm controller set`` (:mod:`obm_control.apps.controller_set`) and the live view's page
(:mod:`obm_control.live.services`) go through, so the page cannot set what the command refuses."""
from __future__ import annotations

import os

from obm_msgs_py.errors import UsageError, UserError

#: the command whose refusals the other callers repeat word for word
CLI_PROG = "obm controller set"


class NoAnswer(UserError):
    """The node's parameter service is not there or did not answer (status 2: is the rig running?)."""


def set_parameters(values: dict, *, node_name: str = "controller_node", domain_id: int | None = None,
                   timeout: float = 5.0, context=None) -> list[tuple[bool, str]]:
    """Set parameters on a running node; returns (successful, reason) per parameter (atomically)."""
    import rclpy
    from rcl_interfaces.srv import SetParametersAtomically
    from rclpy.parameter import Parameter

    own = context is None
    ctx = context or rclpy.Context()
    if own:
        from obm_msgs_py.network import closed_by_default
        closed_by_default()
        rclpy.init(context=ctx, domain_id=domain_id if domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "0")))
    node = rclpy.create_node(f"set_controller_{os.getpid()}", context=ctx)
    try:
        cli = node.create_client(SetParametersAtomically, f"/{node_name}/set_parameters_atomically")
        if not cli.wait_for_service(timeout_sec=timeout):
            raise NoAnswer(f"/{node_name}/set_parameters_atomically is not available (is the rig running?)")
        req = SetParametersAtomically.Request()
        req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        future = cli.call_async(req)
        executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        executor.spin_until_future_complete(future, timeout_sec=timeout)
        if not future.done():
            raise NoAnswer(f"no answer from /{node_name} within {timeout} s")
        res = future.result().result
        return [(res.successful, res.reason)]
    finally:
        node.destroy_node()
        if own:
            ctx.try_shutdown()


def request_for(name: str, design: str | None, base_source: str | None, boundary_layer: float | None = None) -> dict:
    """The parameter values that switch to ``name`` (a type pid | hinf | smc, or a law name)."""
    from obm_control.laws import law_parameters
    if name in ("pid", "hinf", "smc"):
        values = {"controller.type": name}
        if design:
            values["controller.design"] = design
    else:
        ctype, d = law_parameters(name)          # an unknown name: LawError, one line, status 2
        values = {"controller.type": ctype, "controller.design": design or d}
    if base_source:
        values["base_source"] = base_source
    if boundary_layer is not None:
        values["controller.boundary_layer"] = float(boundary_layer)
    return values


def run(*, name: str, design=None, boundary_layer=None, base_source=None, node: str = "controller_node",
        domain_id=None, timeout: float = 5.0, context=None) -> dict:
    """{"values": the request, "accepted": bool, "reason": the node's reason when rejected}.
    ``context``: an rclpy Context to use (the live view's); default a new one on ``domain_id``."""
    if boundary_layer is not None and not boundary_layer >= 0:
        raise UsageError(f"--boundary-layer {boundary_layer:g}: must be >= 0")
    if not timeout > 0:
        raise UsageError(f"--timeout {timeout:g}: must be > 0 s")
    values = request_for(name, design, base_source, boundary_layer)
    ok, reason = set_parameters(values, node_name=node, domain_id=domain_id, timeout=timeout, context=context)[0]
    return {"values": values, "accepted": bool(ok), "reason": reason}


def result_line(res: dict) -> str:
    """The line printed for :func:`run`'s result (``accepted: …`` or ``rejected: <reason>: …``)."""
    values = ", ".join(f"{k}={v}" for k, v in res["values"].items())
    return ("accepted: " if res["accepted"] else f"rejected: {res['reason']}: ") + values
