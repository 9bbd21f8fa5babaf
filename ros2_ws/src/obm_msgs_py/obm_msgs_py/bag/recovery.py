"""Rewrite a bag whose writer was killed into a finalised one that every rosbag2 reader opens.

A killed :class:`~obm_msgs_py.bag.writer.BagWriter` (SIGKILL, power loss, full disk) leaves the
complete chunks on disk but no summary, no footer and a ``rosbag2`` metadata record that still
says "no messages" (the one written at open). :class:`~obm_msgs_py.bag.reader.BagReader` reads such
a file by a linear scan; rosbag2 and ``rosbags`` refuse it ("File end magic is invalid").
:func:`recover` writes every complete record again (schemas, channels with their QoS metadata,
messages with their log/publish times and sequence numbers, metadata records, attachments) with
chunk indexes, statistics and summary, and a ``rosbag2`` record recomputed from the messages, the
way :meth:`BagWriter.close` would have finished the file. What the writer had not yet written
(its open chunk, an incomplete record at the tail) is not in the file and cannot be recovered.
No ROS import.
"""
from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import Any

import yaml
from mcap.writer import CompressionType, IndexType, Writer

from .metadata import ROSBAG2_METADATA_NAME, bag_metadata, dump_metadata_yaml
from .reader import BagFileError, BagReader

__all__ = ["complete_length", "recover"]

_CHUNK_SIZE = 768 * 1024           # mcap::McapWriterOptions default chunkSize, as BagWriter writes


def _qos_list(text: str) -> list:
    """A channel's ``offered_qos_profiles`` string as the list metadata version 9 holds."""
    try:
        loaded = yaml.safe_load(text) if text and text.strip() else []
    except yaml.YAMLError:
        return []
    return loaded if isinstance(loaded, list) else []


def complete_length(path: str | os.PathLike) -> int:
    """Bytes of ``path`` up to the end of its last complete MCAP record (the file's length when it
    ends on a record boundary): a walk over the records' framing (opcode u8, length u64, MCAP spec),
    from the end of the leading magic."""
    size = os.path.getsize(path)
    pos = 8
    with open(path, "rb") as fh:
        fh.seek(pos)
        while pos + 9 <= size:
            frame = fh.read(9)
            (length,) = struct.unpack_from("<Q", frame, 1)
            if pos + 9 + length > size:
                break
            pos += 9 + length
            fh.seek(pos)
    return min(pos, size)


def recover(src: str | os.PathLike, dst: str | os.PathLike | None = None) -> dict[str, Any]:
    """Rewrite the bag ``src`` as a finalised MCAP file ``dst`` (default: ``src`` itself, replaced
    atomically once the new file is complete).

    Returns ``{"source", "output", "was_finalized", "messages", "topics": {topic: count},
    "dropped_bytes", "tail_error"}``: the bytes after the last complete record (an incomplete
    record the writer was writing when it was killed) and, for an unfinalised file, why the scan
    stopped there (None when it simply reached the end). Raises :class:`BagFileError` for a file
    that is not a bag.
    """
    src, dst = Path(src), Path(src if dst is None else dst)
    tmp = dst.with_name(f".{dst.name}.recover-{os.getpid()}.tmp")
    if dst.is_dir():
        raise BagFileError(f"output {dst} is a directory; give a .mcap file name")
    dst.parent.mkdir(parents=True, exist_ok=True)
    with BagReader(src) as bag:
        was_finalized = bag.finalized
        header_library = bag.library
        records = bag.metadata_records()
        attachments = bag.attachments()
        try:
            old = bag.rosbag2_metadata() or {}
        except BagFileError:                      # an unreadable record: custom data and distro are lost
            old = {}
        try:
            with open(tmp, "wb") as fh:
                w = Writer(fh, chunk_size=_CHUNK_SIZE, compression=CompressionType.ZSTD,
                           index_types=IndexType.ALL, repeat_channels=True, repeat_schemas=True,
                           use_chunking=True, use_statistics=True, use_summary_offsets=True, enable_crcs=True)
                w.start(profile=bag.profile, library=header_library)
                for a in attachments:
                    w.add_attachment(create_time=a.create_time, log_time=a.log_time, name=a.name,
                                     media_type=a.media_type, data=bytes(a.data))
                for name, data in records:
                    if name != ROSBAG2_METADATA_NAME:
                        w.add_metadata(name=name, data=data)
                schemas, channels = bag.schemas, bag.channels
                schema_ids: dict[int, int] = {}
                channel_ids: dict[int, int] = {}

                def channel_id(ch) -> int:
                    """The new file's id of channel ``ch`` (schema and channel registered once)."""
                    if ch.id not in channel_ids:
                        sch, sid = schemas.get(ch.schema_id), 0
                        if sch is not None:
                            if sch.id not in schema_ids:
                                schema_ids[sch.id] = w.register_schema(name=sch.name, encoding=sch.encoding,
                                                                       data=bytes(sch.data))
                            sid = schema_ids[sch.id]
                        channel_ids[ch.id] = w.register_channel(topic=ch.topic, message_encoding=ch.message_encoding,
                                                                schema_id=sid, metadata=dict(ch.metadata))
                    return channel_ids[ch.id]

                counts: dict[int, int] = {}
                start = end = None
                for _schema, channel, message in bag._iter_raw(log_time_order=False):
                    channels.setdefault(channel.id, channel)
                    w.add_message(channel_id=channel_id(channel), log_time=message.log_time,
                                  data=bytes(message.data), publish_time=message.publish_time,
                                  sequence=message.sequence)
                    counts[channel.id] = counts.get(channel.id, 0) + 1
                    start = message.log_time if start is None else min(start, message.log_time)
                    end = message.log_time if end is None else max(end, message.log_time)
                topics = []
                for cid, ch in sorted(channels.items()):     # channels without messages stay in the bag
                    channel_id(ch)
                    sch = schemas.get(ch.schema_id)
                    topics.append(({"name": ch.topic, "type": sch.name if sch else "",
                                    "serialization_format": ch.message_encoding,
                                    "offered_qos_profiles": _qos_list(ch.metadata.get("offered_qos_profiles", "")),
                                    "type_description_hash": ch.metadata.get("topic_type_hash", "")},
                                   counts.get(cid, 0)))
                total = sum(counts.values())
                md = bag_metadata(file_name=dst.name, start_ns=start, end_ns=end, message_count=total,
                                  topics=topics, custom_data=dict(old.get("custom_data") or {}),
                                  ros_distro=str(old.get("ros_distro") or "jazzy"))
                w.add_metadata(name=ROSBAG2_METADATA_NAME, data={"serialized_metadata": dump_metadata_yaml(md)})
                w.finish()
            tail_error = bag.tail_error
            dropped = 0 if was_finalized else os.path.getsize(src) - complete_length(src)
            if not dropped and tail_error is not None and tail_error.startswith("EndOfFile"):
                tail_error = None                 # the file ends on a record boundary: nothing lost there
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
    os.replace(tmp, dst)
    per_topic: dict[str, int] = {}
    for cid, n in counts.items():
        per_topic[channels[cid].topic] = per_topic.get(channels[cid].topic, 0) + n
    return {"source": str(src), "output": str(dst), "was_finalized": was_finalized, "messages": total,
            "topics": per_topic, "dropped_bytes": dropped, "tail_error": tail_error}
