"""Read a gimbalctl MCAP recording back, in one streaming pass and bounded memory.

:func:`scan_recording` walks the file once (:class:`~.mcapstream.Scan`: the ``mcap``
library's stream reader, CRCs checked, chunks inflated to at most
:data:`~.mcapstream.MAX_CHUNK_BYTES`), checks every field it uses (:mod:`.fields`) and hands
the cycles to a sink in batches of arrays of :data:`BATCH` cycles, the events and health reads
one by one; memory stays bounded by a batch and a chunk, whatever the file's size.
:func:`read_recording` is that pass into one :class:`Recording` of arrays (its memory grows
with the file: about 180 bytes per cycle).

A file that is cut short (its writer was killed: no summary, an unfinished chunk) or damaged
(a CRC mismatch, a broken record) is read up to the damage; :attr:`ReadInfo.stop` says where
and why, and :meth:`ReadInfo.stop_text` says it in one line. What cannot be read as a
gimbalctl recording (not MCAP, a field of the wrong type or range, a chunk larger than the
limit, counts that disagree with the file's statistics) raises
:class:`~gimbalctl.errors.InputError` naming the file, the topic, the message and the field.

Owns :class:`CycleColumns`, :class:`Recording`, :class:`Cycles`, :class:`ReadInfo`,
:func:`scan_recording` and :func:`read_recording`. Imports :mod:`.mcapstream`, :mod:`.fields`,
:mod:`.topics`, the rotation maths and the errors; must not import the writer side
(``foxglove``), the controller, ``Gimbal`` or the CLI.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from gimbalctl.errors import InputError
from gimbalctl.files import open_regular
from gimbalctl.recording import fields, topics
from gimbalctl.recording.mcapstream import MAX_CHUNK_BYTES, ChunkTooLargeError, Run, Scan, Stop
from gimbalctl.rotation.arrays import FloatArray, IntArray
from gimbalctl.rotation.euler import euler_to_quat

__all__ = [
    "BATCH",
    "CycleColumns",
    "Cycles",
    "ReadInfo",
    "Recording",
    "read_recording",
    "scan_recording",
]

MAGIC = b"\x89MCAP0\r\n"
#: Cycles handed to a sink at once.
BATCH = 8192
#: Cycle messages decoded at once (one decode of them joined), at most.
RUN = 2048
#: Most different ``source`` labels a recording may have (gimbalctl writes two).
MAX_SOURCES = 16
_JSON_TOPICS = {topics.CYCLE_TOPIC, topics.EVENTS_TOPIC, topics.HEALTH_TOPIC}
_NAN3 = [float("nan")] * 3


@dataclass(frozen=True, eq=False, kw_only=True)
class CycleColumns:
    """Cycles as columns, one row per cycle (radians, seconds; quaternions x, y, z, w):
    ``t`` (s, the loop clock), ``source`` ("move"/"live"), ``goal`` (N, 3) rad,
    ``goal_ticks`` (N, 3), ``present`` and ``error`` (N, 3) rad (NaN where not read),
    ``goal_quat`` and ``quat`` (N, 4: the commanded and measured camera orientation, forward
    kinematics of ``goal`` and ``present``, of ``goal`` where not read, as on ``/tf``)."""

    t: FloatArray
    source: tuple[str, ...]
    goal: FloatArray
    goal_ticks: IntArray
    present: FloatArray
    error: FloatArray
    goal_quat: FloatArray
    quat: FloatArray


#: The width of each array column of :class:`CycleColumns` (0: one value per cycle) and its type.
_COLUMNS = {
    "t": (0, float),
    "goal": (3, float),
    "goal_ticks": (3, np.int64),
    "present": (3, float),
    "error": (3, float),
    "goal_quat": (4, float),
    "quat": (4, float),
}


def _columns(of: CycleColumns) -> dict[str, Any]:
    """The :class:`CycleColumns` fields of ``of`` (a batch or a whole recording)."""
    return {f.name: getattr(of, f.name) for f in dataclasses.fields(CycleColumns)}


def _concatenated(batches: list[Cycles]) -> dict[str, Any]:
    """The :class:`CycleColumns` fields of consecutive batches joined."""
    out: dict[str, Any] = {"source": tuple(s for b in batches for s in b.source)}
    for name, (width, dtype) in _COLUMNS.items():
        if batches:
            out[name] = np.concatenate([getattr(b, name) for b in batches])
        else:
            out[name] = np.zeros((0, width) if width else 0, dtype)
    return out


@dataclass(frozen=True, eq=False, kw_only=True)
class Cycles(CycleColumns):
    """A batch of consecutive cycles: the columns of :class:`CycleColumns`, ``first`` (index
    of the batch's first cycle in the file) and ``starts`` (indexes in the batch of the first
    cycle after each ``move_start`` event)."""

    first: int
    starts: IntArray


class Sink(Protocol):
    """Receives a recording as :func:`scan_recording` reads it."""

    def begin(self, meta: fields.GimbalMeta) -> None: ...

    def cycles(self, batch: Cycles) -> None: ...

    def event(self, event: dict[str, Any]) -> None: ...

    def health(self, read: dict[str, Any]) -> None: ...


@dataclass(frozen=True)
class ReadInfo:
    """What one pass found besides the messages: ``path``, ``meta`` (checked ``gimbal``
    metadata), ``counts`` (topic -> messages), ``schemas`` (topic -> schema name),
    ``message_encodings``, ``metadata`` (record name -> dict), ``size`` (bytes), ``stop``
    (:class:`~.mcapstream.Stop`, None when read to the footer), ``cycles`` (read)."""

    path: Path
    meta: fields.GimbalMeta
    counts: dict[str, int]
    schemas: dict[str, str]
    message_encodings: dict[str, str]
    metadata: dict[str, dict[str, str]]
    size: int
    stop: Stop | None
    cycles: int

    @property
    def complete(self) -> bool:
        """Read to its footer."""
        return self.stop is None

    def stop_text(self) -> str | None:
        """One line on where reading stopped early (None when it did not)."""
        stop = self.stop
        if stop is None:
            return None
        rest = stop.size - stop.offset
        head = f"{self.path}: read {self.cycles} cycles up to byte {stop.offset} of {stop.size}"
        if stop.cut and rest == 0:
            return (
                f"{head}; the file ends there, without its summary and footer (its writer did "
                "not finish it: killed, or the power lost?)"
            )
        if stop.cut:
            return (
                f"{head}; the rest ({rest} bytes) is cut: {stop.why} "
                "(was the recording cut short?)"
            )
        return f"{head}; damaged there ({stop.why}): the rest ({rest} bytes) is not read"

    @property
    def dropped(self) -> int:
        """Samples the recorder dropped (its ``recording`` metadata; 0 when absent)."""
        return int(self.metadata.get(topics.META_RECORDING, {}).get("dropped", "0"))


@dataclass(frozen=True, eq=False, kw_only=True)
class Recording(CycleColumns):
    """A recording read back (radians and seconds, quaternions x, y, z, w).

    Attributes: ``path``; ``names``, ``servo_ids`` (joint order); ``lower``, ``upper`` (3,)
    joint limits, rad; ``max_speeds`` (3,) rad/s; ``rate_hz`` (Hz); per cycle (N rows), the
    columns of :class:`CycleColumns` (``t``, ``source``, ``goal``, ``goal_ticks``,
    ``present``, ``error``, ``goal_quat``, ``quat``); ``move_starts`` (indexes of the first
    cycle after each ``move_start``); ``health`` (``{"t", "servos"}`` dicts), ``events``
    (``{"t", "kind", "text", "data"}`` dicts); ``counts`` (topic -> messages), ``schemas``
    (topic -> schema name), ``message_encodings`` (topic -> encoding), ``metadata`` (record
    name -> dict); ``info`` (:class:`ReadInfo`: where reading stopped).
    """

    path: Path
    names: tuple[str, ...]
    servo_ids: tuple[int, ...]
    lower: FloatArray
    upper: FloatArray
    max_speeds: FloatArray
    rate_hz: float
    move_starts: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))
    health: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    schemas: dict[str, str] = field(default_factory=dict)
    message_encodings: dict[str, str] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    info: ReadInfo | None = None

    @property
    def complete(self) -> bool:
        """Read to its footer (False: cut short or damaged; ``info.stop_text()`` says where)."""
        return self.info is None or self.info.complete

    @property
    def waypoint_times(self) -> list[float]:
        """Loop times (s) at which each planned move leaves each of its waypoints (after its
        hold), and of every live retarget."""
        out: list[float] = []
        for event in self.events:
            if event["kind"] == "plan":
                out += [event["t"] + w for w in event["data"].get("waypoint_t", [])]
            elif event["kind"] == "retarget":
                out.append(event["t"])
        return sorted(out)

    def batch(self) -> Cycles:
        """All cycles as one :class:`Cycles` batch."""
        return Cycles(first=0, starts=self.move_starts, **_columns(self))


class _Pass:
    """The state of one pass: cycles waiting for a batch (as columns), message numbers, the
    metadata."""

    def __init__(self, path: Path, sink: Sink, scan: Scan, batch: int) -> None:
        self.path, self.sink, self.scan, self.size = path, sink, scan, batch
        self.meta: fields.GimbalMeta | None = None
        self.columns: list[tuple[np.ndarray, ...]] = []  # (t, goal, ticks, present, error)
        self.source: list[str] = []
        self.held = 0  # (cycles in columns)
        self.starts: list[int] = []
        self.cycles = 0
        self.numbers = dict.fromkeys(_JSON_TOPICS, 0)
        self.sources: set[str] = set()
        self.start_pending = False
        self.checked: set[int] = set()  # (channels whose encoding is checked)
        self.pending: list[bytes] = []  # (cycle messages of this chunk, not yet checked)

    def _where(self, topic: str) -> str:
        return (
            f"{self.path}: {topic} message {self.numbers[topic]} "
            f"(in the record after byte {self.scan.read_to})"
        )

    def gimbal(self) -> fields.GimbalMeta:
        if self.meta is None:
            raw = self.scan.metadata.get(topics.META_GIMBAL)
            if raw is None:
                raise InputError(
                    f"{self.path}: not a gimbalctl recording (no '{topics.META_GIMBAL}' "
                    "metadata before its first message)"
                )
            try:
                self.meta = fields.gimbal_meta(raw)
            except fields.FieldError as exc:
                raise InputError(
                    f"{self.path}: metadata '{topics.META_GIMBAL}' field {exc}"
                ) from None
            self.sink.begin(self.meta)
        return self.meta

    def messages(self, runs: list[Run]) -> None:
        """One chunk's (or part of a chunk's) messages on the JSON topics, in order. The
        chunk's cycle messages are checked together (health reads between them do not split
        them: the sink gets cycles in batches anyway); an event, which may start a move,
        first has the cycles before it checked, and so has any error, so that the first wrong
        message of the file is the one named."""
        self.gimbal()
        pending = self.pending
        for channel, run in runs:
            topic = channel.topic
            if channel.id not in self.checked:
                if channel.message_encoding != "json":
                    self._cycles_pending()
                    raise InputError(
                        f"{self.path}: channel {topic}: expected JSON messages, got "
                        f"{channel.message_encoding[:40]!r}"
                    )
                self.checked.add(channel.id)
            if max(map(len, run)) > fields.MAX_MESSAGE_BYTES:
                self._too_long(topic, run)
            if topic == topics.CYCLE_TOPIC:
                pending.extend(run)
                if len(pending) >= RUN:
                    self._cycles_pending()
                continue
            if topic == topics.EVENTS_TOPIC:
                self._cycles_pending()
            for data in run:
                self._other(topic, data)
        self._cycles_pending()

    def _cycles_pending(self) -> None:
        pending = self.pending
        for k in range(0, len(pending), RUN):
            self._cycles(pending[k : k + RUN])
        pending.clear()

    def _too_long(self, topic: str, run: list[bytes]) -> None:
        """The messages of ``run`` before its first one over the limit, then the error."""
        k = next(k for k, data in enumerate(run) if len(data) > fields.MAX_MESSAGE_BYTES)
        if topic == topics.CYCLE_TOPIC:
            self.pending.extend(run[:k])  # (the cycles before it first: numbers count them)
        self._cycles_pending()
        if topic != topics.CYCLE_TOPIC:
            for data in run[:k]:
                self._other(topic, data)
        self.numbers[topic] += 1
        raise InputError(
            f"{self._where(topic)}: {len(run[k])} bytes, more than the "
            f"{fields.MAX_MESSAGE_BYTES} a gimbalctl message may have"
        )

    def _other(self, topic: str, data: bytes) -> None:
        self.numbers[topic] += 1
        try:
            if topic == topics.HEALTH_TOPIC:
                read = fields.fast_health(data)
                if read is None:
                    read = fields.health_dict(fields.decode_json(data))
                self.sink.health(read)
                return
            event = fields.event_dict(fields.decode_json(data))
            if event["kind"] == "move_start":
                self.start_pending = True
            self.sink.event(event)
        except fields.FieldError as exc:
            self._cycles_pending()  # (a wrong cycle before this message is named first)
            raise InputError(f"{self._where(topic)}: field {exc}") from None

    def _cycles(self, run: list[bytes]) -> None:
        """Consecutive cycle messages: checked all at once, or one by one to name the first
        wrong field."""
        got = None
        if sum(map(len, run)) < 512 * len(run):  # (gimbalctl's are about 170 bytes each)
            got = fields.fast_cycles(run)
        if got is None:
            rows = []
            for data in run:
                self.numbers[topics.CYCLE_TOPIC] += 1
                try:
                    rows.append(fields.cycle_row(fields.decode_json(data)))
                except fields.FieldError as exc:
                    raise InputError(f"{self._where(topics.CYCLE_TOPIC)}: field {exc}") from None
            got = tuple(list(c) for c in zip(*rows, strict=True))
        else:
            self.numbers[topics.CYCLE_TOPIC] += len(run)
        if not self.sources.issuperset(got[1]):
            for s in set(got[1]) - self.sources:
                if len(self.sources) >= MAX_SOURCES:
                    raise InputError(
                        f"{self._where(topics.CYCLE_TOPIC)}: field source: more than "
                        f"{MAX_SOURCES} different values"
                    )
                self.sources.add(s)
        if self.start_pending:
            self.starts.append(self.held)
            self.start_pending = False
        # as arrays at once: the decoded objects of a chunk die young (in the cache), which
        # costs less than keeping a batch's worth of them for one conversion
        t, source, goal, ticks, present, error = got
        self.source.extend(source)
        self.columns.append(
            (
                np.array(t, float),
                _rows(goal, float),
                _rows(ticks, np.int64),
                _nullable_rows(present),
                _nullable_rows(error),
            )
        )
        self.held += len(t)
        if self.held >= self.size:
            self.flush()

    def flush(self) -> None:
        meta = self.meta
        if not self.held or meta is None:
            return
        t, goal_a, ticks, present_a, error = (
            np.concatenate(c) if len(c) > 1 else c[0] for c in zip(*self.columns, strict=True)
        )
        source = self.source
        goal_quat = euler_to_quat(meta.sequence, goal_a)
        unread = np.isnan(present_a[:, 0])
        if unread.all():
            quat = goal_quat.copy()
        else:
            quat = euler_to_quat(meta.sequence, present_a)
            quat[unread] = goal_quat[unread]
        batch = Cycles(
            first=self.cycles,
            t=t,
            source=tuple(source),
            goal=goal_a,
            goal_ticks=ticks,
            present=present_a,
            error=error,
            goal_quat=goal_quat,
            quat=quat,
            starts=np.array(self.starts, np.int64),
        )
        self.cycles += len(t)
        self.columns, self.source, self.starts, self.held = [], [], [], 0
        self.sink.cycles(batch)


def _rows(rows: list[Any], dtype: Any) -> np.ndarray:
    """(n, 3) array of n checked rows of 3 (``np.fromiter``: faster than ``np.array``)."""
    flat = itertools.chain.from_iterable(rows)
    return np.fromiter(flat, dtype, count=3 * len(rows)).reshape(-1, 3)


def _nullable_rows(rows: list[Any]) -> np.ndarray:
    """:func:`_rows` of floats, NaN for the rows that are None."""
    unread = rows.count(None)
    if unread == len(rows):
        return np.full((len(rows), 3), np.nan)
    if unread:
        rows = [_NAN3 if r is None else r for r in rows]
    return _rows(rows, float)


def _recording_counts(path: Path, metadata: Mapping[str, Mapping[str, str]]) -> None:
    for key, value in metadata.get(topics.META_RECORDING, {}).items():
        if not value.isdigit() or len(value) > 18:
            raise InputError(
                f"{path}: metadata '{topics.META_RECORDING}' field {key}: expected a count, "
                f"got {value[:40]!r}"
            )


def _file_error(message: str, path: str) -> InputError:
    return InputError(f"{path}: {message}")


def scan_recording(
    path: str | Path,
    sink: Sink,
    *,
    max_chunk_bytes: int = MAX_CHUNK_BYTES,
    batch: int = BATCH,
) -> ReadInfo:
    """Read ``path`` once into ``sink`` (see the module docstring); returns what was found.
    Raises InputError naming the file (and the topic, message and field) when it is not a
    gimbalctl recording or a field is wrong; a cut or damaged file is read up to the damage
    (``ReadInfo.stop``)."""
    path = Path(path)
    f = open_regular(path, error=_file_error)  # a FIFO or a device would block or never end
    with f:
        try:
            size = os.fstat(f.fileno()).st_size
            if f.read(len(MAGIC)) != MAGIC:
                raise InputError(f"{path}: not an MCAP file (it does not start with MCAP magic)")
            f.seek(0)
            scan = Scan(f, size, lambda c: c.topic in _JSON_TOPICS, max_chunk_bytes)
            state = _Pass(path, sink, scan, batch)
            for items in scan.messages():
                state.messages(items)
            state.flush()
        except ChunkTooLargeError as exc:
            raise InputError(
                f"{path}: refused after byte {scan.read_to}: {exc} (gimbalctl writes chunks of "
                "about 1 MB at most; the limit keeps memory bounded)"
            ) from None
        except OSError as exc:
            raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    counts = {c.topic: scan.counts.get(c.id, 0) for c in scan.channels.values()}
    if scan.statistics is not None and scan.stop is None:
        stated = {
            scan.channels[cid].topic: n
            for cid, n in scan.statistics.channel_message_counts.items()
            if cid in scan.channels
        }
        wrong = {t: (n, counts.get(t, 0)) for t, n in stated.items() if counts.get(t, 0) != n}
        if wrong:
            raise InputError(f"{path}: message counts disagree with the file's statistics: {wrong}")
    if topics.META_GIMBAL not in scan.metadata:  # (a recording of no cycle has no channels)
        if scan.stop is not None:
            raise InputError(f"{path}: nothing to read: {_stop_line(path, scan.stop)}")
        raise InputError(
            f"{path}: not a gimbalctl recording (no '{topics.META_GIMBAL}' metadata; "
            f"channels: {', '.join(sorted(counts)) or 'none'})"
        )
    meta = state.gimbal()
    _recording_counts(path, scan.metadata)
    return ReadInfo(
        path=path,
        meta=meta,
        counts=counts,
        schemas={
            c.topic: scan.schemas[c.schema_id].name if c.schema_id in scan.schemas else ""
            for c in scan.channels.values()
        },
        message_encodings={c.topic: c.message_encoding for c in scan.channels.values()},
        metadata=scan.metadata,
        size=size,
        stop=scan.stop,
        cycles=state.cycles,
    )


def _stop_line(path: Path, stop: Stop) -> str:
    kind = "cut" if stop.cut else "damaged"
    return f"the file is {kind} at byte {stop.offset} of {stop.size} ({stop.why})"


class _Collect:
    """A sink keeping everything, for :func:`read_recording`."""

    def __init__(self) -> None:
        self.batches: list[Cycles] = []
        self.events: list[dict[str, Any]] = []
        self.healths: list[dict[str, Any]] = []

    def begin(self, meta: fields.GimbalMeta) -> None:
        pass

    def cycles(self, batch: Cycles) -> None:
        self.batches.append(batch)

    def event(self, event: dict[str, Any]) -> None:
        self.events.append(event)

    def health(self, read: dict[str, Any]) -> None:
        self.healths.append(read)


def read_recording(path: str | Path, *, max_chunk_bytes: int = MAX_CHUNK_BYTES) -> Recording:
    """Read and check a recording written by :class:`~gimbalctl.recording.Recorder`, whole.

    A cut or damaged file gives what could be read before the damage (``complete`` False,
    ``info.stop_text()`` says where). Raises InputError naming the file when it cannot be
    opened, is not MCAP or not a gimbalctl recording, a field is wrong (named), a chunk is
    larger than ``max_chunk_bytes``, or its counts disagree with its statistics.
    """
    got = _Collect()
    info = scan_recording(path, got, max_chunk_bytes=max_chunk_bytes)
    meta = info.meta
    starts = [b.first + b.starts for b in got.batches]
    return Recording(
        path=info.path,
        names=meta.names,
        servo_ids=meta.servo_ids,
        lower=meta.lower,
        upper=meta.upper,
        max_speeds=meta.max_speeds,
        rate_hz=meta.rate_hz,
        **_concatenated(got.batches),
        move_starts=np.concatenate(starts) if starts else np.zeros(0, np.int64),
        health=got.healths,
        events=got.events,
        counts=info.counts,
        schemas=info.schemas,
        message_encodings=info.message_encodings,
        metadata=info.metadata,
        info=info,
    )
