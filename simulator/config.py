"""Reading the simulator's part of a gimbal description (TOML, already parsed to a mapping).

Keys read (everything else is left to gimbalctl)::

    [bus]        baudrate (bps), protocol (1.0 or 2.0)
    [[joint]]    id, model, zero_tick (optional: the initial position, ticks)
    [simulator]  wire_timing (bool), goal_limit ("error" | "clamp"),
                 fast_read_missing ("truncate" | "silent"), unstuffed ("resync" | "accept"),
                 seed (int), factory (bool: factory-fresh servos, plugged in one at a time),
                 initial_position = {"<id>" = ticks, ...}
    [[simulator.servo]]   extra servos: id, model, position (optional)
    [[simulator.faults]]  kind = "drop" | "corrupt" | "truncate" | "delay" (replies),
                          "corrupt_instruction", "absent", "silent", "overheat", "overload";
                          nth | rate, servo_id, count, keep, seconds, packets, celsius

Every bad value raises :class:`SimulatorConfigError` naming the source and the dotted key.

Owns: :class:`BusSpec` and :func:`parse_mapping`. Must not import the bus (the bus imports this);
knows :class:`simulator.faults.Faults` only as a type.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from simulator.errors import SimulatorConfigError
from simulator.models import MODELS, model_by_name
from simulator.registers import X_BAUDS

if TYPE_CHECKING:
    from simulator.faults import Faults

__all__ = ["BusSpec", "parse_mapping"]

_SIM_KEYS = frozenset({"wire_timing", "goal_limit", "fast_read_missing", "unstuffed", "seed",
                       "initial_position", "faults", "servo", "factory"})
_FAULT_KINDS = ("drop", "corrupt", "truncate", "delay", "corrupt_instruction", "absent",
                "silent", "overheat", "overload")
_FAULT_KEYS = frozenset({"kind", "nth", "rate", "servo_id", "count", "keep", "seconds",
                         "packets", "celsius"})


@dataclass
class BusSpec:
    """What a :class:`simulator.SimulatedBus` is built from."""

    source: str
    baudrate: int
    protocol: float
    servos: list[tuple[int, str]]
    positions: dict[int, float] = field(default_factory=dict)
    wire_timing: bool = True
    goal_limit: str = "error"
    fast_read_missing: str = "truncate"
    unstuffed: str = "resync"
    seed: int = 0
    factory: bool = False
    faults: list[tuple[str, dict[str, Any]]] = field(default_factory=list)

    def install_faults(self, faults: Faults) -> None:
        """Add the configured fault rules to ``faults`` (a bus's fault injector)."""
        f = faults
        for key, rule in self.faults:
            kind = rule["kind"]
            args = {k: v for k, v in rule.items() if k != "kind"}
            try:
                if kind in ("drop", "corrupt", "truncate", "delay"):
                    getattr(f, f"{kind}_reply")(**args)
                elif kind == "corrupt_instruction":
                    f.corrupt_instruction(**args)
                elif kind == "absent":
                    f.set_absent(args["servo_id"])
                elif kind == "silent":
                    f.silence(args["servo_id"], args.get("packets"))
                elif kind == "overheat":
                    f.overheat(args["servo_id"], args.get("celsius"))
                elif kind == "overload":
                    f.overload(args["servo_id"])
            except TypeError as exc:
                raise SimulatorConfigError(f"keys do not fit kind {kind!r}: {exc}",
                                           path=self.source, key=key) from None
            except KeyError as exc:
                raise SimulatorConfigError(f"kind {kind!r} needs {exc.args[0]!r}",
                                           path=self.source, key=key) from None
            except SimulatorConfigError as exc:
                raise SimulatorConfigError(str(exc), path=self.source, key=key) from None


def _err(source: str, key: str, message: str) -> SimulatorConfigError:
    return SimulatorConfigError(message, path=source, key=key)


def _table(data: Mapping[str, Any], name: str, source: str, *, required: bool) -> Mapping:
    value = data.get(name)
    if value is None:
        if required:
            raise _err(source, name, "missing table")
        return {}
    if not isinstance(value, Mapping):
        raise _err(source, name, f"must be a table, not {type(value).__name__}")
    return value


def _int(value: Any, source: str, key: str, lo: int | None = None,
         hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _err(source, key, f"{value!r} must be an integer")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise _err(source, key, f"{value} is outside {lo}..{hi}")
    return value


def _number(value: Any, source: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _err(source, key, f"{value!r} must be a number")
    if not math.isfinite(value):
        raise _err(source, key, f"{value!r} must be a finite number")
    return float(value)


def _position(value: Any, source: str, key: str) -> float:
    """A start position, ticks: finite and inside a 4-byte signed register."""
    ticks = _number(value, source, key)
    if not -(2**31) <= ticks < 2**31:
        raise _err(source, key, f"{value!r} ticks does not fit the 4-byte position register")
    return ticks


def _choice(value: Any, source: str, key: str, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise _err(source, key, f"{value!r} must be one of {', '.join(map(repr, choices))}")
    return str(value)


def _servo_entry(entry: Any, key: str, source: str, pos_key: str) -> tuple[int, str, Any]:
    if not isinstance(entry, Mapping):
        raise _err(source, key, "must be a table")
    if "id" not in entry:
        raise _err(source, f"{key}.id", "missing")
    if "model" not in entry:
        raise _err(source, f"{key}.model", "missing")
    model = entry["model"]
    if not isinstance(model, str):
        raise _err(source, f"{key}.model", f"{model!r} must be a string")
    try:
        m = model_by_name(model)
    except KeyError:
        raise _err(source, f"{key}.model",
                   f"unknown servo model {model!r}; known: {', '.join(MODELS)}") from None
    id_max = 252 if m.protocol == 2.0 else 253
    sid = _int(entry["id"], source, f"{key}.id", 0, id_max)
    return sid, m.name, entry.get(pos_key)


def _baud_ok(model: str, baudrate: int) -> bool:
    if model_by_name(model).protocol == 2.0:
        return baudrate in X_BAUDS.values()
    return any(abs(2_000_000 / (n + 1) - baudrate) <= 0.03 * baudrate for n in range(255))


def parse_mapping(data: Mapping[str, Any], source: str = "<mapping>") -> BusSpec:
    """Validate the simulator's keys of ``data`` (named ``source`` in errors) -> BusSpec."""
    if not isinstance(data, Mapping):
        raise SimulatorConfigError(f"the description must be a mapping, not "
                                   f"{type(data).__name__}", path=source)
    bus = _table(data, "bus", source, required=True)
    if "baudrate" not in bus:
        raise _err(source, "bus.baudrate", "missing")
    baudrate = _int(bus["baudrate"], source, "bus.baudrate", 1)
    protocol = _number(bus.get("protocol", 2.0), source, "bus.protocol")
    if protocol not in (1.0, 2.0):
        raise _err(source, "bus.protocol", f"{protocol} must be 1.0 or 2.0")
    sim = _table(data, "simulator", source, required=False)
    for k in sim:
        if k not in _SIM_KEYS:
            raise _err(source, f"simulator.{k}",
                       f"unknown key; known: {', '.join(sorted(_SIM_KEYS))}")
    servos: list[tuple[int, str]] = []
    positions: dict[int, float] = {}
    joints = data.get("joint", [])
    if not isinstance(joints, list):
        raise _err(source, "joint", "must be an array of tables ([[joint]])")
    extra = sim.get("servo", [])
    if not isinstance(extra, list):
        raise _err(source, "simulator.servo", "must be an array of tables ([[simulator.servo]])")
    entries = [(f"joint[{i}]", e, "zero_tick") for i, e in enumerate(joints)]
    entries += [(f"simulator.servo[{i}]", e, "position") for i, e in enumerate(extra)]
    seen: dict[int, str] = {}
    for key, entry, pos_key in entries:
        sid, model, pos = _servo_entry(entry, key, source, pos_key)
        if sid in seen:
            raise _err(source, f"{key}.id", f"ID {sid} is also used by {seen[sid]}")
        if model_by_name(model).protocol == 1.0 and protocol != 1.0:
            raise _err(source, f"{key}.model",
                       f"{model} speaks Protocol 1.0 only, but bus.protocol is {protocol}")
        seen[sid] = key
        servos.append((sid, model))
        if pos is not None:
            positions[sid] = _position(pos, source, f"{key}.{pos_key}")
    if not servos:
        raise _err(source, "joint", "no servos: give at least one [[joint]] with id and model")
    for sid, model in servos:
        if not _baud_ok(model, baudrate):
            raise _err(source, "bus.baudrate",
                       f"{baudrate} bps is not a baud rate a {model} (ID {sid}) can be set to")
    init = sim.get("initial_position", {})
    if not isinstance(init, Mapping):
        raise _err(source, "simulator.initial_position", "must be a table of ID = ticks")
    for k, v in init.items():
        key = f"simulator.initial_position.{k}"
        try:
            sid = int(k)
        except ValueError:
            raise _err(source, key, f"{k!r} is not a servo ID") from None
        if sid not in seen:
            raise _err(source, key, f"no servo with ID {sid}")
        positions[sid] = _position(v, source, key)
    wire = sim.get("wire_timing", True)
    if not isinstance(wire, bool):
        raise _err(source, "simulator.wire_timing", f"{wire!r} must be true or false")
    factory = sim.get("factory", False)
    if not isinstance(factory, bool):
        raise _err(source, "simulator.factory", f"{factory!r} must be true or false")
    if factory and protocol != 2.0:
        raise _err(source, "simulator.factory",
                   "factory-fresh servos need Protocol 2.0 (a new servo is plugged in when the "
                   "host looks for one with a broadcast Ping)")
    spec = BusSpec(
        source=source, baudrate=baudrate, protocol=protocol, servos=servos,
        positions=positions, wire_timing=wire,
        goal_limit=_choice(sim.get("goal_limit", "error"), source, "simulator.goal_limit",
                           ("error", "clamp")),
        fast_read_missing=_choice(sim.get("fast_read_missing", "truncate"), source,
                                  "simulator.fast_read_missing", ("truncate", "silent")),
        unstuffed=_choice(sim.get("unstuffed", "resync"), source, "simulator.unstuffed",
                          ("resync", "accept")),
        seed=_int(sim.get("seed", 0), source, "simulator.seed"),
        factory=factory,
    )
    faults = sim.get("faults", [])
    if not isinstance(faults, list):
        raise _err(source, "simulator.faults", "must be an array of tables ([[simulator.faults]])")
    for i, rule in enumerate(faults):
        key = f"simulator.faults[{i}]"
        if not isinstance(rule, Mapping):
            raise _err(source, key, "must be a table")
        for k in rule:
            if k not in _FAULT_KEYS:
                raise _err(source, f"{key}.{k}",
                           f"unknown key; known: {', '.join(sorted(_FAULT_KEYS))}")
        _choice(rule.get("kind"), source, f"{key}.kind", _FAULT_KINDS)
        if "servo_id" in rule and _int(rule["servo_id"], source, f"{key}.servo_id") not in seen:
            raise _err(source, f"{key}.servo_id", f"no servo with ID {rule['servo_id']!r}")
        spec.faults.append((key, dict(rule)))
    return spec
