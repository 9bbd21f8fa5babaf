"""MCAP bags the way rosbag2's MCAP storage plugin (Jazzy) writes them, plus a reader and a recorder.

* :class:`BagWriter` — profile ``ros2``, one schema per message type (encoding ``ros2msg``, the
  complete definition of :mod:`.schema`), one channel per topic (message encoding ``cdr``,
  channel metadata ``offered_qos_profiles`` and ``topic_type_hash``), payloads written exactly as
  given, per-channel sequence numbers, chunked with message indexes, statistics and summary, and
  a ``rosbag2`` metadata record with ``serialized_metadata`` (bag metadata version 9) written at
  open and again at close, like ``rosbag2_cpp::SequentialWriter``.
* :class:`BagReader` — iterates decoded messages (``mcap_ros2.decoder.DecoderFactory``), exposes
  metadata records and attachments; reads unfinalised (killed-writer) files by a tolerant linear
  scan that stops at the first incomplete record.
* :class:`BagRecorder` — raw (serialized) subscriptions on a node that feed a BagWriter.

See docs/bags.md for what matches rosbag2 and what does not.
"""
from __future__ import annotations

import collections
import functools
import os
import struct
import threading
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version as _pkg_version
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, NamedTuple, Sequence

import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, IndexType, Writer
from mcap_ros2.decoder import DecoderFactory

from .convert import CdrCanonicalizer, cdr_stamp_ns, has_leading_stamp, serialize
from .qos import dump_rosbag2_yaml, publisher_qos, qos_profiles_to_yaml, recorder_qos
from .schema import MessageDefinitionCache
from .topics import TOPICS, TopicSpec, message_class, normalize_type

__all__ = [
    "BAG_METADATA_VERSION", "ROSBAG2_METADATA_NAME", "BagWriter", "BagReader", "BagRecorder",
    "BagMessage", "BagRecord", "TopicInfo",
]

BAG_METADATA_VERSION = 9
ROSBAG2_METADATA_NAME = "rosbag2"
_NS_MAX = 2**63 - 1          # std::chrono::nanoseconds::max(): rosbag2's "no message yet" start
_DEFAULT_CHUNK_SIZE = 768 * 1024   # mcap::McapWriterOptions default chunkSize


def _library_string() -> str:
    try:
        mcap_v = _pkg_version("mcap")
    except PackageNotFoundError:  # pragma: no cover
        mcap_v = "unknown"
    return f"obm_msgs_py 0.1.0 (mcap-python {mcap_v})"


class _FileSink:
    """Unbuffered file sink: every chunk the mcap writer emits reaches the OS at once, so a killed
    process leaves all completed chunks on disk.  (mcap.writer wraps raw files in a
    BufferedWriter; this object is deliberately not an io.RawIOBase.)"""

    def __init__(self, path: Path, overwrite: bool) -> None:
        self._f = open(path, "wb" if overwrite else "xb", buffering=0)
        self._pos = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        mv = memoryview(data)
        n = len(mv)
        done = 0
        while done < n:
            done += self._f.write(mv[done:])
        self._pos += n
        return n

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:  # writes are unbuffered
        pass

    def fsync(self) -> None:
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()


@dataclass
class _Topic:
    name: str
    type: str
    channel_id: int
    qos_yaml: str
    qos_list: list
    type_hash: str
    count: int = 0
    sequence: int = 0


def _qos_arg(qos: Any, topic_name: str) -> tuple[str, list]:
    """Normalise add_topic's qos argument to (channel string, list for metadata v9)."""
    if qos is None:
        qos = publisher_qos(topic_name) if topic_name in TOPICS else []
    if isinstance(qos, str):
        text = qos
        try:
            loaded = yaml.safe_load(text) if text.strip() else []
        except yaml.YAMLError as exc:
            raise ValueError(f"offered_qos_profiles for {topic_name} is not YAML: {exc}") from exc
        if loaded is None:
            loaded = []
        if not isinstance(loaded, list):
            raise ValueError(f"offered_qos_profiles for {topic_name} must be a YAML sequence")
        return text, loaded
    text = qos_profiles_to_yaml(qos)
    return text, yaml.safe_load(text) or []


class BagWriter:
    """Write one rosbag2-compatible MCAP file.

    :param path: the ``.mcap`` file to create (parent directories are created).
    :param metadata: key/value strings stored as rosbag2 ``custom_data`` in the ``rosbag2``
        metadata record (what ``ros2 bag record --custom-data`` stores).
    :param attachments: ``(name, data, media_type)`` triples written right after the header.
    :param compression: chunk compression, ``'zstd'`` (default), ``'lz4'`` or ``'none'``.
    :param chunk_size: chunk size in bytes; a chunk is written to disk when full, at
        :meth:`flush` and at :meth:`close` (what a killed process can lose is the open chunk).
    :param ros_distro: the ``ros_distro`` written into the bag metadata.
    :param overwrite: replace an existing file instead of raising FileExistsError.

    Thread-safe; :meth:`close` is idempotent and may be called from a signal handler (if the
    handler interrupts a write on the same thread, the close happens as soon as that write ends).
    """

    def __init__(self, path: str | os.PathLike, *, metadata: Mapping[str, str] | None = None,
                 attachments: Iterable[tuple[str, bytes, str]] | None = None,
                 compression: str = "zstd", chunk_size: int = _DEFAULT_CHUNK_SIZE,
                 ros_distro: str = "jazzy", overwrite: bool = False) -> None:
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE, "": CompressionType.NONE}.get(str(compression).lower())
        if comp is None:
            raise ValueError(f"unknown compression {compression!r} (zstd, lz4 or none)")
        if chunk_size <= 0:
            raise ValueError("chunk_size must be positive")
        self._path = Path(path)
        self._custom_data = {str(k): str(v) for k, v in (metadata or {}).items()}
        self._ros_distro = ros_distro
        self._lock = threading.RLock()
        self._busy = False
        self._close_pending = False
        self._closed = False
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._defs = MessageDefinitionCache()
        self._canon: CdrCanonicalizer | None = None
        self._message_count = 0
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._dropped = 0

        self._path.parent.mkdir(parents=True, exist_ok=True)
        self._sink = _FileSink(self._path, overwrite)
        try:
            self._writer = Writer(self._sink, chunk_size=chunk_size, compression=comp,
                                  index_types=IndexType.ALL, repeat_channels=True,
                                  repeat_schemas=True, use_chunking=True, use_statistics=True,
                                  use_summary_offsets=True, enable_crcs=True)
            self._writer.start(profile=Profile.ROS2, library=_library_string())
            for name, data, media_type in attachments or ():
                self._writer.add_attachment(create_time=0, log_time=0, name=str(name),
                                            media_type=str(media_type), data=bytes(data))
            # rosbag2's SequentialWriter::open() stores the initial metadata right away
            self._write_rosbag2_metadata()
        except BaseException:
            self._sink.close()
            raise

    # ---- state -------------------------------------------------------------------------------
    @property
    def path(self) -> Path:
        return self._path

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def message_count(self) -> int:
        return self._message_count

    @property
    def dropped_after_close(self) -> int:
        """Messages passed to :meth:`write` after close (ignored, not an error)."""
        return self._dropped

    @property
    def topic_counts(self) -> dict[str, int]:
        with self._lock:
            return {t.name: t.count for t in self._topics.values()}

    @property
    def topics(self) -> dict[str, str]:
        """topic name -> type."""
        with self._lock:
            return {t.name: t.type for t in self._topics.values()}

    def _enter(self) -> bool:
        """Start a mutating operation; False when the writer is closed."""
        if self._closed or self._close_pending:
            return False
        self._busy = True
        return True

    def _leave(self) -> None:
        self._busy = False
        if self._close_pending and not self._closed:
            self._do_close()

    # ---- topics ------------------------------------------------------------------------------
    def add_topic(self, name: str, type_str: str, qos_profiles: Any = None, *,
                  type_hash: str | None = None) -> int:
        """Register a topic (schema once per type, one channel per topic); returns the channel id.

        ``qos_profiles``: an ``offered_qos_profiles`` YAML string, a QoSProfile, a list of them,
        or None (the nominal publisher profile for OBM topics, ``[]`` otherwise).
        ``type_hash``: RIHS01 hash; default read from the installed type description.
        Registering the same topic again with the same type returns the existing channel.
        """
        full_type = normalize_type(type_str)
        with self._lock:
            existing = self._topics.get(name)
            if existing is not None:
                if existing.type != full_type:
                    raise ValueError(f"topic {name} already registered as {existing.type}")
                return existing.channel_id
            if not self._enter():
                raise RuntimeError(f"bag {self._path} is closed")
            try:
                qos_yaml, qos_list = _qos_arg(qos_profiles, name)
                thash = self._defs.type_hash(full_type) if type_hash is None else type_hash
                schema_id = self._schemas.get(full_type)
                if schema_id is None:
                    text = self._defs.full_text(full_type)
                    schema_id = self._writer.register_schema(
                        name=full_type, encoding=SchemaEncoding.ROS2, data=text.encode("utf-8"))
                    self._schemas[full_type] = schema_id
                channel_id = self._writer.register_channel(
                    topic=name, message_encoding=MessageEncoding.CDR, schema_id=schema_id,
                    metadata={"offered_qos_profiles": qos_yaml, "topic_type_hash": thash})
                self._topics[name] = _Topic(name, full_type, channel_id, qos_yaml, qos_list, thash)
                return channel_id
            finally:
                self._leave()

    # ---- messages ----------------------------------------------------------------------------
    def write(self, topic: str, data: bytes | bytearray | memoryview, log_time_ns: int,
              publish_time_ns: int | None = None, *, sequence: int | None = None) -> bool:
        """Write one serialized (CDR) message as given.  Returns False (and counts it) if the
        bag is already closed; raises KeyError for a topic that was not added."""
        log_time_ns = int(log_time_ns)
        publish_time_ns = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        if log_time_ns < 0 or publish_time_ns < 0:
            raise ValueError("MCAP timestamps must be non-negative")
        with self._lock:
            if not self._enter():
                self._dropped += 1
                return False
            try:
                t = self._topics.get(topic)
                if t is None:
                    raise KeyError(f"topic {topic!r} not added to bag {self._path}")
                t.sequence += 1
                seq = t.sequence if sequence is None else int(sequence)
                self._writer.add_message(channel_id=t.channel_id, log_time=log_time_ns,
                                         data=bytes(data), publish_time=publish_time_ns,
                                         sequence=seq)
                t.count += 1
                self._message_count += 1
                self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
                self._end_ns = log_time_ns if self._end_ns is None else max(self._end_ns, log_time_ns)
                return True
            finally:
                self._leave()

    def write_message(self, topic: str, msg: Any, log_time_ns: int | None = None,
                      publish_time_ns: int | None = None) -> bool:
        """Serialize ``msg`` (rclpy CDR with zeroed padding, :func:`.convert.serialize`) and write
        it; log time defaults to the header stamp.  OBM topics are added on first use."""
        if self._canon is None:
            self._canon = CdrCanonicalizer()
        cls = type(msg)
        msg_type = f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"
        if topic not in self._topics:
            spec = TOPICS.get(topic)
            if spec is None:
                raise KeyError(f"topic {topic!r} not added and not an OBM topic")
            self.add_topic(topic, spec.type)
        registered = self._topics[topic].type
        if registered != msg_type:
            raise TypeError(f"topic {topic} carries {registered}, got a {msg_type}")
        data = serialize(msg, self._canon)
        if log_time_ns is None:
            if not has_leading_stamp(type(msg)):
                raise ValueError(f"{type(msg).__name__} has no stamp; pass log_time_ns")
            log_time_ns = cdr_stamp_ns(data)
        return self.write(topic, data, log_time_ns, publish_time_ns)

    # ---- metadata and attachments -------------------------------------------------------------
    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write an MCAP metadata record (e.g. ``'scenario'`` -> {'yaml': text})."""
        if name == ROSBAG2_METADATA_NAME:
            raise ValueError("the 'rosbag2' metadata record is written by the bag itself")
        record = {str(k): str(v) for k, v in data.items()}
        with self._lock:
            if not self._enter():
                raise RuntimeError(f"bag {self._path} is closed")
            try:
                self._writer.add_metadata(name=name, data=record)
            finally:
                self._leave()

    def add_attachment(self, name: str, data: bytes, media_type: str = "application/octet-stream",
                       *, log_time_ns: int = 0, create_time_ns: int = 0) -> None:
        """Write an MCAP attachment (a design file, a plot...)."""
        with self._lock:
            if not self._enter():
                raise RuntimeError(f"bag {self._path} is closed")
            try:
                self._writer.add_attachment(create_time=int(create_time_ns), log_time=int(log_time_ns),
                                            name=name, media_type=media_type, data=bytes(data))
            finally:
                self._leave()

    def flush(self) -> None:
        """Close the open chunk and hand everything to the OS (survives a later kill)."""
        with self._lock:
            if not self._enter():
                return
            try:
                self._writer.flush()
            finally:
                self._leave()

    # ---- rosbag2 metadata ----------------------------------------------------------------------
    def rosbag2_metadata(self) -> dict[str, Any]:
        """The BagMetadata (version 9) as plain data, in rosbag2's key order."""
        with self._lock:
            start = self._start_ns if self._start_ns is not None else _NS_MAX
            duration = 0 if self._start_ns is None else self._end_ns - self._start_ns
            fname = self._path.name
            return {
                "version": BAG_METADATA_VERSION,
                "storage_identifier": "mcap",
                "duration": {"nanoseconds": duration},
                "starting_time": {"nanoseconds_since_epoch": start},
                "message_count": self._message_count,
                "topics_with_message_count": [
                    {"topic_metadata": {
                        "name": t.name,
                        "type": t.type,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": t.qos_list,
                        "type_description_hash": t.type_hash,
                    }, "message_count": t.count}
                    for t in self._topics.values()
                ],
                "compression_format": "",
                "compression_mode": "",
                "relative_file_paths": [fname],
                "files": [{
                    "path": fname,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": self._message_count,
                }],
                "custom_data": dict(self._custom_data),
                "ros_distro": self._ros_distro,
            }

    def rosbag2_metadata_yaml(self) -> str:
        """A ``metadata.yaml`` document (``rosbag2_bagfile_information: ...``) for this file, for
        a rosbag2 bag directory; rosbag2 Jazzy also reads single MCAP files without one."""
        return dump_rosbag2_yaml({"rosbag2_bagfile_information": self.rosbag2_metadata()}) + "\n"

    def _write_rosbag2_metadata(self) -> None:
        text = dump_rosbag2_yaml(self.rosbag2_metadata())
        self._writer.add_metadata(name=ROSBAG2_METADATA_NAME, data={"serialized_metadata": text})

    # ---- closing -----------------------------------------------------------------------------
    def _do_close(self) -> None:
        self._closed = True
        try:
            self._write_rosbag2_metadata()
            self._writer.finish()
        finally:
            self._sink.close()

    def close(self) -> None:
        """Finalise the file (rosbag2 metadata, summary, footer).  Idempotent."""
        with self._lock:
            if self._closed:
                return
            if self._busy:              # re-entered from a signal handler during a write
                self._close_pending = True
                return
            self._do_close()

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


# ==== reading ====================================================================================

class BagRecord(NamedTuple):
    """What iterating a BagReader yields."""

    topic: str
    type: str
    log_time_ns: int
    message: Any


class BagMessage(NamedTuple):
    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes
    message: Any        # decoded (mcap_ros2 dynamic object) or None when decode=False


@dataclass(frozen=True)
class TopicInfo:
    name: str
    type: str
    message_encoding: str
    offered_qos_profiles: str
    type_hash: str
    message_count: int


_TAIL_ERRORS = (McapError, EOFError, ValueError, IndexError, KeyError, OSError, MemoryError,
                struct.error)


class BagReader:
    """Read a bag written by :class:`BagWriter` (or by rosbag2's MCAP storage).

    A finalised file is read through its summary (``mcap.reader.SeekingReader``).  A file without
    a valid footer (writer killed) is read by a linear scan that yields every complete record up
    to the first incomplete/corrupt one; ``finalized`` is False and ``truncated`` tells whether the
    scan hit a broken tail.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self._path = Path(path)
        self._stream = open(self._path, "rb")
        self._seeking: SeekingReader | None = None
        self.truncated = False
        self.tail_error: str | None = None
        try:
            reader = SeekingReader(self._stream, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            header = reader.get_header()
            if summary is None:
                raise McapError("no summary section")
            self._seeking = reader
            self._summary = summary
            self._header = header
            self._schemas = dict(summary.schemas)
            self._channels = dict(summary.channels)
            self._counts_by_channel = dict(summary.statistics.channel_message_counts) \
                if summary.statistics is not None else None
            self._scan_records: list[Any] | None = None
        except _TAIL_ERRORS:
            self._seeking = None
            self._summary = None
            self._scan()
        if self._counts_by_channel is None:   # finalised but without statistics
            counts: dict[int, int] = {}
            for _s, ch, _m in self._iter_raw(log_time_order=False):
                counts[ch.id] = counts.get(ch.id, 0) + 1
            self._counts_by_channel = counts

    # ---- tolerant linear scan -----------------------------------------------------------------
    def _records(self) -> Iterator[Any]:
        """Records in file order up to the first incomplete one (chunks are expanded)."""
        with open(self._path, "rb") as f:
            it = iter(StreamReader(f).records)
            while True:
                try:
                    rec = next(it)
                except StopIteration:
                    return
                except _TAIL_ERRORS as exc:
                    self.truncated = True
                    self.tail_error = f"{type(exc).__name__}: {exc}"
                    return
                yield rec

    def _scan(self) -> None:
        self._header = None
        self._schemas, self._channels = {}, {}
        counts: dict[int, int] = {}
        others: list[Any] = []
        for rec in self._records():
            if isinstance(rec, Header):
                self._header = rec
            elif isinstance(rec, Schema):
                self._schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                self._channels[rec.id] = rec
            elif isinstance(rec, Message):
                counts[rec.channel_id] = counts.get(rec.channel_id, 0) + 1
            elif isinstance(rec, (Metadata, Attachment)):
                others.append(rec)
        self._counts_by_channel = counts
        self._scan_records = others
        if self._header is None:
            raise McapError(f"{self._path}: not an MCAP file (no header)")

    # ---- general info --------------------------------------------------------------------------
    @property
    def path(self) -> Path:
        return self._path

    @property
    def finalized(self) -> bool:
        return self._seeking is not None

    @property
    def profile(self) -> str:
        return self._header.profile

    @property
    def library(self) -> str:
        return self._header.library

    @property
    def statistics(self) -> Statistics | None:
        return None if self._summary is None else self._summary.statistics

    @property
    def summary(self) -> Any:
        return self._summary

    @property
    def schemas(self) -> dict[int, Schema]:
        return dict(self._schemas)

    @property
    def channels(self) -> dict[int, Channel]:
        return dict(self._channels)

    @property
    def topics(self) -> dict[str, TopicInfo]:
        out = {}
        for cid, ch in sorted(self._channels.items()):
            schema = self._schemas.get(ch.schema_id)
            out[ch.topic] = TopicInfo(
                name=ch.topic, type=schema.name if schema else "",
                message_encoding=ch.message_encoding,
                offered_qos_profiles=ch.metadata.get("offered_qos_profiles", ""),
                type_hash=ch.metadata.get("topic_type_hash", ""),
                message_count=self._counts_by_channel.get(cid, 0))
        return out

    @property
    def message_counts(self) -> dict[str, int]:
        return {name: info.message_count for name, info in self.topics.items()}

    @property
    def message_count(self) -> int:
        return sum(self._counts_by_channel.values())

    # ---- metadata and attachments ----------------------------------------------------------------
    def metadata_records(self) -> list[tuple[str, dict[str, str]]]:
        """All metadata records in file order as (name, key/value dict)."""
        if self._seeking is not None:
            return [(m.name, dict(m.metadata)) for m in self._seeking.iter_metadata()]
        return [(r.name, dict(r.metadata)) for r in self._scan_records if isinstance(r, Metadata)]

    def metadata(self, name: str) -> dict[str, str] | None:
        """The LAST metadata record called ``name`` (None if absent)."""
        found = None
        for n, data in self.metadata_records():
            if n == name:
                found = data
        return found

    def rosbag2_metadata(self) -> dict[str, Any] | None:
        """Parsed ``serialized_metadata`` of the last ``rosbag2`` record (what rosbag2 reads)."""
        rec = self.metadata(ROSBAG2_METADATA_NAME)
        if rec is None or "serialized_metadata" not in rec:
            return None
        return yaml.safe_load(rec["serialized_metadata"])

    @property
    def custom_data(self) -> dict[str, str]:
        md = self.rosbag2_metadata() or {}
        return dict(md.get("custom_data") or {})

    def attachments(self) -> list[Attachment]:
        if self._seeking is not None:
            return list(self._seeking.iter_attachments())
        return [r for r in self._scan_records if isinstance(r, Attachment)]

    def attachment(self, name: str) -> Attachment | None:
        for a in self.attachments():
            if a.name == name:
                return a
        return None

    # ---- messages --------------------------------------------------------------------------------
    def _iter_raw(self, topics: Sequence[str] | None = None, *, log_time_order: bool = True
                  ) -> Iterator[tuple[Schema | None, Channel, Message]]:
        wanted = None if topics is None else set(topics)
        if self._seeking is not None:
            yield from self._seeking.iter_messages(topics=list(wanted) if wanted is not None else None,
                                                   log_time_order=log_time_order)
            return
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}

        def gen() -> Iterator[tuple[Schema | None, Channel, Message]]:
            for rec in self._records():
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    ch = channels.get(rec.channel_id)
                    if ch is None or (wanted is not None and ch.topic not in wanted):
                        continue
                    yield schemas.get(ch.schema_id), ch, rec

        if log_time_order:
            yield from sorted(gen(), key=lambda t: t[2].log_time)   # stable: file order on ties
        else:
            yield from gen()

    def messages(self, topics: str | Sequence[str] | None = None, *, decode: bool = True,
                 log_time_order: bool = True) -> Iterator[BagMessage]:
        """Messages with raw bytes and (if ``decode``) the mcap_ros2-decoded object."""
        if isinstance(topics, str):
            topics = [topics]
        factory = DecoderFactory()
        decoders: dict[int, Callable[[bytes], Any]] = {}
        for schema, channel, message in self._iter_raw(topics, log_time_order=log_time_order):
            decoded = None
            if decode:
                dec = decoders.get(channel.id)
                if dec is None:
                    dec = factory.decoder_for(channel.message_encoding, schema)
                    if dec is None:
                        raise McapError(f"no ros2 decoder for channel {channel.topic}")
                    decoders[channel.id] = dec
                decoded = dec(message.data)
            yield BagMessage(channel.topic, schema.name if schema else "", message.log_time,
                             message.publish_time, message.sequence, bytes(message.data), decoded)

    def __iter__(self) -> Iterator[BagRecord]:
        for m in self.messages():
            yield BagRecord(m.topic, m.type, m.log_time_ns, m.message)

    def close(self) -> None:
        self._stream.close()

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


# ==== recording ==================================================================================

class BagRecorder:
    """Subscribe raw (serialized) to topics on ``node`` and write every message to ``writer``.

    :param topics: OBM topic names, :class:`TopicSpec` objects or ``(name, type)`` pairs.
    :param writer: an open :class:`BagWriter` (the recorder does not close it).
    :param clock: clock for ``log_time='clock'`` and for types without a leading stamp;
        default ``node.get_clock()`` (sim time when the node has ``use_sim_time``).
    :param log_time: ``'header'`` — the message's own stamp (header.stamp / Clock.clock), read
        from the CDR bytes; deterministic in lockstep.  ``'clock'`` — receive time on ``clock``
        (what ``ros2 bag record`` does).
    :param publish_time: ``'log'`` — same as the log time (deterministic); ``'source'`` — the
        middleware source timestamp of the sample (what rosbag2 stores as send time).
    :param qos: subscription QoS: None (:func:`recorder_qos`), a QoSProfile, or a callable
        ``name -> QoSProfile``.
    :param offered_qos: what the bag records as ``offered_qos_profiles``: None (the nominal
        publisher profile for OBM topics, ``[]`` for others) or a callable ``name -> QoS arg``.
    :param canonicalize: zero the CDR padding of received bytes before writing
        (:class:`.convert.CdrCanonicalizer`), so that equal messages give equal bags even when
        the publisher's serializer leaves garbage in the padding.  Off by default: bytes are
        written as received, like rosbag2.
    :param deferred: with ``publish_time='log'``, callbacks only queue the bytes and
        :meth:`drain` (called by the owner, e.g. from an idle-time timer) writes them, in arrival
        order; this keeps canonicalisation and writing off a control loop's critical path.
        With ``log_time='clock'`` the log time is still taken on arrival.
    """

    def __init__(self, node: Any, topics: Iterable[str | TopicSpec | tuple[str, str]],
                 writer: BagWriter, *, clock: Any = None, log_time: str = "header",
                 publish_time: str = "log", qos: Any = None,
                 offered_qos: Callable[[str], Any] | None = None,
                 canonicalize: bool = False, callback_group: Any = None, deferred: bool = False) -> None:
        if deferred and publish_time != "log":
            raise ValueError("deferred recording needs publish_time='log'")
        self._deferred = deferred
        self._queue: collections.deque = collections.deque()
        if log_time not in ("header", "clock"):
            raise ValueError("log_time must be 'header' or 'clock'")
        if publish_time not in ("log", "source"):
            raise ValueError("publish_time must be 'log' or 'source'")
        self._node = node
        self._writer = writer
        self._clock = clock if clock is not None else node.get_clock()
        self._log_time = log_time
        self._publish_time = publish_time
        self._lock = threading.Lock()
        self._counts: dict[str, int] = {}
        self._errors: dict[str, int] = {}
        self._use_stamp: dict[str, bool] = {}
        self._classes: dict[str, type] = {}
        self._canon = CdrCanonicalizer() if canonicalize else None
        self._subs: list[Any] = []
        self._sub_by_topic: dict[str, Any] = {}
        for item in topics:
            if isinstance(item, TopicSpec):
                name, type_str = item.name, item.type
            elif isinstance(item, str):
                spec = TOPICS.get(item)
                if spec is None:
                    raise KeyError(f"{item!r} is not an OBM topic; pass (name, type)")
                name, type_str = spec.name, spec.type
            else:
                name, type_str = item
            if name in self._counts:
                continue
            cls = message_class(type_str)
            writer.add_topic(name, type_str, offered_qos(name) if offered_qos else None)
            if qos is None:
                profile = recorder_qos(name)
            elif callable(qos):
                profile = qos(name)
            else:
                profile = qos
            self._counts[name] = 0
            self._errors[name] = 0
            self._use_stamp[name] = log_time == "header" and has_leading_stamp(cls)
            self._classes[name] = cls
            # rclpy's EventsExecutor fails ("null argument to internal routine") on callbacks that
            # take the message info, so the info is only asked for when the source time is wanted
            cb = functools.partial(self._on_message, name) if publish_time == "source" \
                else functools.partial(self._on_data, name)
            sub = node.create_subscription(cls, name, cb,
                                           profile, raw=True, callback_group=callback_group)
            self._subs.append(sub)
            self._sub_by_topic[name] = sub

    def _on_data(self, topic: str, data: bytes) -> None:
        if self._deferred:
            stamp = None if self._use_stamp[topic] else {"clock_ns": self._clock.now().nanoseconds}
            self._queue.append((topic, data, stamp))
            return
        self._on_message(topic, data, None)

    def drain(self) -> int:
        """Write the queued messages (deferred mode); returns how many were taken."""
        n = 0
        while self._queue:
            topic, data, stamp = self._queue.popleft()
            self._on_message(topic, data, stamp)
            n += 1
        return n

    def _on_message(self, topic: str, data: bytes, info: Any) -> None:
        try:
            if self._canon is not None:
                data = self._canon.canonicalize(data, self._classes[topic])
            if self._use_stamp[topic]:
                log_ns = cdr_stamp_ns(data)
            else:
                log_ns = info["clock_ns"] if isinstance(info, Mapping) and "clock_ns" in info \
                    else self._clock.now().nanoseconds
            if self._publish_time == "source" and isinstance(info, Mapping) \
                    and info.get("source_timestamp"):
                pub_ns = int(info["source_timestamp"])
            else:
                pub_ns = log_ns
            ok = self._writer.write(topic, data, max(log_ns, 0), max(pub_ns, 0))
        except Exception:  # noqa: BLE001 - a bad message must never take the executor down
            with self._lock:
                self._errors[topic] += 1
            return
        if ok:
            with self._lock:
                self._counts[topic] += 1

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        with self._lock:
            return dict(self._counts)

    @property
    def errors(self) -> dict[str, int]:
        """Messages that could not be written (bad bytes, I/O error) per topic."""
        with self._lock:
            return dict(self._errors)

    @property
    def total(self) -> int:
        with self._lock:
            return sum(self._counts.values())

    def publisher_counts(self) -> dict[str, int]:
        """Publishers matched by each recording subscription (the recorder is ready when all are)."""
        return {name: sub.get_publisher_count() for name, sub in self._sub_by_topic.items()}

    def stop(self) -> None:
        """Destroy the subscriptions (idempotent); the writer stays open."""
        subs, self._subs = self._subs, []
        self._sub_by_topic = {}
        for sub in subs:
            try:
                self._node.destroy_subscription(sub)
            except Exception:  # noqa: BLE001 - node/context may already be gone at shutdown
                pass
