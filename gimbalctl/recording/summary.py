"""Summarise a recording: what a person asks first about a run, in one streaming pass.

Duration, cycles (by source), late cycles, worst and RMS tracking error per joint, peak joint
speeds (commanded and measured) against their limits, the peak camera speed, the servos'
health extremes, faults, stops and limits, and what the recorder dropped. Degrees at this edge
(the keys say so); every time is seconds since the first cycle (``t0_s`` gives that cycle's
loop-clock time).

Definitions: a cycle is *late* as the control cycle counts it (``ControlCycle``): it started
more than one control period after it was due, where each cycle is due one period after the
previous one was due, or after the previous one started when that one was late; the schedule
starts again at each move and after a pause. The tracking error of a cycle is its present angle
minus the previous cycle's goal (the servos are read right after the new goal is written);
commanded speeds are differences of consecutive samples over the control period (planned
samples are uniform in plan time, whatever the loop's jitter), measured speeds differences over
:data:`MEASURED_LAG` cycles over the loop clock's time (a one-tick step in one period would
read as 8.8 deg/s); never across a move's start or a pause (:data:`PAUSE_S`). Faults are the
``fault`` and ``watchdog`` events; a ``stop`` (Ctrl-C, ``stop()``, the end of ``track``'s input)
is an event, listed apart.

:class:`Summariser` takes batches of cycles (:class:`~.reader.Cycles`), events and health
reads as :func:`~.reader.scan_recording` reads them, with a carry of the last
:data:`MEASURED_LAG` cycles between batches, so its memory does not grow with the file.
:func:`summarise_recording` runs it over a :class:`~.reader.Recording` in memory.

Owns :class:`Summariser`, :func:`summarise_recording`, :func:`camera_speed` and
:func:`joint_speeds`. Imports the reader's types, the checked metadata and numpy only.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np

from gimbalctl.recording.fields import GimbalMeta
from gimbalctl.recording.reader import Cycles, ReadInfo, Recording
from gimbalctl.rotation.arrays import FloatArray

__all__ = ["Summariser", "camera_speed", "joint_speeds", "summarise_recording"]

#: Cycles apart that measured speeds are taken over (smooths the 1-tick quantisation).
MEASURED_LAG = 5
#: A pause in the cycles longer than this starts a new segment (no loop ran in between), s.
PAUSE_S = 0.5
#: Faults, stops and limit events listed in a summary at most (all are counted).
MAX_LISTED = 20
#: Error names kept per servo at most.
MAX_ERROR_NAMES = 32
FAULT_KINDS = ("fault", "watchdog")

_CARRY = ("t", "goal", "present", "goal_quat", "quat")

#: ``on_rows(batch, commanded, measured)``: each new cycle's camera speeds, rad/s (NaN where
#: there is no pair), for a plot.
RowsHook = Callable[[Cycles, FloatArray, FloatArray], None]


def _speeds(
    t: FloatArray, seg: np.ndarray, values: FloatArray, lag: int, nominal: float | None, new: int
) -> tuple[np.ndarray, FloatArray]:
    """(j, rates): rows ``j >= new`` with a row ``lag`` before them in the same segment, and
    (values[j] - values[j - lag]) / dt per row, dt ``nominal`` s or the loop clock's."""
    j = np.arange(max(new, lag), len(t))
    i = j - lag
    keep = seg[i] == seg[j]
    dt = np.full(len(j), nominal) if nominal is not None else t[j] - t[i]
    keep &= dt > 0
    j, i, dt = j[keep], i[keep], dt[keep]
    return j, (values[j] - values[i]) / (dt[:, None] if values.ndim == 2 else dt)


def _angle_rates(q: FloatArray, j: np.ndarray, lag: int, dt: FloatArray) -> FloatArray:
    dots = np.abs(np.sum(q[j] * q[j - lag], axis=1))
    return 2.0 * np.arccos(np.clip(dots, 0.0, 1.0)) / dt


class Summariser:
    """Accumulates a summary; feed it :meth:`cycles`, :meth:`event`, :meth:`health` (in file
    order, after :meth:`begin`), then :meth:`result`."""

    def __init__(self, on_rows: RowsHook | None = None) -> None:
        self.on_rows = on_rows
        self.meta: GimbalMeta | None = None
        self.n = 0
        self.sources: Counter[str] = Counter()
        self.t_first: float | None = None
        self.t_last = math.nan
        self.late = 0
        self._due = math.nan
        self._seg = 0
        self._carry: dict[str, np.ndarray] | None = None
        self._carry_seg = np.zeros(0, np.int64)
        self.err_max = np.full(3, -math.inf)
        self.err_sq = np.zeros(3)
        self.err_n = 0
        self.peak_cmd = np.full(3, -math.inf)
        self.peak_meas = np.full(3, -math.inf)
        self.cam = [-math.inf, -math.inf]
        self.kinds: dict[str, int] = {}
        self.listed: dict[str, list[dict[str, Any]]] = {"faults": [], "stops": [], "limits": []}
        self.servos: dict[int, list[Any]] = {}  # id -> [max °C, min V, error names]

    def begin(self, meta: GimbalMeta) -> None:
        """The recording's gimbal (names, limits, rate)."""
        self.meta = meta

    # -- cycles ------------------------------------------------------------------------------

    def cycles(self, batch: Cycles) -> None:
        """One batch of consecutive cycles."""
        meta = self.meta
        n = len(batch.t)
        if meta is None or n == 0:
            return
        period = 1.0 / meta.rate_hz
        t = batch.t
        self.sources.update(batch.source)
        if self.t_first is None:
            self.t_first = float(t[0])
        previous = self.t_last
        self.t_last = float(t[-1])
        new_seg = np.zeros(n, bool)
        new_seg[batch.starts] = True
        new_seg[0] |= not t[0] - previous <= PAUSE_S  # (the first batch: previous is NaN)
        new_seg[1:] |= np.diff(t) > PAUSE_S
        self.late += self._late(t.tolist(), new_seg.tolist(), period)
        seg = self._seg + np.cumsum(new_seg)
        self._seg = int(seg[-1])
        self.n += n
        finite = np.all(np.isfinite(batch.error), axis=1)
        error = batch.error[finite]
        if len(error):
            self.err_max = np.maximum(self.err_max, np.abs(error).max(axis=0))
            self.err_sq += np.sum(error**2, axis=0)
            self.err_n += len(error)
        # the batch behind the carry of the previous one's last rows
        carry = self._carry
        k = 0 if carry is None else len(carry["t"])
        cols = {c: getattr(batch, c) for c in _CARRY}
        if carry is not None:
            cols = {c: np.concatenate([carry[c], cols[c]]) for c in _CARRY}
            seg = np.concatenate([self._carry_seg, seg])
        self._carry = {c: v[-MEASURED_LAG:] for c, v in cols.items()}
        self._carry_seg = seg[-MEASURED_LAG:]
        tt = cols["t"]
        j, v = _speeds(tt, seg, cols["goal"], 1, period, k)
        if len(j):
            self.peak_cmd = np.maximum(self.peak_cmd, np.abs(v).max(axis=0))
        cam_cmd = np.full(n, math.nan)
        if len(j):
            rates = _angle_rates(cols["goal_quat"], j, 1, np.full(len(j), period))
            cam_cmd[j - k] = rates
            self.cam[0] = max(self.cam[0], float(rates.max()))
        j, v = _speeds(tt, seg, cols["present"], MEASURED_LAG, None, k)
        read = np.all(np.isfinite(v), axis=1)
        if read.any():
            self.peak_meas = np.maximum(self.peak_meas, np.abs(v[read]).max(axis=0))
        cam_meas = np.full(n, math.nan)
        if len(j):
            rates = _angle_rates(cols["quat"], j, MEASURED_LAG, tt[j] - tt[j - MEASURED_LAG])
            cam_meas[j - k] = rates
            self.cam[1] = max(self.cam[1], float(rates.max()))
        if self.on_rows is not None:
            self.on_rows(batch, cam_cmd, cam_meas)

    def _late(self, t: list[float], new: list[bool], period: float) -> int:
        """Late cycles by the control cycle's schedule (see the module docstring)."""
        due, late = self._due, 0
        for now, fresh in zip(t, new, strict=True):
            if fresh:
                due = now
            elif now - due > period:
                late += 1
                due = now
            due += period
        self._due = due
        return late

    # -- events and health -------------------------------------------------------------------

    def event(self, event: dict[str, Any]) -> None:
        """One event (checked by the reader)."""
        kind = event["kind"]
        self.kinds[kind] = self.kinds.get(kind, 0) + 1
        group = (
            "faults"
            if kind in FAULT_KINDS
            else "stops"
            if kind == "stop"
            else "limits"
            if kind == "limit"
            else None
        )
        if group is not None and len(self.listed[group]) < MAX_LISTED:
            self.listed[group].append({"t": event["t"], "kind": kind, "text": event["text"]})

    def health(self, read: dict[str, Any]) -> None:
        """One health read (checked by the reader)."""
        servos = self.servos
        for servo in read["servos"]:
            s = servos.get(servo["id"])
            if s is None:
                s = servos[servo["id"]] = [-math.inf, math.inf, []]
            if servo["temperature_c"] > s[0]:
                s[0] = servo["temperature_c"]
            if servo["voltage_v"] < s[1]:
                s[1] = servo["voltage_v"]
            if servo["errors"]:
                names = s[2]
                for e in servo["errors"]:
                    if e not in names and len(names) < MAX_ERROR_NAMES:
                        names.append(e)

    # -- the result --------------------------------------------------------------------------

    def result(self, info: ReadInfo) -> dict[str, Any]:
        """The JSON-ready summary (degrees, seconds since the first cycle)."""
        meta = info.meta
        t0 = self.t_first if self.t_first is not None else 0.0
        nan3 = np.full(3, math.nan)
        rms = np.sqrt(self.err_sq / self.err_n) if self.err_n else nan3

        def joints(values: FloatArray) -> dict[str, float | None]:
            return dict(zip(meta.names, _deg(values), strict=True))

        def listed(group: str, count: int) -> dict[str, Any]:
            rows = [
                {"t_s": round(e["t"] - t0, 4), "kind": e["kind"], "text": e["text"]}
                for e in self.listed[group]
            ]
            return {"count": count, "listed": rows}

        stops = self.kinds.get("stop", 0)
        faults = sum(self.kinds.get(k, 0) for k in FAULT_KINDS)
        return {
            "file": str(info.path),
            "complete": info.complete,
            "read_to_byte": info.size if info.stop is None else info.stop.offset,
            "file_bytes": info.size,
            "time_base": "s since the first cycle",
            "t0_s": round(t0, 6),
            "duration_s": round(self.t_last - t0, 4) if self.n else 0.0,
            "cycles": self.n,
            "cycles_by_source": dict(self.sources),
            "rate_hz": meta.rate_hz,
            "late_cycles": self.late,
            "moves": self.kinds.get("move_start", 0),
            "retargets": self.kinds.get("retarget", 0),
            "tracking_error_deg": {
                "worst": joints(self.err_max if self.err_n else nan3),
                "rms": joints(rms),
            },
            "peak_speed_deg_s": {
                "commanded": joints(_finite(self.peak_cmd)),
                "measured": joints(_finite(self.peak_meas)),
                "limit": joints(meta.max_speeds),
            },
            "peak_camera_speed_deg_s": dict(
                zip(("commanded", "measured"), _deg(_finite(np.array(self.cam))), strict=True)
            ),
            "health": {
                sid: {"max_temperature_c": s[0], "min_voltage_v": s[1], "errors": list(s[2])}
                for sid, s in sorted((str(k), v) for k, v in self.servos.items())
            },
            "faults": listed("faults", faults),
            "stops": listed("stops", stops),
            "limits": listed("limits", self.kinds.get("limit", 0)),
            "events": sum(self.kinds.values()),
            "dropped": info.dropped,
            "channels": {
                topic: {"messages": info.counts[topic], "schema": info.schemas.get(topic, "")}
                for topic in sorted(info.counts)
            },
        }


def _finite(values: FloatArray) -> FloatArray:
    return np.where(np.isfinite(values), values, math.nan)


def _deg(values: FloatArray) -> list[float | None]:
    return [None if not math.isfinite(v) else round(math.degrees(v), 4) for v in values]


def _feed(rec: Recording, summary: Summariser) -> None:
    if rec.info is None:
        raise ValueError("a Recording without its ReadInfo (use read_recording)")
    summary.begin(rec.info.meta)
    summary.cycles(rec.batch())
    for event in rec.events:
        summary.event(event)
    for read in rec.health:
        summary.health(read)


def summarise_recording(rec: Recording) -> dict[str, Any]:
    """A JSON-ready summary of ``rec`` (see the module docstring for the definitions)."""
    summary = Summariser()
    _feed(rec, summary)
    assert rec.info is not None
    return summary.result(rec.info)


def joint_speeds(rec: Recording, which: str = "goal") -> tuple[FloatArray, FloatArray]:
    """(times s, (M, 3) joint speeds rad/s): commanded (``which="goal"``, between consecutive
    samples, at the control period) or measured (``"present"``, over :data:`MEASURED_LAG`
    cycles on the loop clock, where read)."""
    commanded = which == "goal"
    seg = _segments(rec)
    lag = 1 if commanded else MEASURED_LAG
    j, v = _speeds(rec.t, seg, getattr(rec, which), lag, 1 / rec.rate_hz if commanded else None, 0)
    read = np.all(np.isfinite(v), axis=1)
    return rec.t[j][read], v[read]


def camera_speed(rec: Recording, which: str = "quat") -> tuple[FloatArray, FloatArray]:
    """(times s, camera angular speed rad/s): commanded (``which="goal_quat"``, consecutive
    samples at the control period) or measured (``"quat"``, over :data:`MEASURED_LAG` cycles on
    the loop clock)."""
    commanded = which == "goal_quat"
    seg = _segments(rec)
    lag = 1 if commanded else MEASURED_LAG
    j, _ = _speeds(rec.t, seg, rec.t, lag, 1 / rec.rate_hz if commanded else None, 0)
    dt = np.full(len(j), 1 / rec.rate_hz) if commanded else rec.t[j] - rec.t[j - lag]
    return rec.t[j], _angle_rates(getattr(rec, which), j, lag, dt)


def _segments(rec: Recording) -> np.ndarray:
    """(N,) segment number of every cycle: a new one at each move start and after a pause."""
    new = np.zeros(len(rec.t), bool)
    new[1:] = np.diff(rec.t) > PAUSE_S
    new[rec.move_starts[(rec.move_starts > 0) & (rec.move_starts < len(rec.t))]] = True
    return np.cumsum(new)
