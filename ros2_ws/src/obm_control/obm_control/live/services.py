"""The live view's Foxglove-protocol services (JSON request and response): what the dashboard (or any
Foxglove client) may ask of the rig.

``/obm/live/controller_set``  {"name", "design"?, "base_source"?} -> {"accepted", "message", "values"}:
    the same validated swap as ``obm controller set`` (:mod:`obm_control.controller_swap`): the
    same request (``request_for``), the same node-side validation, and the same line the CLI prints
    (``accepted: …`` / ``rejected: <reason>: …`` / ``obm controller set: error: …``).
``/obm/live/record``          {"action": "start"|"stop", "path"?} -> {"recording", "message"}
``/obm/live/playback``        (replay) {"command": "play"|"pause"|"seek"|"rate", "value"?} -> the state
"""
from __future__ import annotations

import json
import traceback

CONTROLLER_SET = "/obm/live/controller_set"
RECORD = "/obm/live/record"
PLAYBACK = "/obm/live/playback"


def _schema(name: str, props: dict):
    import foxglove
    return foxglove.MessageSchema(encoding="json", schema=foxglove.Schema(
        name=name, encoding="jsonschema", data=json.dumps({"type": "object", "properties": props}).encode()))


def json_service(name: str, handler, request_props: dict, response_props: dict):
    """A foxglove Service with JSON schemas whose ``handler(dict) -> dict`` never raises to the SDK
    (an unexpected error comes back as ``{"error": ...}``)."""
    import foxglove

    def call(req) -> bytes:
        try:
            body = json.loads(bytes(req.payload).decode() or "{}")
            if not isinstance(body, dict):
                raise ValueError("the request must be a JSON object")
            out = handler(body)
        except Exception as exc:  # noqa: BLE001 - reported to the client, the server runs on
            out = {"error": f"{type(exc).__name__}: {exc}", "trace": traceback.format_exc(limit=3)}
        return json.dumps(out).encode()

    short = name.rsplit("/", 1)[-1]
    return foxglove.Service(name, schema=foxglove.ServiceSchema(
        f"obm_live/{short}", request=_schema(f"obm_live/{short}_Request", request_props),
        response=_schema(f"obm_live/{short}_Response", response_props)), handler=call)


def controller_set(body: dict, *, context, timeout: float = 5.0) -> dict:
    """Swap the controller as ``obm controller set NAME [--design D] [--base-source B]`` does, on the
    live node's rclpy ``context``; ``message`` is the line the CLI prints for the same request."""
    from obm_msgs_py.errors import expected_errors, message_of

    from .. import controller_swap as cli
    name = str(body.get("name") or "").strip()
    design = body.get("design") or None
    base_source = body.get("base_source") or None
    try:
        res = cli.run(name=name, design=design, base_source=base_source, timeout=timeout, context=context)
    except expected_errors() as exc:
        return {"accepted": False, "message": f"{cli.CLI_PROG}: error: {message_of(exc)}", "values": None}
    return {"accepted": res["accepted"], "message": cli.result_line(res), "values": res["values"]}
