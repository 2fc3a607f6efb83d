"""The built-in simulated gimbal's memory between CLI runs: a small JSON state file.

Without ``--config`` and ``--port``, each ``gimbalctl`` command builds the packaged simulated
gimbal in-process; this module makes it the same gimbal from one command to the next: after a
command its servos' positions (ticks) and torque are saved, and the next command's simulator
starts there. The file is ``$XDG_STATE_HOME/gimbalctl/sim-state.json`` (default
``~/.local/state/gimbalctl/sim-state.json``); ``gimbalctl sim --reset`` deletes it. A file that
cannot be read, or that does not fit the config (other servo IDs, positions outside the
joints' ranges), is ignored with a warning, never an error. Only positions and torque are
remembered: no alarms, no tripped watchdogs, no faults.

Owns :data:`STATE_VERSION`, :func:`state_file`, :class:`SimState`, :func:`load`,
:func:`with_positions`, :func:`save` and :func:`reset`. Imports only the standard library and
the public config type; it touches the simulator only through ``Gimbal.simulator`` (its
servos' public ``present_position`` and ``torque_enabled``).
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gimbalctl import Gimbal, GimbalConfig

__all__ = ["STATE_VERSION", "SimState", "load", "reset", "save", "state_file", "with_positions"]

STATE_VERSION = 1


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
    file. Written to a temporary file first, then renamed, so a reader never sees half of it."""
    servos = {}
    for sid in gimbal.config.servo_ids:
        servo = gimbal.simulator.servo(sid)
        servos[str(sid)] = {
            "position": int(servo.present_position),
            "torque": bool(servo.torque_enabled),
        }
    path = state_file()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}")
    tmp.write_text(json.dumps({"version": STATE_VERSION, "servos": servos}, indent=1) + "\n")
    os.replace(tmp, path)
    return path


def reset() -> tuple[Path, bool]:
    """Delete the state file; returns it and whether there was one."""
    path = state_file()
    try:
        path.unlink()
    except FileNotFoundError:
        return path, False
    return path, True
