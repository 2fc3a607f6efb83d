"""Stream the messages of an MCAP file in bounded memory, and stop cleanly at damage.

The top-level records come from the ``mcap`` library's non-seeking
:class:`~mcap.stream_reader.StreamReader` (``emit_chunks=True``, ``validate_crcs=True``: the
data section's CRC; its record parsers), so a file without its summary section (a writer
killed mid-run) reads as far as it goes. What the library lacks, written here:

- a bound on a chunk's *decompressed* size: the library inflates a chunk to the size its header
  states, however large (a 39 kB file can ask for 1.2 GB); here a chunk stating more than
  ``max_chunk_bytes`` is refused before it is inflated, and one that inflates past its stated
  size is stopped at that size (:class:`ChunkTooLargeError`);
- messages inside a chunk are parsed one at a time from the inflated bytes (``struct`` at
  offsets, no list of every record of the chunk), and only the channels asked for are sliced
  out;
- a short read is the end of the file (the library's stream returns the short data and fails
  later with a confusing error); the offset of the end of the last complete record is kept, so
  a cut or damaged file says where reading stopped (:attr:`Scan.stop`).

Owns :class:`Scan`, :class:`Stop`, :class:`ChunkTooLargeError` and :data:`MAX_CHUNK_BYTES`.
Imports the ``mcap`` library and its optional decompressors only.
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import IO, Any

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, RecordLengthLimitExceeded
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader

__all__ = ["MAX_CHUNK_BYTES", "PART", "ChunkTooLargeError", "Scan", "Stop"]

#: The largest chunk (decompressed) or record read, bytes. gimbalctl's writer closes a chunk
#: at 1 MB (foxglove-sdk's default ``chunk_size``) or every flush, whichever comes first.
MAX_CHUNK_BYTES = 16 * 2**20

#: Messages handed over at once, at most.
PART = 4096

_HEAD = struct.Struct("<BQ")  # opcode, record length
_CHANNEL_ID = struct.Struct("<H")  # a message's first field (then sequence, log, publish time)
_MESSAGE_MIN = 2 + 4 + 8 + 8
_MESSAGE_OP, _CHANNEL_OP, _SCHEMA_OP = int(Opcode.MESSAGE), int(Opcode.CHANNEL), int(Opcode.SCHEMA)


class ChunkTooLargeError(Exception):
    """A chunk (or record) larger than the limit: refused, not inflated."""


@dataclass(frozen=True)
class Stop:
    """Where and why reading stopped early: ``offset`` (bytes: the end of the last complete
    record, everything before it was read), ``size`` (the file's bytes), ``cut`` (True: the
    file ends mid-record, as when its writer was killed; False: damaged there), ``why``."""

    offset: int
    size: int
    cut: bool
    why: str


_SKIPPED = frozenset(
    {
        Opcode.MESSAGE_INDEX,
        Opcode.CHUNK_INDEX,
        Opcode.ATTACHMENT,
        Opcode.ATTACHMENT_INDEX,
        Opcode.METADATA_INDEX,
        Opcode.SUMMARY_OFFSET,
    }
)


class _Reader(StreamReader):
    """The library's stream reader, skipping the records a single pass does not use (indexes,
    attachments) instead of parsing them (message indexes list every message again)."""

    def _read_record(self, opcode: int, length: int) -> Any:
        if opcode in _SKIPPED:
            self._stream.read(length)
            return None
        return super()._read_record(opcode, length)


class _Exact:
    """A file whose reads are all-or-nothing: a short read is the end of the file."""

    def __init__(self, f: IO[bytes]) -> None:
        self.f = f
        self.pos = 0

    def read(self, n: int) -> bytes:
        data = self.f.read(n)
        self.pos += len(data)
        if len(data) < n:
            raise EndOfFile()
        return data


def _inflate(chunk: Chunk, limit: int) -> bytes:
    """The chunk's records, decompressed to at most its stated size (<= ``limit``)."""
    stated = chunk.uncompressed_size
    if stated > limit:
        raise ChunkTooLargeError(
            f"a chunk states {stated} bytes decompressed, more than the limit of {limit}"
        )
    if chunk.compression == "":
        data = chunk.data
    elif chunk.compression == "zstd":
        import zstandard

        out = io.BytesIO()
        with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(chunk.data)) as reader:
            while out.tell() <= stated:
                piece = reader.read(min(stated + 1 - out.tell(), 1 << 20))
                if not piece:
                    break
                out.write(piece)
        data = out.getvalue()
    elif chunk.compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=stated + 1)
    else:
        raise ValueError(f"unknown chunk compression {chunk.compression!r}")
    if len(data) > stated:
        raise ChunkTooLargeError(f"a chunk inflates past the {stated} bytes it states")
    if len(data) != stated:
        raise ValueError(f"a chunk inflates to {len(data)} bytes, not the {stated} it states")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("chunk CRC mismatch")
    return data


class Scan:
    """One pass over an MCAP file: iterate :meth:`messages`; then :attr:`stop` says whether
    (and where) it ended early.

    Parameters
    ----------
    f : binary file
        Positioned at the start (the magic).
    size : int
        The file's size, bytes (to tell a cut from an oversized record).
    wanted : callable
        ``wanted(channel) -> bool``: the channels whose message bytes are handed out; the others
        are only counted.
    max_chunk_bytes : int
        The largest chunk (decompressed) or record accepted; larger raises
        :class:`ChunkTooLargeError`.

    Attributes (growing as it reads): ``channels``, ``schemas`` (id -> record), ``counts``
    (channel id -> messages), ``metadata`` (name -> first record's dict), ``statistics``
    (the summary's, or None), ``footer`` (seen), ``stop`` (:class:`Stop` or None), ``read_to``
    (bytes: end of the last complete record).
    """

    def __init__(
        self,
        f: IO[bytes],
        size: int,
        wanted: Callable[[Channel], bool],
        max_chunk_bytes: int = MAX_CHUNK_BYTES,
    ) -> None:
        self._file = _Exact(f)
        self.size = size
        self.wanted = wanted
        self.limit = max_chunk_bytes
        self.channels: dict[int, Channel] = {}
        self.schemas: dict[int, Schema] = {}
        self.counts: dict[int, int] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.statistics: Statistics | None = None
        self.footer = False
        self.stop: Stop | None = None
        self.read_to = 0
        self._keep: dict[int, bool] = {}

    def _channel(self, channel: Channel) -> None:
        self.channels.setdefault(channel.id, channel)
        self.counts.setdefault(channel.id, 0)
        self._keep[channel.id] = bool(self.wanted(self.channels[channel.id]))

    def messages(self) -> Iterator[list[tuple[Channel, bytes]]]:
        """Lists of (channel, message bytes) of the messages on wanted channels, in file order,
        one list per chunk (or top-level message); the others only counted. Ends at the
        footer, or early (see :attr:`stop`); raises :class:`ChunkTooLargeError` for an
        oversized chunk or record."""
        reader = _Reader(
            self._file,  # type: ignore[arg-type]  # any object with read() does
            emit_chunks=True,
            validate_crcs=True,
            record_size_limit=self.limit,
        )
        records = reader.records
        self.read_to = 8  # (the magic: checked by the caller, and by the library again)
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except EndOfFile:
                self._stopped(True, "the file ends inside a record")
                return
            except RecordLengthLimitExceeded:
                start = self._file.pos - 9  # (the library read just the record's header)
                self._file.f.seek(start)
                opcode, length = _HEAD.unpack(self._file.f.read(9))
                if start + 9 + length > self.size:  # (the placeholder of an open chunk)
                    self._stopped(True, "the file ends inside an unfinished record")
                    return
                name = Opcode(opcode).name if opcode in set(Opcode) else f"opcode {opcode}"
                raise ChunkTooLargeError(
                    f"a {name} record of {length} bytes, more than the limit of {self.limit}"
                ) from None
            except Exception as exc:  # the library's CRC, magic and parsing errors
                self._stopped(False, _what(exc))
                return
            if isinstance(record, Chunk):
                try:
                    yield from self._chunk(_inflate(record, self.limit))
                except ChunkTooLargeError:
                    raise
                except Exception as exc:  # zstd/lz4 errors, CRC, a malformed inner record
                    self._stopped(False, _what(exc))
                    return
            elif isinstance(record, Message):
                try:
                    channel = self._counted(record.channel_id)
                except ValueError as exc:
                    self._stopped(False, _what(exc))
                    return
                if self._keep[record.channel_id]:
                    yield [(channel, record.data)]
            else:
                self._other(record)
            self.read_to = self._file.pos

    def _stopped(self, cut: bool, why: str) -> None:
        self.stop = Stop(self.read_to, self.size, cut, why)

    def _counted(self, channel_id: int) -> Channel:
        channel = self.channels.get(channel_id)
        if channel is None:
            raise ValueError(f"a message on channel {channel_id}, never declared")
        self.counts[channel_id] = self.counts.get(channel_id, 0) + 1
        return channel

    def _other(self, record: object) -> None:
        if isinstance(record, Schema):
            self.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self._channel(record)
        elif isinstance(record, Metadata):
            self.metadata.setdefault(record.name, dict(record.metadata))
        elif isinstance(record, Statistics):
            self.statistics = record
        elif isinstance(record, Footer):
            self.footer = True

    def _chunk(self, data: bytes) -> Iterator[list[tuple[Channel, bytes]]]:
        """The chunk's wanted messages, in lists of at most :data:`PART` (bounded memory even
        for a chunk of many tiny messages)."""
        view, end, at = memoryview(data), len(data), 0
        head, message = _HEAD.unpack_from, _CHANNEL_ID.unpack_from
        counts, keep, channels = self.counts, self._keep, self.channels
        out: list[tuple[Channel, bytes]] = []
        while at < end:
            if at + 9 > end:
                raise ValueError("a record header runs past the end of its chunk")
            opcode, length = head(view, at)
            body = at + 9
            at = body + length
            if at > end:
                raise ValueError("a record runs past the end of its chunk")
            if opcode == _MESSAGE_OP:
                if length < _MESSAGE_MIN:
                    raise ValueError("a message record shorter than its header")
                (channel_id,) = message(view, body)
                if channel_id not in channels:
                    raise ValueError(f"a message on channel {channel_id}, never declared")
                counts[channel_id] += 1
                if keep[channel_id]:
                    out.append((channels[channel_id], data[body + _MESSAGE_MIN : at]))
                    if len(out) >= PART:
                        yield out
                        out = []
            elif opcode in (_CHANNEL_OP, _SCHEMA_OP):
                stream = ReadDataStream(io.BytesIO(view[body:at]))
                if opcode == _CHANNEL_OP:
                    self._channel(Channel.read(stream))
                else:
                    self._other(Schema.read(stream))
        if out:
            yield out


def _what(exc: Exception) -> str:
    text = str(exc)
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
