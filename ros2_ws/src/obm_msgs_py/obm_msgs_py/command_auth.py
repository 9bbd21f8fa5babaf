"""Command arbitration: the plant applies only commands of the controller it was started with.

rclpy 7.1.6 does not expose a received message's publisher GID (its message info carries the
timestamps and sequence numbers only, and the EventsExecutor cannot even deliver that), so the
binding is a per-run secret instead of a GID: the graph draws a 256-bit key
(:func:`new_key`, ``secrets``) at the start handshake and hands it to the plant and to the
controller only -- as a constructor argument in one process, through the environment variable
:data:`KEY_ENV` of the two child processes otherwise; never as a ROS parameter, which any
participant could read through the parameter services. The controller tags every command with
``HMAC-SHA256(key, stamp ‖ torques)`` (truncated to 128 bits) in ``header.frame_id``; the plant
verifies the tag before looking at anything else and counts every other message as foreign.

Why an intruder cannot forge or steal the binding: the key never appears on the wire; a tag is
valid for one stamp and one torque vector only, so copying a tag of the controller's command gives
that very command (and only after the controller has sent it, so an intruder cannot win the race);
guessing a 128-bit tag succeeds with probability 2^-128 per message. A restarted controller is
re-bound only by being started with the key (the graph's rebind handshake), never by publishing.
The protection is against other participants in the DDS domain and the network; a process of the
same user can read the environment of the child processes (/proc), like it could ptrace them.
"""
from __future__ import annotations

import hmac
import os
import secrets
import struct
from typing import Sequence

KEY_ENV = "OBM_COMMAND_KEY"
TAG_PREFIX = "obm-hmac:"
TAG_BYTES = 16


def new_key() -> str:
    """A fresh per-run key, 256 bits, hex."""
    return secrets.token_hex(32)


def key_from_env() -> str | None:
    """The key handed to this process by the graph (None: unbound)."""
    return os.environ.get(KEY_ENV) or None


_PAYLOAD2 = struct.Struct("<qI2d")       # the rig's command: two torques


def _payload(t_ns: int, effort: Sequence[float]) -> bytes:
    values = effort.tolist() if hasattr(effort, "tolist") else [float(v) for v in effort]
    if len(values) == 2:
        return _PAYLOAD2.pack(int(t_ns), 2, values[0], values[1])
    return struct.pack(f"<qI{len(values)}d", int(t_ns), len(values), *values)


class CommandSigner:
    """Tags and verifies torque commands with the run's key (see the module docstring).

    Parameters
    ----------
    key : str
        Hex key from :func:`new_key`; a malformed key raises ValueError naming the variable.
    """

    def __init__(self, key: str):
        try:
            self._key = bytes.fromhex(key)
        except (ValueError, TypeError):
            raise ValueError(f"{KEY_ENV}: the command key must be hexadecimal") from None
        if len(self._key) < 16:
            raise ValueError(f"{KEY_ENV}: the command key must have at least 128 bits")

    def tag(self, t_ns: int, effort: Sequence[float]) -> str:
        """The ``header.frame_id`` of the command answering stamp ``t_ns`` with ``effort``."""
        mac = hmac.digest(self._key, _payload(t_ns, effort), "sha256")[:TAG_BYTES]   # one-shot: hmac.new's value
        return TAG_PREFIX + mac.hex()

    def verify(self, frame_id, t_ns, effort) -> bool:
        """True only for a tag this key made for exactly this stamp and these torques."""
        if not isinstance(frame_id, str) or not frame_id.startswith(TAG_PREFIX):
            return False
        try:
            expected = self.tag(int(t_ns), effort)
        except (TypeError, ValueError, OverflowError, struct.error):
            return False
        return hmac.compare_digest(expected, frame_id)
