"""Read a gimbalctl MCAP recording back into arrays, checking it on the way.

The file is read record by record with the ``mcap`` library's stream reader, CRCs checked, and
the per-channel message counts compared with the file's own statistics; every message of
gimbalctl's JSON topics is decoded (the Foxglove protobuf topics are counted, not decoded: the
cycle topic carries the same orientations). A file that is not MCAP, is cut short or is
corrupt raises :class:`~gimbalctl.errors.InputError` naming the file, what is wrong, where (the
byte offset), and what part before it could be read.

Owns :class:`Recording` and :func:`read_recording`. Imports :mod:`.topics` and the errors;
must not import the writer side (``foxglove``), the controller, ``Gimbal`` or the CLI.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import EndOfFile, RecordLengthLimitExceeded
from mcap.records import Channel, Footer, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader

from gimbalctl.errors import InputError
from gimbalctl.recording import topics
from gimbalctl.rotation.arrays import FloatArray, IntArray
from gimbalctl.rotation.euler import euler_to_quat

__all__ = ["Recording", "read_recording"]

MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True, eq=False)
class Recording:
    """A recording read back (radians and seconds, quaternions x, y, z, w).

    Attributes: ``path``; ``names``, ``servo_ids`` (joint order); ``lower``, ``upper`` (3,)
    joint limits, rad; ``max_speeds`` (3,) rad/s; ``rate_hz`` (Hz); per cycle (N rows): ``t``
    (s), ``source`` ("move"/"live"), ``goal`` (N, 3) rad, ``goal_ticks`` (N, 3), ``present``
    and ``error`` (N, 3) rad (NaN where not read), ``goal_quat`` and ``quat`` (N, 4: the
    commanded and measured camera orientation, forward kinematics of ``goal`` and ``present``,
    of ``goal`` where not read, as on ``/tf``);
    ``health`` (``{"t", "servos"}`` dicts), ``events`` (``{"t", "kind", "text", "data"}``
    dicts); ``counts`` (topic -> messages), ``schemas`` (topic -> schema name),
    ``message_encodings`` (topic -> encoding), ``metadata`` (record name -> dict).
    """

    path: Path
    names: tuple[str, ...]
    servo_ids: tuple[int, ...]
    lower: FloatArray
    upper: FloatArray
    max_speeds: FloatArray
    rate_hz: float
    t: FloatArray
    source: tuple[str, ...]
    goal: FloatArray
    goal_ticks: IntArray
    present: FloatArray
    error: FloatArray
    goal_quat: FloatArray
    quat: FloatArray
    health: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    schemas: dict[str, str] = field(default_factory=dict)
    message_encodings: dict[str, str] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)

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


class _Collected:
    """What the stream gave before it ended (or broke)."""

    def __init__(self) -> None:
        self.channels: dict[int, Channel] = {}
        self.schemas: dict[int, Schema] = {}
        self.counts: dict[int, int] = {}
        self.decoded: dict[str, list[dict[str, Any]]] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.statistics: Statistics | None = None
        self.footer = False

    def add(self, record: object) -> None:
        if isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel):
            self.channels[record.id] = record
        elif isinstance(record, Message):
            channel = self.channels.get(record.channel_id)
            if channel is None:
                raise ValueError(f"a message on channel {record.channel_id}, never declared")
            self.counts[record.channel_id] = self.counts.get(record.channel_id, 0) + 1
            if channel.message_encoding == "json":
                self.decoded.setdefault(channel.topic, []).append(json.loads(record.data))
        elif isinstance(record, Metadata):
            self.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Statistics):
            self.statistics = record
        elif isinstance(record, Footer):
            self.footer = True

    def readable(self) -> str:
        cycles = self.decoded.get(topics.CYCLE_TOPIC, [])
        span = f", t = {cycles[0]['t']:.3f} to {cycles[-1]['t']:.3f} s" if cycles else ""
        return (
            f"{sum(self.counts.values())} messages could be read before it "
            f"({len(cycles)} cycles{span}, "
            f"{len(self.decoded.get(topics.EVENTS_TOPIC, []))} events)"
        )


def _stream(path: Path, data: Any, size: int) -> _Collected:
    got = _Collected()
    reader = StreamReader(data, validate_crcs=True, record_size_limit=max(size, 1))
    try:
        for record in reader.records:
            got.add(record)
    except (EndOfFile, RecordLengthLimitExceeded):  # a record runs past the end of the file
        raise InputError(
            f"{path}: truncated MCAP file (a record at byte {data.tell()} runs past the end "
            f"at {size} bytes; was the recording cut short?); " + got.readable()
        ) from None
    except Exception as exc:  # the mcap library's, zstd's, json's: all mean a damaged file
        what = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        raise InputError(
            f"{path}: damaged MCAP file near byte {data.tell()} of {size} ({what}); "
            + got.readable()
        ) from None
    if not got.footer:
        raise InputError(f"{path}: truncated MCAP file (no footer); " + got.readable())
    return got


def read_recording(path: str | Path) -> Recording:
    """Read and check a recording written by :class:`~gimbalctl.recording.Recorder`.

    Raises InputError naming the file: it cannot be opened, is not MCAP, is truncated or
    corrupt (with the part before the damage that could be read), its counts disagree with its
    statistics, or it is not a gimbalctl recording.
    """
    path = Path(path)
    try:
        with path.open("rb") as f:
            size = path.stat().st_size
            if f.read(len(MAGIC)) != MAGIC:
                raise InputError(f"{path}: not an MCAP file (it does not start with MCAP magic)")
            f.seek(0)
            got = _stream(path, f, size)
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    by_topic = {c.topic: c for c in got.channels.values()}
    counts = {c.topic: got.counts.get(c.id, 0) for c in got.channels.values()}
    if got.statistics is not None:
        stated = {
            got.channels[cid].topic: n
            for cid, n in got.statistics.channel_message_counts.items()
            if cid in got.channels
        }
        wrong = {t: (n, counts.get(t, 0)) for t, n in stated.items() if counts.get(t, 0) != n}
        if wrong:
            raise InputError(f"{path}: message counts disagree with the file's statistics: {wrong}")
    if topics.META_GIMBAL not in got.metadata:  # (a recording of no cycle has no channels)
        raise InputError(
            f"{path}: not a gimbalctl recording (no '{topics.META_GIMBAL}' metadata; "
            f"channels: {', '.join(sorted(by_topic)) or 'none'})"
        )
    try:
        return _build(path, got, counts)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: malformed gimbalctl recording ({exc!r})") from None


def _rows(cycles: list[dict[str, Any]], key: str, width: int) -> FloatArray:
    nan = [float("nan")] * width
    return np.array([c[key] if c[key] is not None else nan for c in cycles], float).reshape(
        -1, width
    )


def _build(path: Path, got: _Collected, counts: dict[str, int]) -> Recording:
    meta = got.metadata[topics.META_GIMBAL]
    cycles = got.decoded.get(topics.CYCLE_TOPIC, [])
    goal, present = _rows(cycles, "goal", 3), _rows(cycles, "present", 3)
    schemas = {
        c.topic: got.schemas[c.schema_id].name if c.schema_id in got.schemas else ""
        for c in got.channels.values()
    }
    return Recording(
        path=path,
        names=tuple(json.loads(meta["names"])),
        servo_ids=tuple(json.loads(meta["servo_ids"])),
        lower=np.radians(json.loads(meta["min_deg"])),
        upper=np.radians(json.loads(meta["max_deg"])),
        max_speeds=np.radians(json.loads(meta["max_speed_deg_s"])),
        rate_hz=float(meta["rate_hz"]),
        t=np.array([c["t"] for c in cycles], float),
        source=tuple(c["source"] for c in cycles),
        goal=goal,
        goal_ticks=np.array([c["goal_ticks"] for c in cycles], np.int64).reshape(-1, 3),
        present=present,
        error=_rows(cycles, "error", 3),
        goal_quat=euler_to_quat(meta["sequence"], goal),
        quat=euler_to_quat(meta["sequence"], np.where(np.isnan(present), goal, present)),
        health=got.decoded.get(topics.HEALTH_TOPIC, []),
        events=got.decoded.get(topics.EVENTS_TOPIC, []),
        counts=counts,
        schemas=schemas,
        message_encodings={c.topic: c.message_encoding for c in got.channels.values()},
        metadata=got.metadata,
    )
