"""Read MCAP bags written by :class:`~obm_msgs_py.bag.writer.BagWriter` or by rosbag2's MCAP storage.

No ROS import (offline analysis runs without rclpy): messages are decoded by
``mcap_ros2.decoder`` from the schemas in the file. A file that is not a bag at all (missing,
empty, not MCAP, no header) raises :class:`BagFileError` with one line; a finalised file is read
through its summary, an unfinalised (killed-writer) one by a tolerant linear scan that stops at the
first incomplete record (``truncated``, ``tail_error`` say so).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, NamedTuple, Sequence

from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from .metadata import ROSBAG2_METADATA_NAME, load_metadata_yaml
from ..errors import UserError

__all__ = ["BagFileError", "BagMessage", "BagReader", "BagRecord", "TopicInfo"]


_MAGIC = b"\x89MCAP0\r\n"         # MCAP magic, format version '0'


class BagFileError(UserError, McapError, ValueError):
    """A file that cannot be read as a bag (missing, empty, not MCAP, corrupt); one-line message."""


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


# A corrupt tail can make the mcap/zstd/lz4 decoders raise almost anything; every such error ends
# the tolerant scan and is reported (``truncated``, ``tail_error``), never swallowed.
_TAIL_ERRORS = (Exception,)


# formats a user may take for a bag: (magic, what the error says)
_OTHER_FORMATS = ((b"SQLite format 3\x00", "it is an SQLite database, e.g. a rosbag2 .db3 bag; obm reads MCAP bags"),
                  (b"#ROSBAG V", "it is a ROS 1 bag; obm reads ROS 2 MCAP bags"))


def what_it_is(head: bytes, width: int = 16) -> str:
    """What the first bytes of a non-MCAP file are, for an error message: a known other format, a
    printable excerpt of text (JSON string escapes, at most ``width`` characters), or "binary data";
    never the raw bytes."""
    for magic, text in _OTHER_FORMATS:
        if head.startswith(magic):
            return text
    for cut in range(4):                         # a multi-byte UTF-8 character cut by the read
        try:
            text = head[:len(head) - cut].decode("utf-8")
        except UnicodeDecodeError:
            continue
        if text and all(c.isprintable() or c in "\n\r\t" for c in text):
            shown = json.dumps(text[:width], ensure_ascii=False) + ("..." if len(text) > width else "")
            return f"it starts with {shown}, not the MCAP magic"
        break
    return "it starts with binary data, not the MCAP magic"


def _reason(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


class BagReader:
    """Read a bag written by :class:`BagWriter` (or by rosbag2's MCAP storage).

    A finalised file is read through its summary (``mcap.reader.SeekingReader``).  A file without
    a valid footer (writer killed) is read by a linear scan that yields every complete record up
    to the first incomplete/corrupt one; ``finalized`` is False and ``truncated`` tells whether the
    scan hit a broken tail.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self._path = Path(path)
        try:
            self._stream = open(self._path, "rb")
        except FileNotFoundError:
            raise BagFileError(f"bag {self._path} does not exist") from None
        except IsADirectoryError:
            raise BagFileError(f"bag {self._path} is a directory; give the .mcap file") from None
        except OSError as exc:
            raise BagFileError(f"bag {self._path} cannot be opened: {exc.strerror}") from None
        try:
            self._open()
        except BaseException:
            self._stream.close()
            raise

    def _open(self) -> None:
        if os.fstat(self._stream.fileno()).st_size == 0:
            raise BagFileError(f"bag {self._path} is empty")
        head = self._stream.read(32)
        self._stream.seek(0)
        magic = head[:8]
        if magic[:5] != _MAGIC[:5] or magic[6:] != _MAGIC[6:]:
            raise BagFileError(f"{self._path} is not an MCAP file ({what_it_is(head)})")
        if magic[5:6] != _MAGIC[5:6]:
            v = magic[5:6].decode("latin-1")
            raise BagFileError(f"bag {self._path}: MCAP format version "
                               f"{repr(v) if v.isprintable() else f'byte 0x{magic[5]:02x}'} is not supported (allowed: 0)")
        self._seeking: SeekingReader | None = None
        self.truncated = False
        self.tail_error: str | None = None         # why the linear scan stopped (unfinalised files)
        self.summary_error: str | None = None      # why the summary could not be used
        try:
            reader = SeekingReader(self._stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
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
        except _TAIL_ERRORS as exc:       # no valid summary/footer: read what is there
            self.summary_error = _reason(exc)
            self._seeking = None
            self._summary = None
            self._scan()
        if self._header.profile != "ros2":
            raise BagFileError(f"bag {self._path}: MCAP profile {self._header.profile!r} is not a ROS 2 bag "
                               "(allowed: ros2)")
        if self._counts_by_channel is None:   # finalised but without statistics
            counts: dict[int, int] = {}
            for _s, ch, _m in self._iter_raw(log_time_order=False):
                counts[ch.id] = counts.get(ch.id, 0) + 1
            self._counts_by_channel = counts

    # ---- tolerant linear scan -----------------------------------------------------------------
    def _records(self) -> Iterator[Any]:
        """Records in file order up to the first incomplete one (chunks are expanded)."""
        with open(self._path, "rb") as f:
            it = iter(StreamReader(f, validate_crcs=True).records)
            while True:
                try:
                    rec = next(it)
                except StopIteration:
                    return
                except _TAIL_ERRORS as exc:
                    self.truncated = True
                    self.tail_error = _reason(exc)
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
            why = f" ({self.tail_error})" if self.tail_error else ""
            raise BagFileError(f"bag {self._path} is not an MCAP file (no MCAP header){why}")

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
            try:
                return [(m.name, dict(m.metadata)) for m in self._seeking.iter_metadata()]
            except _TAIL_ERRORS as exc:
                raise BagFileError(f"bag {self._path}: corrupt metadata record ({_reason(exc)})") from None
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
        try:
            return load_metadata_yaml(rec["serialized_metadata"])
        except ValueError as exc:
            raise BagFileError(f"bag {self._path}: {exc}") from None

    @property
    def custom_data(self) -> dict[str, str]:
        md = self.rosbag2_metadata() or {}
        return dict(md.get("custom_data") or {})

    def attachments(self) -> list[Attachment]:
        if self._seeking is not None:
            try:
                return list(self._seeking.iter_attachments())
            except _TAIL_ERRORS as exc:
                raise BagFileError(f"bag {self._path}: corrupt attachment ({_reason(exc)})") from None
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
        raw = self._iter_raw(topics, log_time_order=log_time_order)
        while True:
            try:
                schema, channel, message = next(raw)
            except StopIteration:
                return
            except _TAIL_ERRORS as exc:       # corrupt chunk in a finalised file (CRC, decompression)
                raise BagFileError(f"bag {self._path}: corrupt message data ({_reason(exc)})") from None
            decoded = None
            if decode:
                dec = decoders.get(channel.id)
                if dec is None:
                    try:
                        dec = factory.decoder_for(channel.message_encoding, schema)
                    except _TAIL_ERRORS as exc:
                        raise BagFileError(f"bag {self._path}: schema of {channel.topic} cannot be used "
                                           f"({_reason(exc)})") from None
                    if dec is None:
                        raise BagFileError(f"bag {self._path}: no ros2 decoder for channel {channel.topic} "
                                           f"(message encoding {channel.message_encoding!r})")
                    decoders[channel.id] = dec
                try:
                    decoded = dec(message.data)
                except _TAIL_ERRORS as exc:
                    raise BagFileError(f"bag {self._path}: message {message.sequence} on {channel.topic} "
                                       f"cannot be decoded ({_reason(exc)})") from None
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


def flushed_count(path, topic: str) -> int:
    """Messages on ``topic`` a bag being written holds so far: 0 while the file is missing or its
    first chunk is incomplete. (A file's size says nothing about samples: the attachments come first.)"""
    try:
        with BagReader(path) as r:
            return sum(1 for _ in r.messages(topic, decode=False))
    except (BagFileError, OSError):
        return 0
