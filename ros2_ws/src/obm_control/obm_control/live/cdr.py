"""A sensor_msgs/msg/JointState read straight from its CDR bytes (XCDR1, either byte order): the live
view's derived channels need four of its fields per message, at the rig's rate, and building the
rclpy message object costs several times more. The result quacks like the message for
:mod:`obm_msgs_py.convert`'s parsers (header.stamp.sec/nanosec, name, position, velocity, effort)."""
from __future__ import annotations

import struct
from types import SimpleNamespace


def joint_state(data: bytes) -> SimpleNamespace:
    """The fields of a serialised JointState (raises ``ValueError`` on a short or malformed buffer)."""
    mv = memoryview(data)
    if len(mv) < 12:
        raise ValueError("JointState CDR: buffer too short")
    e = "<" if mv[1] & 1 else ">"                  # encapsulation: 0x0001 CDR_LE, 0x0000 CDR_BE
    body = mv[4:]
    u32 = struct.Struct(e + "I")
    sec, nsec = struct.unpack_from(e + "iI", body, 0)
    pos = 8

    def align(n: int) -> None:
        nonlocal pos
        pos += (-pos) % n

    def string() -> str:
        nonlocal pos
        align(4)
        (n,) = u32.unpack_from(body, pos)
        pos += 4
        s = bytes(body[pos:pos + n - 1]).decode() if n else ""
        pos += n
        return s

    def doubles() -> tuple:
        nonlocal pos
        align(4)
        (n,) = u32.unpack_from(body, pos)
        pos += 4
        if n:
            align(8)
        vals = struct.unpack_from(f"{e}{n}d", body, pos)
        pos += 8 * n
        return vals

    frame_id = string()
    align(4)
    (count,) = u32.unpack_from(body, pos)
    pos += 4
    names = [string() for _ in range(count)]
    position, velocity, effort = doubles(), doubles(), doubles()
    stamp = SimpleNamespace(sec=sec, nanosec=nsec)
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp, frame_id=frame_id), name=names,
                           position=position, velocity=velocity, effort=effort)
