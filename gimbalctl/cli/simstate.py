"""The built-in simulated gimbal's memory between CLI runs: a small JSON state file.

Without ``--config`` and ``--port``, each ``gimbalctl`` command builds the packaged simulated
gimbal in-process; this module makes it the same gimbal from one command to the next: after a
command its servos' positions (ticks) and torque are saved, and the next command's simulator
starts there. The file is ``$XDG_STATE_HOME/gimbalctl/sim-state.json`` (default
``~/.local/state/gimbalctl/sim-state.json``); ``gimbalctl sim --reset`` deletes it. A file that
cannot be read, or that does not fit the config (other servo IDs, positions outside the
joints' ranges), is ignored with a warning, never an error. Only positions and torque are
remembered: no alarms, no tripped watchdogs, no faults.

One process at a time owns the remembered simulator (:func:`claim`: an exclusive ``flock`` on
``sim-state.lock`` beside the file, which the kernel releases even after a kill -9); a second
gets :class:`~gimbalctl.errors.PortInUseError` naming the owner, as a busy serial port does.
(Sharing was weighed: every process holds its own in-process copy, so sharing would need one
of them to serve the others, which is what ``gimbalctl sim`` and ``--port`` are for.) While a
command runs, :class:`Autosave` writes the pose of the last control cycle every
:data:`AUTOSAVE_S` seconds, so a killed process loses at most that much motion.

Owns :data:`STATE_VERSION`, :data:`AUTOSAVE_S`, :func:`state_file`, :class:`SimState`,
:func:`load`, :func:`with_positions`, :func:`save`, :func:`reset`, :func:`claim`,
:class:`Owner` and :class:`Autosave`. Imports only the standard library, the public config
type and the error tree; it touches the simulator only through ``Gimbal.simulator`` (its
servos' public ``present_position`` and ``torque_enabled``) and the gimbal's telemetry.
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import os
import sys
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gimbalctl import Gimbal, GimbalConfig
from gimbalctl.errors import PortInUseError

__all__ = [
    "AUTOSAVE_S",
    "STATE_VERSION",
    "Autosave",
    "Owner",
    "SimState",
    "claim",
    "load",
    "reset",
    "save",
    "state_file",
    "with_positions",
]

STATE_VERSION = 1
AUTOSAVE_S = 0.5
"""How often (s) a running command writes the pose of its last control cycle."""


@dataclass(frozen=True)
class SimState:
    """What is remembered: ``positions`` (servo ID -> Present Position, ticks) and ``torque``
    (servo ID -> torque on)."""

    positions: dict[int, int]
    torque: dict[int, bool]


def state_file(env: Mapping[str, str] | None = None) -> Path:
    """The state file: under ``$XDG_STATE_HOME`` (when set to an absolute path, as the XDG
    Base Directory spec asks), else under ``~/.local/state``."""
    env = os.environ if env is None else env
    base = env.get("XDG_STATE_HOME", "")
    root = Path(base) if os.path.isabs(base) else Path.home() / ".local" / "state"
    return root / "gimbalctl" / "sim-state.json"


def load(
    config: GimbalConfig, tick_limits: Mapping[int, tuple[int, int]]
) -> tuple[SimState | None, str | None]:
    """The remembered state for ``config``'s servos, or None; and a warning for a state file
    that exists but is ignored (unreadable, or for other servos, or outside ``tick_limits``:
    servo ID -> (lowest, highest) tick)."""
    path = state_file()
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None, None
    except (OSError, ValueError) as exc:
        return None, f"ignoring the simulator state {path}: {exc}"
    try:
        state = _parse(doc, config, tick_limits)
    except (KeyError, TypeError, ValueError) as exc:
        return None, f"ignoring the simulator state {path}: {exc}"
    return state, None


def _parse(doc: Any, config: GimbalConfig, tick_limits: Mapping[int, tuple[int, int]]) -> SimState:
    if not isinstance(doc, dict) or doc.get("version") != STATE_VERSION:
        raise ValueError(f"not a version {STATE_VERSION} state file")
    servos = doc["servos"]
    ids = sorted(int(k) for k in servos)
    if ids != sorted(config.servo_ids):
        raise ValueError(f"it is for servo IDs {ids}, the config has {sorted(config.servo_ids)}")
    positions, torque = {}, {}
    for sid in config.servo_ids:
        entry = servos[str(sid)]
        tick, on = entry["position"], entry["torque"]
        lo, hi = tick_limits[sid]
        if isinstance(tick, bool) or not isinstance(tick, int) or not lo <= tick <= hi:
            raise ValueError(f"servo ID {sid}: position {tick!r} is not a tick in [{lo}, {hi}]")
        if not isinstance(on, bool):
            raise ValueError(f"servo ID {sid}: torque {on!r} is not true or false")
        positions[sid], torque[sid] = tick, on
    return SimState(positions, torque)


def with_positions(config: GimbalConfig, positions: Mapping[int, int]) -> GimbalConfig:
    """``config`` whose simulator starts its servos at ``positions`` (ID -> ticks), through
    the simulator's own ``[simulator].initial_position`` key."""
    raw = dict(config.raw)
    section = dict(raw.get("simulator", {}))
    section["initial_position"] = {str(sid): tick for sid, tick in positions.items()}
    raw["simulator"] = section
    return dataclasses.replace(config, raw=raw)


def save(gimbal: Gimbal) -> Path:
    """Write where the in-process simulator's servos are now, and their torque; returns the
    file (see :func:`write`)."""
    positions, torque = {}, {}
    for sid in gimbal.config.servo_ids:
        servo = gimbal.simulator.servo(sid)
        positions[sid] = int(servo.present_position)
        torque[sid] = bool(servo.torque_enabled)
    return write(positions, torque)


def write(
    positions: Mapping[int, int], torque: Mapping[int, bool], *, moving: bool = False
) -> Path:
    """Write ``positions`` (servo ID -> ticks) and ``torque`` (ID -> on) with the time they
    were taken (``sampled_at``, Unix s) and whether a move was under way; returns the file.
    Written to a temporary file, flushed to disk, then renamed, so a reader (or the next
    command after a crash) never sees half of it."""
    servos = {
        str(sid): {"position": int(tick), "torque": bool(torque[sid])}
        for sid, tick in positions.items()
    }
    doc = {"version": STATE_VERSION, "servos": servos, "sampled_at": time.time(), "moving": moving}
    path = state_file()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}")
    with tmp.open("w", encoding="utf-8") as fh:
        fh.write(json.dumps(doc, indent=1) + "\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path


def reset() -> tuple[Path, bool]:
    """Delete the state file; returns it and whether there was one. PortInUseError while
    another process owns the simulator (it would write the file again)."""
    path = state_file()
    with claim():
        try:
            path.unlink()
        except FileNotFoundError:
            return path, False
    return path, True


class Owner:
    """This process's hold on the remembered simulator (from :func:`claim`); a context
    manager, released by :meth:`release` or at exit (by the kernel, even after a kill -9)."""

    def __init__(self, fd: int | None) -> None:
        self._fd: int | None = fd

    def release(self) -> None:
        """Give the simulator up (safe to call twice)."""
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)  # closing the descriptor drops the flock

    def __enter__(self) -> Owner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def claim() -> Owner:
    """Own the remembered simulator, or PortInUseError naming the process that does. Where
    the lock file cannot be made, the state cannot be saved either (that is warned about
    after the command): then nothing is held."""
    path = state_file().with_name("sim-state.lock")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:
        return Owner(None)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = os.pread(fd, 512, 0).decode("utf-8", "replace").strip() or "another process"
        os.close(fd)
        raise PortInUseError(
            f"the built-in simulator is in use by {holder}; run one command at a time on it, "
            "or serve a simulator to several with `gimbalctl sim` and `--port`"
        ) from None
    command = " ".join(["gimbalctl", *sys.argv[1:]])[:200]
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"pid {os.getpid()} ({command})\n".encode(), 0)
    return Owner(fd)


class Autosave:
    """While a command runs: every :data:`AUTOSAVE_S` s, the goal ticks of the latest control
    cycle are written (:func:`write`, torque on, ``moving``) from a thread of its own.

    It is a telemetry observer: the control loop only drops its sample in a slot (no file I/O
    on the loop's thread). Use as a context manager around the command's work."""

    def __init__(self, gimbal: Gimbal, period_s: float = AUTOSAVE_S) -> None:
        self.ids = tuple(gimbal.config.servo_ids)
        self.telemetry = gimbal.telemetry
        self.period_s = period_s
        self._latest: tuple[int, ...] | None = None
        self._saved: tuple[int, ...] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sim-autosave", daemon=True)
        self._unsubscribe = lambda: None
        self.error: OSError | None = None

    # the Observer protocol (called on the control loop's thread)
    def on_cycle(self, sample: Any) -> None:
        """Keep the cycle's goal ticks (joint order)."""
        self._latest = tuple(int(t) for t in sample.goal_ticks)

    def on_health(self, t: float, health: Any) -> None:
        """Not used."""

    def on_event(self, event: Any) -> None:
        """Not used."""

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            latest = self._latest
            if latest is None or latest == self._saved:
                continue
            try:
                write(
                    dict(zip(self.ids, latest, strict=True)),
                    dict.fromkeys(self.ids, True),
                    moving=True,
                )
            except OSError as exc:  # reported once, by the caller, after the command
                self.error = exc
                return
            self._saved = latest

    def __enter__(self) -> Autosave:
        self._unsubscribe = self.telemetry.subscribe(self)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._unsubscribe()
        self._stop.set()
        self._thread.join()
