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

__all__ = ["MAX_CHUNK_BYTES", "PART", "ChunkTooLargeError", "Run", "Scan", "Stop"]

#: The largest chunk (decompressed) or record read, bytes. gimbalctl's writer closes a chunk
#: at 1 MB (foxglove-sdk's default ``chunk_size``) or every flush, whichever comes first.
MAX_CHUNK_BYTES = 16 * 2**20

#: Messages handed over at once, at most.
PART = 4096

#: One channel and the bytes of consecutive messages on it.
Run = tuple[Channel, list[bytes]]

_HEAD = struct.Struct("<BQ")  # opcode, record length
# a record's head and, for a message, its first field (then sequence, log and publish time)
_MESSAGE_HEAD = struct.Struct("<BQH")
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


def _inflate(chunk: Chunk, limit: int, zstd: Any = None) -> bytes:
    """The chunk's records, decompressed to at most its stated size (<= ``limit``);
    ``zstd``: a ``zstandard.ZstdDecompressor`` to reuse (one is made when None)."""
    stated = chunk.uncompressed_size
    if stated > limit:
        raise ChunkTooLargeError(
            f"a chunk states {stated} bytes decompressed, more than the limit of {limit}"
        )
    if chunk.compression == "":
        data = chunk.data
    elif chunk.compression == "zstd":
        if zstd is None:
            import zstandard

            zstd = zstandard.ZstdDecompressor()
        # (a stream read to the stated size: ``decompress`` would allocate whatever size the
        # zstd frame's own header states)
        out = io.BytesIO()
        with zstd.stream_reader(io.BytesIO(chunk.data)) as reader:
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
        self._zstd: Any = None

    def _channel(self, channel: Channel) -> None:
        self.channels.setdefault(channel.id, channel)
        self.counts.setdefault(channel.id, 0)
        self._keep[channel.id] = bool(self.wanted(self.channels[channel.id]))

    def messages(self) -> Iterator[list[Run]]:
        """The messages on wanted channels, in file order, as lists of runs (a :data:`Run`:
        one channel and the bytes of its consecutive messages, those of other channels
        between them left out), one list per chunk (or top-level message) or per
        :data:`PART` messages of a chunk; the others only counted. Ends at the footer, or
        early (see :attr:`stop`); raises :class:`ChunkTooLargeError` for an oversized chunk
        or record."""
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
                    if record.compression == "zstd" and self._zstd is None:
                        import zstandard

                        self._zstd = zstandard.ZstdDecompressor()
                    yield from self._chunk(_inflate(record, self.limit, self._zstd))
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
                    yield [(channel, [record.data])]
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

    def _chunk(self, data: bytes) -> Iterator[list[Run]]:
        """The chunk's wanted messages as runs, in lists of at most :data:`PART` messages
        (bounded memory even for a chunk of many tiny messages). One ``struct`` read per
        record: opcode, length and (for a message) its channel."""
        end, at = len(data), 0
        head, first = _HEAD.unpack_from, _MESSAGE_HEAD.unpack_from
        counts, keep, channels = self.counts, self._keep, self.channels
        out: list[Run] = []
        run: list[bytes] = []
        run_id, held = -1, 0  # (the channel of ``run``; messages in ``out`` and ``run``)
        while at < end:
            if at + 11 <= end:
                opcode, length, channel_id = first(data, at)
            elif at + 9 <= end:
                (opcode, length), channel_id = head(data, at), -1
            else:
                raise ValueError("a record header runs past the end of its chunk")
            body = at + 9
            at = body + length
            if at > end:
                raise ValueError("a record runs past the end of its chunk")
            if opcode == _MESSAGE_OP:
                if length < _MESSAGE_MIN:
                    raise ValueError("a message record shorter than its header")
                if channel_id == run_id:
                    run.append(data[body + _MESSAGE_MIN : at])
                    held += 1
                    if held >= PART:
                        counts[run_id] += len(run)
                        yield out
                        out, run, run_id, held = [], [], -1, 0
                    continue
                wanted = keep.get(channel_id)
                if wanted is None:
                    raise ValueError(f"a message on channel {channel_id}, never declared")
                if not wanted:
                    counts[channel_id] += 1
                    continue
                if run:
                    counts[run_id] += len(run)
                run = [data[body + _MESSAGE_MIN : at]]
                run_id = channel_id
                out.append((channels[channel_id], run))
                held += 1
                if held >= PART:
                    counts[run_id] += 1
                    yield out
                    out, run, run_id, held = [], [], -1, 0
            elif opcode in (_CHANNEL_OP, _SCHEMA_OP):
                stream = ReadDataStream(io.BytesIO(data[body:at]))
                if opcode == _CHANNEL_OP:
                    self._channel(Channel.read(stream))
                else:
                    self._other(Schema.read(stream))
        if run:
            counts[run_id] += len(run)
        if out:
            yield out


def _what(exc: Exception) -> str:
    text = str(exc)
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
