"""Stream the messages of an MCAP file in bounded memory, and stop cleanly at damage.

The top-level records are framed here in one pass that needs no summary section, so a file
whose writer was killed mid-run reads as far as it goes; each is read whole (its opcode and
length, then its body: two reads), the data section's CRC is checked at its end, as the
``mcap`` library's non-seeking :class:`~mcap.stream_reader.StreamReader` does with
``validate_crcs=True``, and the records are parsed by the library's own record classes (a
chunk's fixed header by ``struct``). The library's stream reader reads each field through
several Python calls, which was a fifth of ``gimbalctl report``'s time; otherwise it is
followed step by step (magic at both ends, the same records, indexes and attachments skipped).
What the library lacks, written here:

- a bound on a chunk's *decompressed* size: the library inflates a chunk to the size its header
  states, however large (a 39 kB file can ask for 1.2 GB); here a chunk stating more than
  ``max_chunk_bytes`` is refused before it is inflated, and one that inflates past its stated
  size is stopped at that size (:class:`ChunkTooLargeError`);
- messages inside a chunk are parsed one at a time from the inflated bytes (one ``struct``
  read per record, no list of every record of the chunk), and only the channels asked for are
  sliced out;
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
from mcap.exceptions import EndOfFile, InvalidMagic
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
    Statistics,
)
from mcap.stream_reader import CRCValidationError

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


MAGIC = b"\x89MCAP0\r\n"
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end time, uncompressed size, CRC, compression
_PARSED: dict[int, Any] = {
    int(Opcode.HEADER): Header,
    int(Opcode.SCHEMA): Schema,
    int(Opcode.CHANNEL): Channel,
    int(Opcode.METADATA): Metadata,
    int(Opcode.STATISTICS): Statistics,
    int(Opcode.DATA_END): DataEnd,
    int(Opcode.FOOTER): Footer,
}  # (the others: message indexes, chunk indexes, attachments, summary offsets: skipped)
_CHUNK_OP, _DATA_END_OP, _FOOTER_OP = int(Opcode.CHUNK), int(Opcode.DATA_END), int(Opcode.FOOTER)


class _TooLargeError(Exception):
    """A record's length is over the limit (``offset`` of its header, ``opcode``, ``length``)."""

    def __init__(self, offset: int, opcode: int, length: int) -> None:
        super().__init__(offset, opcode, length)
        self.offset, self.opcode, self.length = offset, opcode, length


def _chunk_record(body: bytes) -> Chunk:
    """A Chunk record's body parsed (the library's field order; bytes after the records, a
    later version's fields, ignored as the library does)."""
    start, end, size, crc, name_len = _CHUNK_HEAD.unpack_from(body, 0)
    at = _CHUNK_HEAD.size + name_len
    compression = str(body[_CHUNK_HEAD.size : at], "utf-8")
    (records,) = struct.unpack_from("<Q", body, at)
    at += 8
    if at + records > len(body):
        raise ValueError(f"a chunk's records ({records} bytes) run past the end of its record")
    return Chunk(
        compression=compression,
        data=body[at : at + records],
        message_start_time=start,
        message_end_time=end,
        uncompressed_crc=crc,
        uncompressed_size=size,
    )


def _records(f: _Exact, limit: int) -> Iterator[Any]:
    """The file's top-level records in order, as the library's stream reader gives them with
    ``emit_chunks`` and ``validate_crcs`` (None for a skipped one); raises EndOfFile at a
    short read, :class:`_TooLargeError`, InvalidMagic, CRCValidationError or a parsing error."""
    magic = f.read(len(MAGIC))
    if magic != MAGIC:
        raise InvalidMagic(tuple(magic))
    crc = zlib.crc32(magic)  # (the data section's, from the start of the file)
    while True:
        head = f.read(9)
        opcode, length = _HEAD.unpack(head)
        if length > limit:
            raise _TooLargeError(f.pos - 9, opcode, length)
        body = f.read(length)
        if opcode == _CHUNK_OP:
            record: Any = _chunk_record(body)
        elif opcode == _MESSAGE_OP:
            record = Message.read(ReadDataStream(io.BytesIO(body)), length)
        elif opcode in _PARSED:
            record = _PARSED[opcode].read(ReadDataStream(io.BytesIO(body)))
            if opcode == _DATA_END_OP and record.data_section_crc not in (0, crc):
                raise CRCValidationError(record.data_section_crc, crc, record)
        else:
            record = None
        crc = zlib.crc32(body, zlib.crc32(head, crc))
        yield record
        if opcode == _FOOTER_OP:
            magic = f.read(len(MAGIC))
            if magic != MAGIC:
                raise InvalidMagic(tuple(magic))
            return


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
        data = _unzstd(zstd, chunk.data, stated)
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


def _unzstd(zstd: Any, compressed: bytes, stated: int) -> bytes:
    """A zstd chunk inflated to at most ``stated`` + 1 bytes (more: past what it states)."""
    import zstandard

    declared = zstandard.frame_content_size(compressed)
    if declared in (-1, stated):  # (unknown, as foxglove-sdk writes, or the stated size)
        try:  # (one call; the output buffer is ``stated`` bytes, so bounded)
            return zstd.decompress(compressed, max_output_size=stated)
        except zstandard.ZstdError:
            pass  # (corrupt, or more than stated: the stream read below tells which)
    with zstd.stream_reader(compressed) as reader:  # (never more than stated + 1 bytes)
        data = reader.read(stated + 1)
        pieces = [data]
        while data and sum(map(len, pieces)) <= stated:  # (a short read: read on)
            data = reader.read(stated + 1 - sum(map(len, pieces)))
            pieces.append(data)
    return pieces[0] if len(pieces) == 1 else b"".join(pieces)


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
        self._file.f.seek(0)
        self._file.pos = 0
        records = _records(self._file, self.limit)
        self.read_to = 8  # (the magic: checked by the caller, and again here)
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except EndOfFile:
                self._stopped(True, "the file ends inside a record")
                return
            except _TooLargeError as big:
                if big.offset + 9 + big.length > self.size:  # (the placeholder of an open chunk)
                    self._stopped(True, "the file ends inside an unfinished record")
                    return
                opcode = big.opcode
                name = Opcode(opcode).name if opcode in set(Opcode) else f"opcode {opcode}"
                raise ChunkTooLargeError(
                    f"a {name} record of {big.length} bytes, more than the limit of {self.limit}"
                ) from None
            except Exception as exc:  # CRC, magic and the library's parsing errors
                self._stopped(False, _what(exc))
                return
            if record is None:  # (a skipped record: an index, an attachment)
                pass
            elif isinstance(record, Chunk):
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
        record: opcode, length and (for a message) its channel; a message on the channel of
        the run, or on the last unwanted channel seen (``/tf`` between the cycles), costs a
        comparison and a slice, or a comparison and a count."""
        end, at = len(data), 0
        head, first = _HEAD.unpack_from, _MESSAGE_HEAD.unpack_from
        counts, keep, channels = self.counts, self._keep, self.channels
        out: list[Run] = []
        run: list[bytes] = []
        add = run.append
        run_id, held = -1, 0  # (the channel of ``run``; messages in ``out`` and ``run``)
        skip_id, skipped = -1, 0  # (the last unwanted channel; its messages not yet counted)
        while at < end:
            try:
                opcode, length, channel_id = first(data, at)
            except struct.error:  # (fewer than 11 bytes left)
                if at + 9 > end:
                    raise ValueError("a record header runs past the end of its chunk") from None
                (opcode, length), channel_id = head(data, at), -1
            body = at + 9
            at = body + length
            if at > end:
                raise ValueError("a record runs past the end of its chunk")
            if opcode == _MESSAGE_OP:
                if length < _MESSAGE_MIN:
                    raise ValueError("a message record shorter than its header")
                if channel_id == run_id:
                    add(data[body + _MESSAGE_MIN : at])
                    held += 1
                    if held >= PART:
                        counts[run_id] += len(run)
                        yield out
                        out, run, run_id, held = [], [], -1, 0
                    continue
                if channel_id == skip_id:
                    skipped += 1
                    continue
                wanted = keep.get(channel_id)
                if wanted is None:
                    raise ValueError(f"a message on channel {channel_id}, never declared")
                if not wanted:
                    if skipped:
                        counts[skip_id] += skipped
                    skip_id, skipped = channel_id, 1
                    continue
                if run:
                    counts[run_id] += len(run)
                run = [data[body + _MESSAGE_MIN : at]]
                add = run.append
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
        if skipped:
            counts[skip_id] += skipped
        if out:
            yield out


def _what(exc: Exception) -> str:
    text = str(exc)
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
