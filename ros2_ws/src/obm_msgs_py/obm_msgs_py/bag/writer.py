"""Write MCAP bags the way rosbag2's MCAP storage plugin (Jazzy) writes them.

:class:`BagWriter` — profile ``ros2``, one schema per message type (encoding ``ros2msg``, the
complete definition of :mod:`obm_msgs_py.schema`), one channel per topic (message encoding ``cdr``,
channel metadata ``offered_qos_profiles`` and ``topic_type_hash``), payloads written exactly as
given, per-channel sequence numbers, chunked with message indexes, statistics and summary, and
a ``rosbag2`` metadata record with ``serialized_metadata`` (bag metadata version 9,
:mod:`.metadata`) written at open and again at close, like ``rosbag2_cpp::SequentialWriter``.
See docs/bags.md for what matches rosbag2 and what does not.
"""
from __future__ import annotations

import errno
import os
import threading
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version as _pkg_version
from pathlib import Path
from typing import Any, Iterable, Mapping

import yaml
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, IndexType

from ..convert import CdrCanonicalizer, cdr_stamp_ns, has_leading_stamp, serialize
from ..qos import publisher_qos, qos_profiles_to_yaml
from ..schema import MessageDefinitionCache
from ..topics import TOPICS, normalize_type
from .mcap_writer import ChunkedWriter
from .metadata import ROSBAG2_METADATA_NAME, bag_metadata, dump_metadata_yaml

__all__ = ["BagWriter"]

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
        self.limit: int | None = None     # fault injection: the file cannot grow beyond this [bytes]

    def write(self, data: bytes | bytearray | memoryview) -> int:
        mv = memoryview(data)
        n = len(mv)
        if self.limit is not None and self._pos + n > self.limit:
            room = max(0, self.limit - self._pos)        # what a full disk takes, then ENOSPC
            self._f.write(mv[:room])
            self._pos += room
            raise OSError(errno.ENOSPC, f"{os.strerror(errno.ENOSPC)} (simulated)")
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
        self._write_error: str | None = None
        self._refused = 0

        self._path.parent.mkdir(parents=True, exist_ok=True)
        self._sink = _FileSink(self._path, overwrite)
        try:
            self._writer = ChunkedWriter(self._sink, chunk_size=chunk_size, compression=comp,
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
    def write_error(self) -> str | None:
        """The I/O error that stopped the bag (disk full, ...), or None. After it the file holds the
        chunks written before it (readable like a killed recording) and nothing more is written."""
        return self._write_error

    @property
    def refused_after_error(self) -> int:
        """Messages given to :meth:`write` after the write error (not written, not an exception).
        The messages of the chunk that failed are lost too: compare what was offered with what
        the file holds (:func:`flushed_count`, or reading it back) for the exact loss."""
        return self._refused

    def limit_space(self, free_bytes: int) -> None:
        """Fault injection: from now on the disk has ``free_bytes`` left; writing beyond fails with
        ENOSPC like a full disk (the rig's 'disk full' fault)."""
        with self._lock:
            if self._enter():
                try:
                    self._writer.flush()        # what was written so far is on the disk already
                finally:
                    self._leave()
            self._sink.limit = self._sink.tell() + int(free_bytes)

    def _fail(self, exc: OSError) -> None:
        """A write error: stop writing, keep the file as it is (see :attr:`write_error`)."""
        self._write_error = f"{type(exc).__name__}: {exc}"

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
        """Start a mutating operation; False when the writer is closed or stopped by a write error."""
        if self._closed or self._close_pending or self._write_error is not None:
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
                if self._write_error is not None and not self._closed:
                    self._refused += 1
                else:
                    self._dropped += 1
                return False
            try:
                t = self._topics.get(topic)
                if t is None:
                    raise KeyError(f"topic {topic!r} not added to bag {self._path}")
                t.sequence += 1
                seq = t.sequence if sequence is None else int(sequence)
                try:
                    self._writer.add_message(channel_id=t.channel_id, log_time=log_time_ns,
                                             data=bytes(data), publish_time=publish_time_ns,
                                             sequence=seq)
                except OSError as exc:          # disk full, I/O error: the rig goes on, the bag stops
                    self._fail(exc)
                    self._refused += 1
                    return False
                t.count += 1
                self._message_count += 1
                self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
                self._end_ns = log_time_ns if self._end_ns is None else max(self._end_ns, log_time_ns)
                return True
            finally:
                self._leave()

    def write_many(self, items: list[tuple[str, bytes, int]]) -> int:
        """:meth:`write` of each ``(topic, data, log_time_ns)`` in order, the publish time equal to
        the log time, under one lock (a recorder's drain: ~1.5 µs a message less than one
        :meth:`write` each, measured). The file, the counts and the sequences are those of the calls
        one by one. Every item is checked (topic added, time non-negative) before any is written, so
        a bad one raises with nothing written. Returns how many were written: the first ones; after
        a write error the rest are refused, after a close dropped, as :meth:`write` counts them. An
        item that raises otherwise (as :meth:`write` would) ends the call; :attr:`message_count` has
        grown by the items written before it."""
        topics = self._topics
        for topic, _data, log_ns in items:
            if topic not in topics:
                raise KeyError(f"topic {topic!r} not added to bag {self._path}")
            if log_ns < 0:
                raise ValueError("MCAP timestamps must be non-negative")
        with self._lock:
            if not self._enter():
                if self._write_error is not None and not self._closed:
                    self._refused += len(items)
                else:
                    self._dropped += len(items)
                return 0
            written = 0
            lo = hi = None
            try:
                add = self._writer.add_message
                for topic, data, log_ns in items:
                    t = topics[topic]
                    t.sequence += 1
                    log_ns = int(log_ns)
                    try:
                        add(t.channel_id, log_ns, bytes(data), log_ns, t.sequence)
                    except OSError as exc:      # disk full, I/O error: the rig goes on, the bag stops
                        self._fail(exc)
                        self._refused += len(items) - written
                        break
                    t.count += 1
                    written += 1
                    if lo is None or log_ns < lo:
                        lo = log_ns
                    if hi is None or log_ns > hi:
                        hi = log_ns
                return written
            finally:                # also when an item raises (as write would): message_count tells how far
                if written:
                    self._message_count += written
                    self._start_ns = lo if self._start_ns is None else min(self._start_ns, lo)
                    self._end_ns = hi if self._end_ns is None else max(self._end_ns, hi)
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
            if self._write_error is not None:
                return                      # the bag stopped at a write error (see write_error)
            if not self._enter():
                raise RuntimeError(f"bag {self._path} is closed")
            try:
                self._writer.add_metadata(name=name, data=record)
            except OSError as exc:
                self._fail(exc)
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
            except OSError as exc:
                self._fail(exc)
            finally:
                self._leave()

    # ---- rosbag2 metadata ----------------------------------------------------------------------
    def rosbag2_metadata(self) -> dict[str, Any]:
        """The BagMetadata (version 9) as plain data, in rosbag2's key order."""
        with self._lock:
            return bag_metadata(
                file_name=self._path.name, start_ns=self._start_ns, end_ns=self._end_ns,
                message_count=self._message_count,
                topics=[({"name": t.name, "type": t.type, "serialization_format": "cdr",
                          "offered_qos_profiles": t.qos_list, "type_description_hash": t.type_hash}, t.count)
                        for t in self._topics.values()],
                custom_data=self._custom_data, ros_distro=self._ros_distro)

    def rosbag2_metadata_yaml(self) -> str:
        """A ``metadata.yaml`` document (``rosbag2_bagfile_information: ...``) for this file, for
        a rosbag2 bag directory; rosbag2 Jazzy also reads single MCAP files without one."""
        return dump_metadata_yaml({"rosbag2_bagfile_information": self.rosbag2_metadata()}) + "\n"

    def _write_rosbag2_metadata(self) -> None:
        text = dump_metadata_yaml(self.rosbag2_metadata())
        self._writer.add_metadata(name=ROSBAG2_METADATA_NAME, data={"serialized_metadata": text})

    # ---- closing -----------------------------------------------------------------------------
    def _do_close(self) -> None:
        self._closed = True
        try:
            if self._write_error is None:       # after a write error the file stays as the disk left it
                self._write_rosbag2_metadata()
                self._writer.finish()
        except OSError as exc:
            self._fail(exc)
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
