"""Check every field of a recording that the reader uses, before it is used.

A recording is read as data from outside: each JSON message and each metadata string is
checked for its type, length and range here, and a wrong one raises :class:`FieldError` naming
the field (``goal_ticks[2]``, ``servos[0].temperature_c``, ``rate_hz``) and what was found; the
reader adds the file, topic, message number and byte offset. Unknown extra keys are ignored
(newer writers may add some).

Two ways to the same checks: the fast path decodes and checks many cycle messages (or one
health read) at once with ``msgspec`` into typed structs whose constraints are the checks below
(:func:`fast_cycles`, :func:`fast_health`); it only says yes or no. Where it says no, the
one-by-one path (:func:`cycle_row`, :func:`health_dict` of :func:`decode_json`) is the authority
and names the first wrong field (it may also accept what the fast path refused, such as an
escaped lone surrogate in a string). The fast path never accepts what the one-by-one path
refuses (``tests/gimbalctl/recording/test_fast_fields.py`` checks that they agree).

Owns :class:`FieldError`, :class:`GimbalMeta`, :class:`Cycle`, :func:`gimbal_meta`,
:func:`cycle_row`, :func:`fast_cycles`, :func:`event_dict`, :func:`health_dict`,
:func:`fast_health`, :func:`decode_json` and the bounds. Imports numpy and msgspec only.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Annotated, Any

import msgspec
import numpy as np

__all__ = [
    "Cycle",
    "FieldError",
    "GimbalMeta",
    "cycle_row",
    "decode_json",
    "event_dict",
    "fast_cycles",
    "fast_health",
    "gimbal_meta",
    "health_dict",
]

#: A goal in ticks is a 32-bit signed register value (Goal Position, 4 bytes).
TICK_LIMIT = 2**31
#: Longest string kept from a message (kind, source, error names), characters.
MAX_NAME = 64
#: Longest free text kept (an event's text), characters.
MAX_TEXT = 4096
#: Most servos in one health read, and distinct servo IDs (Dynamixel IDs 0 to 252).
MAX_SERVOS = 253
#: Most entries of a list the reader walks (a plan's waypoint times, a servo's error names).
MAX_LIST = 10_000
#: Highest control rate a recording may state, Hz.
MAX_RATE_HZ = 10_000.0
#: Longest JSON message read, bytes (a plan event of 10,000 waypoints is about 1 MB).
MAX_MESSAGE_BYTES = 4 * 2**20
#: Deepest JSON nesting accepted (gimbalctl writes at most 4 levels).
MAX_DEPTH = 32

_SEQUENCE_AXES = set("xyz")


class FieldError(ValueError):
    """A field of a recording is missing or wrong; ``str()`` names it and what was found."""


def _show(value: Any) -> str:
    text = json.dumps(value) if _plain(value) else type(value).__name__
    return text if len(text) <= 40 else text[:37] + "..."


def _plain(value: Any) -> bool:
    return value is None or isinstance(value, bool | int | float | str)


def finite(value: Any) -> bool:
    """A JSON number (int or float, not a bool) that is finite as a float (an integer too
    large for a float, such as 10**400, is not)."""
    if type(value) is float:
        return math.isfinite(value)
    if type(value) is int:
        try:
            return math.isfinite(float(value))
        except OverflowError:
            return False
    return False


def number(obj: dict[str, Any], key: str, where: str = "") -> float:
    """``obj[key]`` as a finite float (JSON number, not a bool)."""
    value: Any = obj.get(key)
    if not finite(value):
        raise FieldError(f"{where}{key}: expected a finite number, got {_show(value)}")
    return float(value)


def text(obj: dict[str, Any], key: str, limit: int = MAX_NAME, where: str = "") -> str:
    """``obj[key]`` as a string of at most ``limit`` characters."""
    value = obj.get(key)
    if type(value) is not str or len(value) > limit:
        raise FieldError(f"{where}{key}: expected a string of at most {limit} characters, got "
                       f"{_show(value)}")
    return value


def _vec3(obj: dict[str, Any], key: str, nullable: bool) -> list[float] | None:
    value = obj.get(key)
    if value is None and nullable and key in obj:
        return None
    if type(value) is not list or len(value) != 3:
        what = "3 numbers" + (" or null" if nullable else "")
        raise FieldError(f"{key}: expected {what}, got {_show(value)}")
    for k, x in enumerate(value):
        if not finite(x):
            raise FieldError(f"{key}[{k}]: expected a finite number, got {_show(x)}")
    return value


def _obj(value: Any, what: str) -> dict[str, Any]:
    if type(value) is not dict:
        raise FieldError(f"{what}expected a JSON object, got {_show(value)}")
    return value


def decode_json(data: bytes) -> Any:
    """A message's JSON; FieldError if it is not UTF-8 JSON or nests deeper than MAX_DEPTH."""
    if data.count(b"[") + data.count(b"{") > MAX_DEPTH and _depth(data) > MAX_DEPTH:
        raise FieldError(f"nested deeper than {MAX_DEPTH} levels")
    try:
        return json.loads(data)
    except (ValueError, RecursionError) as exc:
        raise FieldError(f"not JSON ({type(exc).__name__})") from None


def _depth(data: bytes) -> int:
    """The deepest bracket nesting in ``data`` (outside strings), cheaply."""
    depth = deepest = 0
    in_string = escaped = False
    for byte in data:
        if in_string:
            if escaped:
                escaped = False
            elif byte == 0x5C:  # backslash
                escaped = True
            elif byte == 0x22:
                in_string = False
        elif byte == 0x22:
            in_string = True
        elif byte in (0x5B, 0x7B):
            depth += 1
            deepest = max(deepest, depth)
        elif byte in (0x5D, 0x7D):
            depth -= 1
    return deepest


def cycle_row(value: Any) -> tuple[Any, ...]:
    """A ``/gimbal/cycle`` message checked: (t, source, goal, goal_ticks, present, error)."""
    obj = _obj(value, "")
    t = number(obj, "t")
    source = text(obj, "source")
    goal = _vec3(obj, "goal", False)
    ticks = obj.get("goal_ticks")
    if type(ticks) is not list or len(ticks) != 3:
        raise FieldError(f"goal_ticks: expected 3 integers, got {_show(ticks)}")
    for k, x in enumerate(ticks):
        if type(x) is not int or not -TICK_LIMIT <= x < TICK_LIMIT:
            raise FieldError(
                f"goal_ticks[{k}]: expected an integer within ±2**31, got {_show(x)}"
            )
    present = _vec3(obj, "present", True)
    error = _vec3(obj, "error", True)
    return t, source, goal, ticks, present, error


def event_dict(value: Any) -> dict[str, Any]:
    """A ``/gimbal/events`` message checked (t, kind, text, data; a plan's ``waypoint_t``)."""
    obj = _obj(value, "")
    data = _obj(obj.get("data"), "data: ")
    out = {
        "t": number(obj, "t"),
        "kind": text(obj, "kind"),
        "text": text(obj, "text", MAX_TEXT),
        "data": data,
    }
    if out["kind"] == "plan":
        times = data.get("waypoint_t", [])
        if type(times) is not list or len(times) > MAX_LIST:
            raise FieldError(f"data.waypoint_t: expected a list of numbers, got {_show(times)}")
        for k, x in enumerate(times):
            if not finite(x):
                raise FieldError(f"data.waypoint_t[{k}]: expected a finite number, got {_show(x)}")
    return out


def health_dict(value: Any) -> dict[str, Any]:
    """A ``/gimbal/health`` message checked: t and servos (id, temperature_c, voltage_v,
    hardware_error, errors)."""
    obj = _obj(value, "")
    t = number(obj, "t")
    servos = obj.get("servos")
    if type(servos) is not list or len(servos) > MAX_SERVOS:
        raise FieldError(f"servos: expected a list of at most {MAX_SERVOS} objects, got "
                       f"{_show(servos)}")
    out = []
    for k, item in enumerate(servos):
        where = f"servos[{k}]."
        servo = _obj(item, where[:-1] + ": ")
        sid = servo.get("id")
        if type(sid) is not int or not 0 <= sid < MAX_SERVOS:
            raise FieldError(f"{where}id: expected a servo ID 0 to 252, got {_show(sid)}")
        errors = servo.get("errors", [])
        if type(errors) is not list or len(errors) > MAX_LIST:
            raise FieldError(f"{where}errors: expected a list of names, got {_show(errors)}")
        for j, name in enumerate(errors):
            if type(name) is not str or len(name) > MAX_NAME:
                raise FieldError(f"{where}errors[{j}]: expected a name, got {_show(name)}")
        bits = servo.get("hardware_error", 0)
        if type(bits) is not int or not 0 <= bits < 256:
            raise FieldError(f"{where}hardware_error: expected a byte 0 to 255, got {_show(bits)}")
        out.append({
            "id": sid,
            "hardware_error": bits,
            "temperature_c": number(servo, "temperature_c", where),
            "voltage_v": number(servo, "voltage_v", where),
            "errors": errors,
        })
    return {"t": t, "servos": out}


@dataclass(frozen=True)
class GimbalMeta:
    """The ``gimbal`` metadata record, checked: joint ``names`` and ``servo_ids`` (3 each),
    ``lower``, ``upper`` (rad), ``max_speeds`` (rad/s), ``rate_hz``, ``sequence``."""

    names: tuple[str, ...]
    servo_ids: tuple[int, ...]
    lower: np.ndarray
    upper: np.ndarray
    max_speeds: np.ndarray
    rate_hz: float
    sequence: str


def _meta_json(meta: dict[str, str], key: str) -> Any:
    if key not in meta:
        raise FieldError(f"{key}: missing")
    raw = meta[key]
    if len(raw) > MAX_TEXT:
        raise FieldError(f"{key}: longer than {MAX_TEXT} characters")
    try:
        return decode_json(raw.encode())
    except FieldError as exc:
        raise FieldError(f"{key}: {exc}") from None


def _meta_list(meta: dict[str, str], key: str, kind: str) -> list[Any]:
    value = _meta_json(meta, key)
    if type(value) is not list or len(value) != 3:
        raise FieldError(f"{key}: expected 3 {kind} (one per joint), got {_show(value)}")
    return value


def _degrees(meta: dict[str, str], key: str, *, positive: bool) -> np.ndarray:
    values = _meta_list(meta, key, "numbers")
    for k, x in enumerate(values):
        # (a limit may be infinite: no limit; an integer too large for a float is refused)
        ok = finite(x) or (type(x) is float and not math.isnan(x) and not positive)
        if ok and positive:
            ok = x > 0
        if not ok:
            want = "a positive finite number" if positive else "a number"
            raise FieldError(f"{key}[{k}]: expected {want}, got {_show(x)}")
    return np.radians(np.array(values, float))


def gimbal_meta(meta: dict[str, str]) -> GimbalMeta:
    """The ``gimbal`` metadata record checked field by field (FieldError names the key)."""
    names = _meta_list(meta, "names", "joint names")
    for k, name in enumerate(names):
        if type(name) is not str or not 0 < len(name) <= MAX_NAME:
            raise FieldError(f"names[{k}]: expected a joint name, got {_show(name)}")
    if len(set(names)) != 3:
        raise FieldError(f"names: expected 3 different joint names, got {_show(names)}")
    ids = _meta_list(meta, "servo_ids", "servo IDs")
    for k, sid in enumerate(ids):
        if type(sid) is not int or not 0 <= sid < MAX_SERVOS:
            raise FieldError(f"servo_ids[{k}]: expected a servo ID 0 to 252, got {_show(sid)}")
    lower = _degrees(meta, "min_deg", positive=False)
    upper = _degrees(meta, "max_deg", positive=False)
    for k in range(3):
        if not lower[k] < upper[k]:
            raise FieldError(f"min_deg[{k}], max_deg[{k}]: expected min < max")
    speeds = _degrees(meta, "max_speed_deg_s", positive=True)
    try:
        rate = float(meta.get("rate_hz", "missing"))
    except ValueError:
        rate = math.nan
    if not 0 < rate <= MAX_RATE_HZ:  # (NaN fails too)
        raise FieldError(
            f"rate_hz: expected a rate above 0 and at most {MAX_RATE_HZ:g} Hz, got "
            f"{_show(meta.get('rate_hz'))}"
        )
    sequence = meta.get("sequence", "")
    axes = sequence.lower()
    if (
        len(sequence) != 3
        or not set(axes) <= _SEQUENCE_AXES
        or axes[0] == axes[1]
        or axes[1] == axes[2]
        or not (sequence.isupper() or sequence.islower())
    ):
        raise FieldError(
            f"sequence: expected an Euler axis sequence such as 'ZYX', got {_show(sequence)}"
        )
    return GimbalMeta(tuple(names), tuple(ids), lower, upper, speeds, rate, sequence)


# -- the fast path: the same checks as msgspec constraints -------------------------------------

_FLOAT_MAX = float.fromhex("0x1.fffffffffffffp+1023")
_Finite = Annotated[float, msgspec.Meta(ge=-_FLOAT_MAX, le=_FLOAT_MAX)]  # (JSON ints too)
_Vec3 = tuple[_Finite, _Finite, _Finite]
_Tick = Annotated[int, msgspec.Meta(ge=-TICK_LIMIT, lt=TICK_LIMIT)]
_Name = Annotated[str, msgspec.Meta(max_length=MAX_NAME)]


class Cycle(msgspec.Struct, frozen=True):
    """A checked ``/gimbal/cycle`` message: ``t`` s, ``source``, ``goal`` rad, ``goal_ticks``,
    ``present`` and ``error`` rad (None where not read)."""

    t: _Finite
    source: _Name
    goal: _Vec3
    goal_ticks: tuple[_Tick, _Tick, _Tick]
    present: _Vec3 | None
    error: _Vec3 | None


class _Servo(msgspec.Struct):
    id: Annotated[int, msgspec.Meta(ge=0, lt=MAX_SERVOS)]
    temperature_c: _Finite
    voltage_v: _Finite
    hardware_error: Annotated[int, msgspec.Meta(ge=0, lt=256)] = 0
    errors: Annotated[list[_Name], msgspec.Meta(max_length=MAX_LIST)] = []


class _Health(msgspec.Struct):
    t: _Finite
    servos: Annotated[list[_Servo], msgspec.Meta(max_length=MAX_SERVOS)]


_CYCLES = msgspec.json.Decoder(list[Cycle])
_HEALTH = msgspec.json.Decoder(_Health)


def _brackets(data: bytes) -> int:
    return data.count(b"[") + data.count(b"{")


def fast_cycles(run: list[bytes]) -> tuple[list[Any], ...] | None:
    """``/gimbal/cycle`` messages checked all at once (one decode of them joined), as columns
    (t, source, goal, goal_ticks, present, error), or None if any is wrong or unusual (then
    :func:`cycle_row` of each is the authority).

    Unless every message starts with ``{`` and the text has exactly the brackets of the fields
    read (no nested extra key, no bracket in a string), the slow way is taken too: then each
    top-level ``{`` starts a message's object, so each message is one whole object on its own
    (no message split across the joining commas, none holding two objects), and
    :data:`MAX_DEPTH` holds."""
    try:
        firsts = [m[0] for m in run]
    except IndexError:  # (an empty message)
        return None
    if firsts.count(0x7B) != len(run):
        return None
    joined = b"[" + b",".join(run) + b"]"
    try:
        got = _CYCLES.decode(joined)
    except (msgspec.DecodeError, ValueError, RecursionError):  # (bad UTF-8: ValueError)
        return None
    if len(got) != len(run):
        return None
    present = [c.present for c in got]
    error = [c.error for c in got]
    # each message: its object and goal and goal_ticks, and present and error when not null
    needed = 1 + 5 * len(run) - present.count(None) - error.count(None)
    if _brackets(joined) != needed:
        return None
    return (
        [c.t for c in got],
        [c.source for c in got],
        [c.goal for c in got],
        [c.goal_ticks for c in got],
        present,
        error,
    )


def fast_health(data: bytes) -> dict[str, Any] | None:
    """A ``/gimbal/health`` message checked as :func:`health_dict` checks it, or None if it
    is wrong or unusual (then :func:`health_dict` is the authority)."""
    if _brackets(data) > MAX_DEPTH:
        return None
    try:
        read = _HEALTH.decode(data)
    except (msgspec.DecodeError, ValueError, RecursionError):
        return None
    servos = [
        {
            "id": s.id,
            "hardware_error": s.hardware_error,
            "temperature_c": s.temperature_c,
            "voltage_v": s.voltage_v,
            "errors": s.errors,
        }
        for s in read.servos
    ]
    return {"t": read.t, "servos": servos}
