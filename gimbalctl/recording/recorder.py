"""Record what a gimbal's loops publish into one MCAP file, off the control loop's thread.

:class:`Recorder` is a :class:`~gimbalctl.telemetry.Observer`: on the loop's thread each
callback only appends the sample to a bounded queue (a ``deque`` append, no lock, no I/O); a
writer thread wakes every ``flush_s`` seconds, takes everything queued, computes the camera
orientations of each batch of :data:`BATCH` cycles at once and writes the messages
(:class:`~.writer.McapSink`), handing the GIL back to the loop between batches. When
the queue is full (the writer cannot keep up) new samples are dropped and counted, never
waited for: the loop's timing wins over the recording.

Crash safety: after each wake the writer closes the open MCAP chunk and fsyncs the file
(:meth:`~.writer.McapSink.flush`), and a fault or watchdog event wakes it at once; so a
kill -9 or a power loss loses at most the last ``flush_s`` (default :data:`FLUSH_S`) plus
one wake's writing, under a second (``docs/recording.md`` has the cost).

Owns :class:`Recorder`. Imports :mod:`.writer` and the telemetry types; must not import the
controller, ``Gimbal``, the CLI or the simulator.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gimbalctl.dynamixel.health import ServoHealth
from gimbalctl.errors import GimbalError
from gimbalctl.recording.writer import GimbalInfo, McapSink
from gimbalctl.telemetry import CycleSample, Event

__all__ = ["Recorder"]

log = logging.getLogger(__name__)

#: Cycles written between two yields of the GIL (about 1 ms of the writer's work), with one
#: forward-kinematics call for all of them (its fixed cost is ~50 µs).
BATCH = 50
#: Default writer wake (and chunk flush) period, s: what a crash loses at most, plus one wake's
#: work (a few ms at 100 Hz).
FLUSH_S = 0.5
#: Event kinds that wake the writer at once and are flushed to the disk with what precedes
#: them (the cycles that explain a crash).
URGENT = frozenset({"fault", "watchdog"})


class Recorder:
    """Writes one MCAP file from telemetry; subscribe it, then :meth:`close` it.

    Parameters
    ----------
    path : str or Path
        The MCAP file to create (replaced if it exists).
    info : GimbalInfo
        The gimbal (names, limits, servo IDs, rate) for the metadata and the orientations.
    max_queued : int
        Samples, health reads and events held for the writer at most; more are dropped.
    flush_s : float or None
        How often the writer thread wakes to write what is queued, s (default :data:`FLUSH_S`,
        0.1 s with a live view); it closes the open chunk and fsyncs the file at the wakes at
        least :data:`FLUSH_S` apart (and after a fault or watchdog event).
    live_view_port : int or None
        Also serve the channels live to Foxglove on 127.0.0.1 at this port (0: any free one).
    sync : bool
        Close the chunk and fsync at every wake and after a fault (default); False leaves
        chunks open until they hold 1 MB, as before crash safety (for benchmarks).

    Attributes: ``cycles``, ``healths``, ``events`` (written so far), ``dropped`` (samples the
    full queue refused), ``flushes`` (chunks closed and fsynced), ``path``. Raises InputError
    naming the file if it cannot be created.
    """

    def __init__(
        self,
        path: str | Path,
        info: GimbalInfo,
        *,
        max_queued: int = 100_000,
        flush_s: float | None = None,
        live_view_port: int | None = None,
        sync: bool = True,
    ) -> None:
        self.path = Path(path)
        self.sync = sync
        self.max_queued = max_queued
        self.flush_s = flush_s or (FLUSH_S if live_view_port is None else 0.1)
        self.cycles = self.healths = self.events = self.dropped = self.flushes = 0
        self._sink: McapSink | None = McapSink(self.path, info, live_view_port=live_view_port)
        self.live_view_port = self._sink.live_view_port
        """The live view's TCP port on 127.0.0.1, or None."""
        self._queue: deque[tuple[str, Any, Any]] = deque()
        self._wake = threading.Event()
        self._closing = False
        self._flushed = -math.inf  # (monotonic time of the last flush)
        self._failure: BaseException | None = None
        self._thread = threading.Thread(
            target=self._write_loop, name=f"recorder {self.path.name}", daemon=True
        )
        self._thread.start()

    # -- on the control loop's thread: append only -----------------------------------------

    def on_cycle(self, sample: CycleSample) -> None:
        """Queue one control cycle."""
        if len(self._queue) < self.max_queued:
            self._queue.append(("c", sample, None))
        else:
            self.dropped += 1

    def on_health(self, t: float, health: Mapping[int, ServoHealth]) -> None:
        """Queue one health read (servo ID -> health) at loop time ``t``, s."""
        if len(self._queue) < self.max_queued:
            self._queue.append(("h", t, dict(health)))
        else:
            self.dropped += 1

    def on_event(self, event: Event) -> None:
        """Queue one event (kept even when the queue is full: events are rare and matter); a
        fault or watchdog event wakes the writer, which flushes it to the disk."""
        self._queue.append(("e", event, None))
        if event.kind in URGENT:
            self._wake.set()

    # -- the writer thread -------------------------------------------------------------------

    def _write_loop(self) -> None:
        while True:
            closing = self._closing  # (set before the wake: read first, drained after)
            try:
                due = self._flushed + 0.9 * max(self.flush_s, FLUSH_S)  # (a live view wakes
                if self._drain() and not closing and time.monotonic() >= due:  # it more often)
                    self._flush()
            except BaseException as exc:  # keep the loop running; the caller learns at close()
                self._failure = exc
                self._queue.clear()
                return
            if closing:
                return
            if self._wake.wait(self.flush_s):
                self._wake.clear()

    def _flush(self) -> None:
        if self.sync and self._sink is not None:
            self._sink.flush()
            self.flushes += 1
            self._flushed = time.monotonic()

    def _drain(self) -> bool:
        """Write everything queued; True if anything was."""
        queue, sink = self._queue, self._sink
        if sink is None or not queue:
            return False
        cycles: list[CycleSample] = []
        while queue:
            kind, a, b = queue.popleft()
            if kind == "c":
                cycles.append(a)
                if len(cycles) == BATCH:
                    sink.write_cycles(cycles)
                    self.cycles += BATCH
                    cycles = []
                    time.sleep(0)  # hand the GIL to the control loop if it is waiting
                continue
            sink.write_cycles(cycles)  # keep the order of cycles, health reads and events
            self.cycles += len(cycles)
            cycles = []
            if kind == "h":
                sink.write_health(a, b)
                self.healths += 1
            else:
                sink.write_event(a)
                self.events += 1
                if a.kind in URGENT:  # on the disk now, with the cycles before it
                    self._flush()
        sink.write_cycles(cycles)
        self.cycles += len(cycles)
        return True

    # -- lifecycle ---------------------------------------------------------------------------

    def close(self) -> None:
        """Write what is queued, finish the file and join the writer thread. Raises a
        GimbalError naming the file if writing failed (the loop itself was never stopped)."""
        if self._sink is None:
            return
        self._closing = True
        self._wake.set()
        self._thread.join()
        sink, self._sink = self._sink, None
        counts = {
            "cycles": self.cycles,
            "healths": self.healths,
            "events": self.events,
            "dropped": self.dropped,
        }
        try:
            sink.close(counts)
        except Exception as exc:
            self._failure = self._failure or exc
        if self._failure is not None:
            raise GimbalError(f"recording {self.path}: writing failed: {self._failure}")
        if self.dropped:
            log.warning("recording %s: %d samples dropped (queue full)", self.path, self.dropped)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
