"""``mcap.writer.Writer`` with a message path that builds the Message record in one pack.

The ``mcap`` package (pinned 1.6.0) writes each message through a ``Message`` dataclass and six
field-by-field writes with a seek back for the record length: about 3 µs a message here, most of a
bag recorder's own cost per message. :class:`ChunkedWriter` writes the same record (opcode 0x05,
length, channel_id u16, sequence u32, log_time u64, publish_time u64, data; MCAP specification,
"Message") with one ``struct`` pack, and keeps the same chunk message index, chunk time range and
file statistics as the package does, so the file is byte for byte the package's
(``tests/test_msgs_bag.py`` holds it against ``mcap.writer.Writer``). A chunk's message indexes are
kept as flat ``array('Q')`` of (log time, offset) and written with one copy: the package writes
two fields per message in Python when it closes a chunk, ~1–3 ms with the interpreter lock held for
a chunk of 4,000 messages, enough for a 1 kHz sampling thread to miss an instant (measured).
Everything else (schemas, channels, chunks, compression, summary) is the package's own code.

It reads three of the package's private attributes (``_Writer__statistics``,
``_Writer__chunk_builder``, ``_Writer__chunk_size``) and calls its ``_Writer__finalize_chunk``;
a version of ``mcap`` without them is refused at construction, not written wrongly.
"""
from __future__ import annotations

import struct
import sys
from array import array

from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import Writer

__all__ = ["ChunkedWriter"]

_HEAD = struct.Struct("<BQHIQQ")      # opcode, record length, channel_id, sequence, log_time, publish_time
_FIELDS = _HEAD.size - 9              # the record's fixed fields after opcode and length: 22 bytes
_LITTLE = sys.byteorder == "little"


class _PackedIndex(MessageIndex):
    """A chunk's MessageIndex whose ``records`` are a flat ``array('Q')``: time, offset, time, ..."""

    def write(self, stream) -> None:
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(self.records) * 8)          # 16 bytes per (log time, offset)
        flat = self.records if _LITTLE else array("Q", self.records)
        if not _LITTLE:
            flat.byteswap()
        stream.write(flat.tobytes())
        stream.finish_record()


class ChunkedWriter(Writer):
    """:class:`mcap.writer.Writer` (chunked) whose :meth:`add_message` packs the record at once."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        missing = [a for a in ("_Writer__statistics", "_Writer__chunk_builder", "_Writer__chunk_size",
                               "_Writer__finalize_chunk") if not hasattr(self, a)]
        if missing or self._Writer__chunk_builder is None:
            raise RuntimeError("ChunkedWriter needs a chunked mcap 1.6 Writer (private attributes "
                               f"{', '.join(missing) or 'chunk builder'} not found)")
        self._stats = self._Writer__statistics
        self._chunk = self._Writer__chunk_builder
        self._limit = self._Writer__chunk_size

    def add_message(self, channel_id: int, log_time: int, data, publish_time: int, sequence: int = 0) -> None:
        """The MCAP Message record of ``data`` (bytes-like, written as is) in the current chunk."""
        st = self._stats
        if st.message_count == 0 or log_time < st.message_start_time:
            st.message_start_time = log_time
        if log_time > st.message_end_time:
            st.message_end_time = log_time
        st.channel_message_counts[channel_id] += 1
        st.message_count += 1
        cb = self._chunk
        if cb.num_messages == 0 or log_time < cb.message_start_time:
            cb.message_start_time = log_time
        if log_time > cb.message_end_time:
            cb.message_end_time = log_time
        buf = cb.record_writer._buffer            # replaced by a new BytesIO at each chunk's end
        index = cb.message_indices.get(channel_id)
        if index is None:
            index = cb.message_indices[channel_id] = _PackedIndex(channel_id=channel_id, records=array("Q"))
        index.records.extend((log_time, buf.tell()))
        cb.num_messages += 1
        buf.write(_HEAD.pack(Opcode.MESSAGE, _FIELDS + len(data), channel_id, sequence, log_time, publish_time))
        buf.write(data)
        if buf.tell() > self._limit:
            self._Writer__finalize_chunk()
