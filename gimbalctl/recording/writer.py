"""Write a recording's messages into one MCAP file with ``foxglove-sdk``.

``foxglove-sdk`` ships the Foxglove message types (``foxglove.FrameTransform``,
``foxglove.Log``: schema and protobuf encoding) and an MCAP writer (zstd chunks, message
indexes, statistics), so the file opens in Foxglove with no set-up and no schema is written by
hand; gimbalctl's own cycle, health and event messages are JSON with the schemas of
:mod:`.topics`. Each recording has its own ``foxglove.Context``: two recordings, or a recording
beside a live view, never see each other's channels.

Called only from the recorder's writer thread (never on the control loop's). Owns
:class:`GimbalInfo` and :class:`McapSink`. Imports :mod:`.topics`, the planning wing's forward
kinematics and geometry, the health type and the errors; must not import the controller,
``Gimbal``, the CLI or the simulator.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import foxglove
import numpy as np
from foxglove.channels import FrameTransformChannel, LogChannel
from foxglove.mcap import MCAPWriteOptions
from foxglove.messages import FrameTransform, Log, LogLevel, Quaternion, Timestamp, Vector3

from gimbalctl.dynamixel.health import ServoHealth
from gimbalctl.errors import InputError
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.kinematics import fk_array
from gimbalctl.recording import topics
from gimbalctl.telemetry import CycleSample, Event

__all__ = ["GimbalInfo", "McapSink"]


@dataclass(frozen=True)
class GimbalInfo:
    """What a recording says about its gimbal: ``geometry`` (axis chain, joint names and
    limits), ``servo_ids`` (joint order), ``rate_hz`` (control rate, Hz) and ``source`` (the
    config file)."""

    geometry: GimbalGeometry
    servo_ids: tuple[int, ...]
    rate_hz: float
    source: str = ""

    def metadata(self) -> dict[str, str]:
        """The ``gimbal`` metadata record (strings only, degrees)."""
        g = self.geometry
        return {
            "names": json.dumps(list(g.names)),
            "servo_ids": json.dumps(list(self.servo_ids)),
            "min_deg": json.dumps(np.degrees(g.lower).round(6).tolist()),
            "max_deg": json.dumps(np.degrees(g.upper).round(6).tolist()),
            "max_speed_deg_s": json.dumps(np.degrees(g.max_speeds).round(6).tolist()),
            "rate_hz": repr(float(self.rate_hz)),
            "sequence": g.sequence,
            "config": self.source,
        }


def _schema(body: dict[str, Any]) -> foxglove.Schema:
    return foxglove.Schema(
        name=body["title"], encoding="jsonschema", data=json.dumps(body).encode()
    )


_ORIGIN = Vector3(x=0.0, y=0.0, z=0.0)


_HEAD = '{"t":%r,"source":%s,"goal":[%r,%r,%r],"goal_ticks":[%d,%d,%d],'
_CYCLE = _HEAD + '"present":[%r,%r,%r],"error":[%r,%r,%r]}'
_CYCLE_FIRST = _HEAD + '"present":[%r,%r,%r],"error":null}'
_CYCLE_UNREAD = _HEAD + '"present":null,"error":null}'


def _stamp(ns: int) -> Timestamp:
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


class McapSink:
    """One open MCAP file and its channels.

    Parameters
    ----------
    path : str or Path
        The file to create; an existing file is replaced.
    info : GimbalInfo
        Written as the ``gimbal`` metadata record; its geometry gives the camera orientation.
    live_view_port : int or None
        Also serve the same channels live to Foxglove (its WebSocket protocol, ``foxglove-sdk``'s
        server) on 127.0.0.1 at this TCP port (0: any free port; see :attr:`live_view_port`).

    Raises InputError naming the file (or the port) when it cannot be created (or listened on).
    """

    def __init__(
        self, path: str | Path, info: GimbalInfo, *, live_view_port: int | None = None
    ) -> None:
        self.path = Path(path)
        self.info = info
        self.context = foxglove.Context()
        options = MCAPWriteOptions(compression_threads=0)  # no zstd threads beside the loop
        try:
            self.writer = foxglove.open_mcap(
                self.path, allow_overwrite=True, context=self.context, writer_options=options
            )
        except Exception as exc:  # foxglove raises its own error types for I/O failures
            raise InputError(f"--record {self.path}: cannot create the file: {exc}") from None
        self._fd = os.open(self.path, os.O_RDONLY)  # for fsync: the writer's own is not exposed
        self.tf = FrameTransformChannel(topics.TF_TOPIC, context=self.context)
        self.log = LogChannel(topics.LOG_TOPIC, context=self.context)
        self.cycle = self._json(topics.CYCLE_TOPIC, topics.CYCLE_SCHEMA)
        self.health = self._json(topics.HEALTH_TOPIC, topics.HEALTH_SCHEMA)
        self.events = self._json(topics.EVENTS_TOPIC, topics.EVENT_SCHEMA)
        self.writer.write_metadata(topics.META_GIMBAL, info.metadata())
        self.server: Any = None
        if live_view_port is not None:
            try:  # loopback only: a gimbal's telemetry is not for the network unless asked
                self.server = foxglove.start_server(
                    name="gimbalctl", host="127.0.0.1", port=live_view_port, context=self.context
                )
            except Exception as exc:
                self.writer.close()
                os.close(self._fd)
                raise InputError(
                    f"--live-view {live_view_port}: cannot listen on 127.0.0.1: {exc}"
                ) from None
        self.epoch_ns = time.time_ns()
        self.t0: float | None = None
        self.previous_goal: list[float] | None = None
        self._sources: dict[str, str] = {}

    def _json(self, topic: str, body: dict[str, Any]) -> foxglove.Channel:
        return foxglove.Channel(
            topic, schema=_schema(body), message_encoding="json", context=self.context
        )

    @property
    def live_view_port(self) -> int | None:
        """The TCP port the live view listens on (127.0.0.1), or None without one."""
        return None if self.server is None else int(self.server.port)

    def log_time(self, t: float) -> int:
        """Nanoseconds since the Unix epoch of loop time ``t`` (s): the recording's wall-clock
        start plus the loop time since its first message."""
        if self.t0 is None:
            self.t0 = t
        return self.epoch_ns + max(0, round((t - self.t0) * 1e9))

    def _quoted(self, source: str) -> str:
        """``source`` as a JSON string (memoised: there are two)."""
        text = self._sources.get(source)
        if text is None:
            text = self._sources[source] = json.dumps(source)
        return text

    def write_cycles(self, samples: Sequence[CycleSample]) -> None:
        """Write a batch of cycles (``/gimbal/cycle`` and ``/tf``), oldest first.

        The measured orientations come from one forward-kinematics call for the whole batch;
        each JSON message is one ``%`` format (floats by ``%r``, which round-trips exactly),
        a fraction of the cost of ``json.dumps``."""
        if not samples:
            return
        measured = np.array(
            [s.goal if s.present is None else s.present for s in samples], dtype=float
        )
        quats = fk_array(self.info.geometry, measured).tolist()
        # the JSON channel's own BaseChannel: the Channel.log wrapper's type checks cost more
        # than the write itself, and these are bytes already
        cycle_log, tf_log = self.cycle.base.log, self.tf.log
        for k, sample in enumerate(samples):
            goal = sample.goal.tolist()
            previous = self.previous_goal
            self.previous_goal = goal
            ns = self.log_time(sample.t)
            if sample.present is None:
                text = _CYCLE_UNREAD % (
                    float(sample.t),
                    self._quoted(sample.source),
                    *goal,
                    *sample.goal_ticks.tolist(),
                )
            elif previous is None:
                present = sample.present.tolist()
                text = _CYCLE_FIRST % (
                    float(sample.t),
                    self._quoted(sample.source),
                    *goal,
                    *sample.goal_ticks.tolist(),
                    *present,
                )
            else:
                present = sample.present.tolist()
                text = _CYCLE % (
                    float(sample.t),
                    self._quoted(sample.source),
                    *goal,
                    *sample.goal_ticks.tolist(),
                    *present,
                    present[0] - previous[0],
                    present[1] - previous[1],
                    present[2] - previous[2],
                )
            cycle_log(text.encode(), ns, None)
            q = quats[k]
            tf_log(
                FrameTransform(
                    timestamp=_stamp(ns),
                    parent_frame_id="base",
                    child_frame_id="camera",
                    translation=_ORIGIN,
                    rotation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]),
                ),
                log_time=ns,
            )

    def write_health(self, t: float, health: Mapping[int, ServoHealth]) -> None:
        """Write one health read (servo ID -> health) at loop time ``t``, s."""
        servos = [
            {
                "id": int(sid),
                "temperature_c": float(h.temperature_c),
                "voltage_v": round(float(h.voltage_v), 3),
                "hardware_error": int(h.hardware_error),
                "errors": list(h.errors),
            }
            for sid, h in health.items()
        ]
        self.health.log({"t": t, "servos": servos}, log_time=self.log_time(t))

    def write_event(self, event: Event) -> None:
        """Write one event to ``/gimbal/events`` and, for Foxglove's Log panel, ``/log``."""
        ns = self.log_time(event.t)
        data = json.loads(json.dumps(dict(event.data), default=str))  # JSON-able, whatever came
        self.events.log(
            {"t": event.t, "kind": event.kind, "text": event.text, "data": data}, log_time=ns
        )
        level = getattr(LogLevel, topics.LOG_LEVELS.get(event.kind, "Info"))
        self.log.log(
            Log(
                timestamp=_stamp(ns),
                level=level,
                message=f"{event.kind}: {event.text}",
                name="gimbalctl",
            ),
            log_time=ns,
        )

    def flush(self) -> None:
        """Close the open chunk, hand it to the OS and ask the OS to put it on the disk
        (``fsync``): what was written so far survives a kill -9 or a power loss."""
        self.writer.flush()
        os.fsync(self._fd)

    def close(self, counts: Mapping[str, int]) -> None:
        """Write the ``recording`` metadata (``counts``) and finish the file (summary, index)."""
        try:
            if self.server is not None:
                self.server.stop()
            self.writer.write_metadata(
                topics.META_RECORDING, {k: str(v) for k, v in counts.items()}
            )
            self.writer.close()
            os.fsync(self._fd)
        finally:
            os.close(self._fd)
