#!/usr/bin/env python3
"""Swap the running controller through the controller node's standard parameter service.

    scripts/set_controller.py NAME [--design D] [--boundary-layer PHI] [--base-source encoder|estimator]
                              [--node controller_node] [--domain-id N] [--timeout S]

NAME: pid | hinf | smc, or a law name (PID, K11..K23, SMC-RSSI, SMC-RSSI-robust, SMC-RSSI-example, SMC-I)
that implies type and design. The node validates the
request; a rejected one is printed with its reason (exit status 1) and the running law continues.
"""
from __future__ import annotations

import argparse
import os
import sys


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
            raise TimeoutError(f"/{node_name}/set_parameters_atomically is not available (is the rig running?)")
        req = SetParametersAtomically.Request()
        req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        future = cli.call_async(req)
        executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        executor.spin_until_future_complete(future, timeout_sec=timeout)
        if not future.done():
            raise TimeoutError(f"no answer from /{node_name} within {timeout} s")
        res = future.result().result
        return [(res.successful, res.reason)]
    finally:
        node.destroy_node()
        if own:
            ctx.try_shutdown()


def request_for(name: str, design: str | None, base_source: str | None, boundary_layer: float | None = None) -> dict:
    from obm_control.laws import law_parameters
    if name in ("pid", "hinf", "smc"):
        values = {"controller.type": name}
        if design:
            values["controller.design"] = design
    else:
        ctype, d = law_parameters(name)
        values = {"controller.type": ctype, "controller.design": design or d}
    if base_source:
        values["base_source"] = base_source
    if boundary_layer is not None:
        values["controller.boundary_layer"] = float(boundary_layer)
    return values


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("name", help="pid | hinf | smc | PID | K11..K23 | SMC-RSSI[-robust|-example] | SMC-I")
    ap.add_argument("--design", help="design name or file (hinf); SMC law name or parameter-set file (smc)")
    ap.add_argument("--boundary-layer", type=float, metavar="PHI", help="smc boundary layer phi >= 0 (0 = off)")
    ap.add_argument("--base-source", choices=("encoder", "estimator"))
    ap.add_argument("--node", default="controller_node")
    ap.add_argument("--domain-id", type=int)
    ap.add_argument("--timeout", type=float, default=5.0)
    args = ap.parse_args(argv)
    try:
        values = request_for(args.name, args.design, args.base_source, args.boundary_layer)
        results = set_parameters(values, node_name=args.node, domain_id=args.domain_id, timeout=args.timeout)
    except (TimeoutError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    ok, reason = results[0]
    print(("accepted: " if ok else f"rejected: {reason}: ") + ", ".join(f"{k}={v}" for k, v in values.items()))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
