"""Fuzzing config and waypoint files: mutated keys, types, values, bytes and encodings.

Start from the shipped files (config/*.toml), mutate them structurally (delete keys, add
unknown keys, swap types, NaN/inf/huge/negative numbers, wrong array lengths, deep nesting) or
byte-wise (random bytes, invalid UTF-8, BOMs, other encodings, deep nesting), and check that
``load_config`` / ``parse_config`` / ``load_waypoints`` and the CLI only ever fail with a
:class:`~gimbalctl.errors.GimbalError` carrying a message, never another exception.
"""

from __future__ import annotations

import contextlib
import copy
import datetime as dt
import io
import math
import os
import re
import tomllib
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import simulator
from gimbalctl.cli import main
from gimbalctl.errors import ConfigError, GimbalError
from gimbalctl.formats.config import load_config, parse_config
from gimbalctl.formats.waypoints import load_waypoints

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = {name: (ROOT / "config" / name).read_bytes() for name in ("gimbal.toml", "sim.toml")}
WAYPOINTS = {name: (ROOT / "config" / name).read_bytes() for name in ("tour.toml", "zenith.toml")}
SIM = str(ROOT / "config" / "sim.toml")
ZENITH = str(ROOT / "config" / "zenith.toml")
SCALE = float(os.environ.get("GIMBALCTL_FUZZ_SCALE", "1"))


def fuzz_settings(n: int) -> settings:
    """``n`` examples (times GIMBALCTL_FUZZ_SCALE), no deadline (a shared, loaded machine)."""
    return settings(
        max_examples=max(1, int(n * SCALE)),
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )


# ------------------------------------------------------------------------------ TOML writer
def _toml_str(s: str) -> str:
    out = ['"']
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, dt.datetime | dt.date | dt.time):
        return v.isoformat()
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_str(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"not a TOML value: {v!r}")


def to_toml(doc: dict[str, Any]) -> bytes:
    """``doc`` as TOML text: one ``"key" = value`` line per top-level key (inline tables)."""
    return "".join(f"{_toml_str(k)} = {_toml_value(v)}\n" for k, v in doc.items()).encode()


def test_the_writer_round_trips_the_shipped_files():
    """The fuzzers' TOML writer reproduces every shipped file exactly (so mutations are exact)."""
    for raw in (*CONFIGS.values(), *WAYPOINTS.values()):
        doc = tomllib.loads(raw.decode())
        assert tomllib.loads(to_toml(doc).decode()) == doc


# ------------------------------------------------------------------------------ strategies
SPECIAL_NUMBERS = [
    math.nan, math.inf, -math.inf, 1e308, -1e308, 1.7976931348623157e308, 5e-324, -5e-324,
    0.0, -0.0, -1.0, -1, 0, 1, 2**63 - 1, -(2**63), 2**31, 4096, 4095, 65535, 1e20, 1e-20,
    0.1, 19.999999, 20.000001, 1e150, -1e150,
]
PATHLIKE = [
    "../../etc/passwd", "/etc/passwd", "/etc/shadow", "~/.ssh/id_rsa", "file:///etc/passwd",
    "config/gimbal.toml", "/dev/zero", "/proc/self/environ", "\\\\server\\share", "${HOME}",
    "$(touch /tmp/gimbalctl-pwned)", "`id`", "; rm -rf /", "| cat /etc/passwd", "%s%s%n",
    "{__import__('os').system('id')}", "__import__('os')", "\x00", "", " ", "sim\n", "é" * 300,
]
KEYS = st.one_of(
    st.sampled_from(["include", "import", "!include", "__class__", "__proto__", "exec", "path",
                     "max_sped_deg_s", "Port", "port ", "id", "model", "", " ", "é", "a.b",
                     "joint", "bus", "simulator", "waypoint", "smooth", "1"]),
    st.text(max_size=12),
)
SCALARS = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(SPECIAL_NUMBERS),
    st.text(max_size=20),
    st.sampled_from(PATHLIKE),
    st.datetimes(),
    st.dates(),
    st.times(),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(KEYS, inner, max_size=4),
    max_leaves=10,
)


def _nodes(node: Any, path: tuple = ()) -> list[tuple]:
    """Every path into ``node`` (dict keys and list indices), depth first."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append((*path, k))
            out.extend(_nodes(v, (*path, k)))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((*path, i))
            out.extend(_nodes(v, (*path, i)))
    return out


def _get(doc: Any, path: tuple) -> Any:
    for p in path:
        doc = doc[p]
    return doc


def _containers(doc: Any, kind: type) -> list[tuple]:
    return [p for p in [(), *_nodes(doc)] if isinstance(_get(doc, p), kind)]


@st.composite
def mutated_docs(draw, raw: bytes, exclude: tuple[str, ...] = (), values=VALUES,
                 keys=KEYS) -> dict[str, Any]:
    """The parsed ``raw`` file with 1-4 structural mutations (none under ``exclude`` keys)."""
    doc = tomllib.loads(raw.decode())
    for _ in range(draw(st.integers(1, 4))):
        paths = [p for p in _nodes(doc) if p[0] not in exclude]
        op = draw(st.sampled_from(["delete", "unknown", "replace", "special", "resize", "nest",
                                   "string"]))
        if op == "unknown":
            tables = [p for p in _containers(doc, dict) if not p or p[0] not in exclude]
            table = _get(doc, draw(st.sampled_from(tables)))
            table[draw(keys)] = draw(values)
            continue
        if op == "resize":
            arrays = [p for p in _containers(doc, list) if p and p[0] not in exclude]
            if not arrays:
                continue
            array = _get(doc, draw(st.sampled_from(arrays)))
            if array and draw(st.booleans()):
                del array[draw(st.integers(0, len(array) - 1))]
            else:
                array.insert(draw(st.integers(0, len(array))),
                             copy.deepcopy(array[0]) if array and draw(st.booleans())
                             else draw(values))
            continue
        if not paths:
            continue
        path = draw(st.sampled_from(paths))
        parent, key = _get(doc, path[:-1]), path[-1]
        if op == "delete":
            del parent[key]
        elif op == "replace":
            parent[key] = draw(values)
        elif op == "special":
            parent[key] = draw(st.sampled_from(SPECIAL_NUMBERS))
        elif op == "string":
            parent[key] = draw(st.sampled_from(PATHLIKE))
        elif op == "nest":
            value = parent[key]
            for _ in range(draw(st.integers(1, 60))):
                value = [value] if draw(st.booleans()) else {draw(keys): value}
            parent[key] = value
    return doc


TOKENS = [
    b"[", b"]", b"[[", b"]]", b"=", b'"', b"'", b"\n", b"[[joint]]\n", b"[[waypoint]]\n",
    b"[bus]\n", b"nan", b"-inf", b"1e999", b"0x7fffffffffffffffff", b"\xff", b"\xfe", b"\xc0\xaf",
    b"\xed\xa0\x80", b"\xf4\x90\x80\x80", b"\x80", b"\x00", b"'''", b'"""', b"{", b"}", b",",
    b"#", b"\r", b"\\u0000", b"\\", b"true", b"1979-05-27T07:32:00Z", b"_", b".", b"+",
]
BOMS = [b"\xef\xbb\xbf", b"\xff\xfe", b"\xfe\xff", b"\xff\xfe\x00\x00", b"\x00\x00\xfe\xff"]


@st.composite
def mutated_bytes(draw, raw: bytes) -> bytes:
    """``raw`` with 1-3 byte-level mutations: flips, insertions, cuts, BOMs, encodings, nesting."""
    data = bytearray(raw)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["flip", "insert", "token", "delete", "truncate", "bom",
                                   "encode", "nest", "dupline", "newlines", "random"]))
        pos = draw(st.integers(0, len(data)))
        if op == "flip" and data:
            i = min(pos, len(data) - 1)
            data[i] ^= draw(st.integers(1, 255))
        elif op == "insert":
            data[pos:pos] = draw(st.binary(min_size=1, max_size=16))
        elif op == "token":
            data[pos:pos] = draw(st.sampled_from(TOKENS))
        elif op == "delete":
            del data[pos:pos + draw(st.integers(1, 40))]
        elif op == "truncate":
            del data[pos:]
        elif op == "bom":
            data[0:0] = draw(st.sampled_from(BOMS))
        elif op == "encode":
            text = bytes(data).decode("utf-8", errors="replace")
            data = bytearray(text.encode(draw(st.sampled_from(
                ["utf-16", "utf-16-le", "utf-32", "latin-1", "cp1252"])), errors="replace"))
        elif op == "nest":
            depth = draw(st.sampled_from([10, 100, 400, 1000, 3000]) | st.integers(1, 3000))
            open_, close = draw(st.sampled_from([(b"[", b"]"), (b"{a=", b"}")]))
            data += b"\nnested = " + open_ * depth + b"1" + close * depth + b"\n"
        elif op == "dupline":
            lines = bytes(data).split(b"\n")
            i = min(pos, len(lines) - 1)
            lines.insert(i, lines[i])
            data = bytearray(b"\n".join(lines))
        elif op == "newlines":
            data = bytearray(bytes(data).replace(b"\n", draw(st.sampled_from([b"\r\n", b"\r"]))))
        elif op == "random":
            data = bytearray(draw(st.binary(max_size=200)))
    return bytes(data)


# ------------------------------------------------------------------------------ checks
def _write(scratch: Path, name: str, data: bytes) -> Path:
    path = scratch / name
    path.write_bytes(data)
    return path


def _expect_gimbal_error(fn, *args, path: Path | None = None, **kwargs) -> Any:
    """Call ``fn``; it returns or raises a GimbalError with a message (naming ``path``)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return fn(*args, **kwargs)
    except GimbalError as exc:
        message = str(exc)
        assert message.strip(), f"{type(exc).__name__} without a message"
        if path is not None:
            assert str(path) in message, f"the message does not name the file: {message}"
        return exc


def _finite_fields(obj: Any) -> None:
    """Every float in a loaded config is finite (nothing NaN/inf slipped through)."""
    for name in getattr(obj, "__dataclass_fields__", {}):
        value = getattr(obj, name)
        if isinstance(value, float):
            assert math.isfinite(value), f"{name} = {value!r}"
        elif isinstance(value, tuple):
            for item in value:
                if isinstance(item, float):
                    assert math.isfinite(item), f"{name} holds {item!r}"
                else:
                    _finite_fields(item)
        elif name not in ("raw",):
            _finite_fields(value)


def _check_config_outcome(out: Any) -> None:
    if isinstance(out, GimbalError):
        assert isinstance(out, ConfigError), f"{type(out).__name__}: {out}"
        return
    assert len(out.joints) == 3
    _finite_fields(out)


def _magnitudes(node: Any) -> list[float]:
    if isinstance(node, dict):
        return [m for v in node.values() for m in _magnitudes(v)]
    if isinstance(node, list):
        return [m for v in node for m in _magnitudes(v)]
    if isinstance(node, int | float) and not isinstance(node, bool):
        return [abs(float(node))] if math.isfinite(float(node)) else []
    return []


def _check_waypoints_outcome(out: Any, doc: Any = None) -> None:
    if isinstance(out, GimbalError):
        assert isinstance(out, ConfigError), f"{type(out).__name__}: {out}"
        return
    assert out.waypoints
    for i, wp in enumerate(out.waypoints):
        q = np.asarray(wp.orientation.as_xyzw(), dtype=float)
        assert np.isfinite(q).all() and abs(np.linalg.norm(q) - 1) < 1e-9, f"waypoint {i}: {q}"
        assert math.isfinite(wp.hold) and wp.hold >= 0
        for value in (wp.duration, wp.speed):
            assert value is None or (math.isfinite(value) and value > 0)


# ------------------------------------------------------------------------------ config files
@fuzz_settings(300)
@given(name=st.sampled_from(sorted(CONFIGS)), data=st.data())
def test_config_structural_mutations_raise_only_config_errors(scratch, name, data):
    """Deleted/unknown keys, swapped types, special numbers, resized arrays, deep nesting."""
    doc = data.draw(mutated_docs(CONFIGS[name]))
    _check_config_outcome(_expect_gimbal_error(parse_config, doc, env={}))
    path = _write(scratch, "config.toml", to_toml(doc))
    _check_config_outcome(_expect_gimbal_error(load_config, path, env={}, path=path))


PY_VALUES = VALUES | st.none() | st.binary(max_size=4) | st.tuples(SCALARS, SCALARS) | st.sets(
    st.integers(0, 3), max_size=2) | st.complex_numbers(max_magnitude=10) | st.builds(object)
PY_KEYS = KEYS | st.integers(-1, 3) | st.none()


@fuzz_settings(200)
@given(name=st.sampled_from(sorted(CONFIGS)), data=st.data())
def test_parse_config_with_python_values(name, data):
    """The API's ``parse_config(mapping)`` with values TOML cannot hold: None, bytes, tuples,
    sets, complex, bare objects, non-string keys."""
    doc = data.draw(mutated_docs(CONFIGS[name], values=PY_VALUES, keys=PY_KEYS))
    _check_config_outcome(_expect_gimbal_error(parse_config, doc, env={}))


@pytest.mark.parametrize("key", [1, None, 2.5, ("a",)])
def test_parse_config_with_a_key_that_is_not_a_string(key):
    """An unknown non-string top-level key is a ConfigError naming it (was a TypeError while
    building the message; found by the test above)."""
    doc = tomllib.loads(CONFIGS["sim.toml"].decode()) | {key: False}
    with pytest.raises(ConfigError, match="unknown key") as info:
        parse_config(doc, env={})
    assert str(key) in str(info.value)


@fuzz_settings(300)
@given(name=st.sampled_from(sorted(CONFIGS)), data=st.data())
def test_config_byte_mutations_raise_only_config_errors(scratch, name, data):
    """Random bytes, invalid UTF-8, BOMs, UTF-16/32, CR/CRLF, duplicated lines, deep nesting."""
    raw = data.draw(mutated_bytes(CONFIGS[name]))
    path = _write(scratch, "config.toml", raw)
    _check_config_outcome(_expect_gimbal_error(load_config, path, env={}, path=path))


@pytest.mark.parametrize("depth", [5_000, 100_000])
@pytest.mark.parametrize(("opening", "closing"), [(b"[", b"]"), (b"{a=", b"}")])
def test_deeply_nested_values_are_a_config_error(scratch, depth, opening, closing):
    """tomllib recurses per nesting level; a deep file is refused, not a RecursionError."""
    nested = b"\nx = " + opening * depth + b"1" + closing * depth + b"\n"
    path = _write(scratch, "deep.toml", CONFIGS["sim.toml"] + nested)
    with pytest.raises(ConfigError, match="nested too deeply"):
        load_config(path)
    path = _write(scratch, "deep.toml", WAYPOINTS["tour.toml"] + nested)
    with pytest.raises(ConfigError, match="nested too deeply"):
        load_waypoints(path)


@pytest.mark.parametrize(
    "raw",
    [b"", b"\xef\xbb\xbf", b"\x00" * 64, b"\xff\xfe[\x00b\x00u\x00s\x00]\x00", b"[bus]\nport = 1"],
)
def test_degenerate_files(scratch, raw):
    """Empty, BOM only, NUL bytes, UTF-16 text, a mistyped port: ConfigError naming the file."""
    path = _write(scratch, "config.toml", raw)
    with pytest.raises(ConfigError, match=re.escape(f"{path}: ")) as info:
        load_config(path)
    assert str(path) in str(info.value)


# ------------------------------------------------------------------------------ waypoint files
@fuzz_settings(300)
@given(name=st.sampled_from(sorted(WAYPOINTS)), data=st.data())
def test_waypoint_structural_mutations_raise_only_config_errors(scratch, name, data):
    """Same mutations on waypoint files; a file that loads holds unit quaternions only."""
    doc = data.draw(mutated_docs(WAYPOINTS[name]))
    path = _write(scratch, "waypoints.toml", to_toml(doc))
    _check_waypoints_outcome(_expect_gimbal_error(load_waypoints, path, path=path), doc)


@fuzz_settings(300)
@given(name=st.sampled_from(sorted(WAYPOINTS)), data=st.data())
def test_waypoint_byte_mutations_raise_only_config_errors(scratch, name, data):
    """Byte-level mutations of waypoint files."""
    raw = data.draw(mutated_bytes(WAYPOINTS[name]))
    path = _write(scratch, "waypoints.toml", raw)
    try:
        doc = tomllib.loads(raw.decode())
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError):
        doc = None
    _check_waypoints_outcome(_expect_gimbal_error(load_waypoints, path, path=path), doc)


_ORIENTATION_NUMBERS = st.lists(
    st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(SPECIAL_NUMBERS),
    min_size=0, max_size=6,
)


@fuzz_settings(300)
@given(
    key=st.sampled_from(["ypr_deg", "quat", "quat_wxyz", "look_at", "axis"]),
    numbers=_ORIENTATION_NUMBERS,
    angle=st.floats() | st.sampled_from(SPECIAL_NUMBERS),
    extra=st.dictionaries(st.sampled_from(["hold_s", "duration_s", "speed_deg_s"]),
                          st.floats() | st.sampled_from(SPECIAL_NUMBERS)),
)
def test_waypoint_numbers_of_every_kind(scratch, key, numbers, angle, extra):
    """Every orientation key with 0-6 numbers of any magnitude, NaN, inf; hold/duration/speed."""
    if key == "axis":
        wp: dict[str, Any] = {"axis_angle": {"axis": numbers, "angle_deg": angle}}
    else:
        wp = {key: numbers}
    doc = {"waypoint": [wp | extra]}
    path = _write(scratch, "waypoints.toml", to_toml(doc))
    _check_waypoints_outcome(_expect_gimbal_error(load_waypoints, path, path=path), doc)


# Regression (BUG-OVERFLOW, found by these fuzzers, fixed with _validate.safe_norm): the norm
# of a vector with components >= ~1e154 overflowed to inf, so a valid direction became a zero
# or non-unit quaternion, or a wrong rotation.
@pytest.mark.parametrize(
    ("line", "expected_xyzw"),
    [
        ("quat = [1e200, 0.0, 0.0, 0.0]", [1.0, 0.0, 0.0, 0.0]),
        ("axis_angle = { axis = [1e308, 0.0, 0.0], angle_deg = 90.0 }",
         [math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)]),
        ("look_at = [1e308, 0.0, 0.0]", [0.0, 0.0, 0.0, 1.0]),
    ],
)
def test_huge_but_finite_orientation_numbers(scratch, line, expected_xyzw):
    """A direction scaled by 1e200 is the same direction (or an error, never a wrong pose)."""
    path = _write(scratch, "huge.toml", f"[[waypoint]]\n{line}\n".encode())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            tour = load_waypoints(path)
        except ConfigError:
            return
    q = np.asarray(tour.waypoints[0].orientation.as_xyzw())
    assert np.allclose(q, expected_xyzw, atol=1e-9) or np.allclose(-q, expected_xyzw, atol=1e-9)


# ------------------------------------------------------------------------------ the CLI
def _run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
            warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main(argv, clock=simulator.VirtualClock())
    return code, out.getvalue(), err.getvalue()


def _check_cli_error(code: int, err: str, expected: GimbalError | None) -> None:
    assert "Traceback" not in err
    if expected is not None:  # the file itself is invalid
        assert code == 2, err
        assert err == f"error: {expected}\n"
        return
    if code:
        lines = [line for line in err.split("\n") if line.startswith("error: ")]
        assert len(lines) == 1 and err.endswith("\n"), err


def _slow_limits(config: Any) -> bool:
    """Joint or camera speed/acceleration limits below 1 deg/s (s²): every move takes hours,
    and planning up to the 1,000,000-sample cap costs seconds a case: left out for time (the
    refusal of huge plans is tested by test_cli_plan_with_a_huge_time)."""
    one = math.radians(1.0)
    cap = config.control.max_camera_speed
    return (cap is not None and cap < one) or any(
        j.max_speed < one or j.max_accel < one for j in config.joints)


@fuzz_settings(40)
@given(data=st.data(), structural=st.booleans())
def test_cli_with_mutated_config_files(scratch, data, structural):
    """``gimbalctl --config BAD plan``: exit 2 and one ``error:`` line, never a traceback.

    """
    if structural:
        raw = to_toml(data.draw(mutated_docs(CONFIGS["sim.toml"])))
    else:
        raw = data.draw(mutated_bytes(CONFIGS["sim.toml"]))
    path = _write(scratch, "cli-config.toml", raw)
    outcome = _expect_gimbal_error(load_config, path, env={}, path=path)
    if not isinstance(outcome, GimbalError) and _slow_limits(outcome):
        return
    expected = outcome if isinstance(outcome, GimbalError) else None
    code, _, err = _run_cli(["--config", str(path), "plan", ZENITH])
    _check_cli_error(code, err, expected)


def _plannable(doc: Any) -> bool:
    """A loaded tour whose times and speeds stay small enough to plan quickly.

    Long holds and durations or tiny speeds make plans of up to the 1,000,000-sample cap,
    seconds of work a case: left out for time (test_cli_plan_with_a_huge_time covers the cap).
    """
    for wp in doc.get("waypoint", []) if isinstance(doc, dict) else []:
        if not isinstance(wp, dict):
            continue
        for key in ("hold_s", "duration_s"):
            v = wp.get(key)
            if isinstance(v, int | float) and not isinstance(v, bool) and abs(v) > 100:
                return False
        v = wp.get("speed_deg_s")
        if isinstance(v, int | float) and not isinstance(v, bool) and abs(v) < 1:
            return False
    return True


@fuzz_settings(60)
@given(data=st.data(), structural=st.booleans(), command=st.sampled_from(["plan", "run"]))
def test_cli_with_mutated_waypoint_files(scratch, data, structural, command):
    """``gimbalctl plan|run FILE``: a bad file exits 2 with one ``error:`` line naming file and
    key; a good one is planned (and run on the simulator) or refused with one error line."""
    if structural:
        doc = data.draw(mutated_docs(WAYPOINTS["tour.toml"]))
        raw = to_toml(doc)
    else:
        raw = data.draw(mutated_bytes(WAYPOINTS["tour.toml"]))
    try:
        doc = tomllib.loads(raw.decode())
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError):
        doc = {}
    path = _write(scratch, "cli-waypoints.toml", raw)
    outcome = _expect_gimbal_error(load_waypoints, path, path=path)
    if not isinstance(outcome, GimbalError) and not _plannable(doc):
        return
    expected = outcome if isinstance(outcome, GimbalError) else None
    code, _, err = _run_cli(["--config", SIM, command, str(path)])
    _check_cli_error(code, err, expected)


@pytest.mark.parametrize("line", ["quat = [1e308, 0.0, 0.0, 1.0]",
                                  "quat_wxyz = [0.0, 1e200, 1e200, 0.0]"])
def test_cli_plan_with_huge_orientation_numbers(scratch, line):
    """A quaternion scaled by 1e200 is planned (or refused) with at most one error line."""
    path = _write(scratch, "huge-quat.toml", f"[[waypoint]]\n{line}\n".encode())
    try:
        code, _, err = _run_cli(["--config", SIM, "plan", str(path)])
    except Exception as exc:  # the bug: ValueError (NaN to int) escapes main()
        pytest.fail(f"{type(exc).__name__}: {exc}")
    assert code in (0, 2, 3) and (code == 0 or err.count("error: ") == 1)


# Regression (BUG-SIMCONFIG, found by these fuzzers, fixed in simulator/config.py): these
# [simulator] values escaped the simulator's validation as TypeError / ValueError /
# struct.error, so `gimbalctl --config FILE ...` printed a traceback.
@pytest.mark.parametrize(
    "section",
    [
        "[[simulator.faults]]\nkind = 'drop'\nservo_id = [1]\n",
        "[simulator.initial_position]\n1 = nan\n",
        "[simulator.initial_position]\n1 = 1e308\n",
    ],
)
def test_cli_with_a_bad_simulator_section(scratch, section):
    """A bad [simulator] key is a config error (exit 2, one line), not a traceback."""
    raw = CONFIGS["sim.toml"] + b"\n" + section.encode()  # after its [simulator] table
    path = _write(scratch, "sim-section.toml", raw)
    try:
        code, _, err = _run_cli(["--config", str(path), "status"])
    except Exception as exc:  # the bug: escapes main()
        pytest.fail(f"{type(exc).__name__}: {exc}")
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1


# Regression (BUG-HUGEPLAN, found by these fuzzers, fixed by planner.MAX_SAMPLES): a finite
# but huge hold or duration was planned as one sample per control step without a bound
# (MemoryError / OverflowError, or minutes of work) instead of a PlanError.
@pytest.mark.parametrize("line", ["hold_s = 1e308", "hold_s = 1e12", "duration_s = 1e12",
                                  "max_speed_deg_s = 1e-20", "max_accel_deg_s2 = 1e-20",
                                  "max_camera_speed_deg_s = 1e-20"])
def test_cli_plan_with_a_huge_time(scratch, line):
    """A 30,000-year hold, or limits that make a move take that long: refused with one error
    line, quickly (not MemoryError, or gigabytes for limits like 0.001 deg/s)."""
    key = line.partition(" = ")[0]
    if key.startswith("max_"):  # a config limit
        old = {"max_speed_deg_s": "max_speed_deg_s = 180.0",
               "max_accel_deg_s2": "max_accel_deg_s2 = 720.0",
               "max_camera_speed_deg_s": "max_camera_speed_deg_s = 120"}[key]
        config = _write(scratch, "huge-time-config.toml",
                        CONFIGS["sim.toml"].replace(old.encode(), line.encode()))
        argv = ["--config", str(config), "plan", ZENITH]
    else:
        path = _write(scratch, "huge-time.toml",
                      f"[[waypoint]]\nypr_deg = [10, 0, 0]\n{line}\n".encode())
        argv = ["--config", SIM, "plan", str(path)]
    try:
        code, _, err = _run_cli(argv)
    except Exception as exc:  # the bug: MemoryError / OverflowError escape main()
        pytest.fail(f"{type(exc).__name__}: {exc}")
    assert code in (2, 3) and err.startswith("error: ")


_SIM_KEYS = ["wire_timing", "goal_limit", "fast_read_missing", "seed", "initial_position",
             "faults", "servo"]
_FAULT_KEYS = ["kind", "nth", "rate", "servo_id", "count", "keep", "seconds", "packets",
               "celsius"]
_FAULT_KINDS = ["drop", "corrupt", "truncate", "delay", "corrupt_instruction", "absent",
                "silent", "overheat", "overload"]
_SIM_VALUES = VALUES | st.sampled_from(SPECIAL_NUMBERS) | st.sampled_from([1, 2, 3, "1"])
_FAULTS = st.lists(
    st.dictionaries(st.sampled_from(_FAULT_KEYS), _SIM_VALUES, max_size=4).flatmap(
        lambda rule: st.sampled_from(_FAULT_KINDS).map(lambda kind: {"kind": kind, **rule})
        | st.just(rule)),
    max_size=3)
_SERVOS = st.lists(st.fixed_dictionaries(
    {"id": st.integers(-2, 300) | _SIM_VALUES,
     "model": st.sampled_from(["XM430-W350", "XL430-W250", "AX-12A", "nope"]) | _SIM_VALUES},
    optional={"position": _SIM_VALUES}), max_size=2)
SIM_SECTIONS = st.fixed_dictionaries(
    {}, optional={"faults": _FAULTS, "servo": _SERVOS,
                  "initial_position": st.dictionaries(st.sampled_from(["1", "2", "3", "x", "9"]),
                                                      _SIM_VALUES, max_size=3),
                  **{k: _SIM_VALUES for k in ("wire_timing", "goal_limit", "fast_read_missing",
                                               "seed")}})


# Regression (BUG-SIMCONFIG): see test_cli_with_a_bad_simulator_section; the @example rows
# are the minimal reproductions of the bugs that were fixed.
@fuzz_settings(200)
@given(section=SIM_SECTIONS)
@example(section={"faults": [{"kind": "drop", "servo_id": [1]}]})
@example(section={"initial_position": {"1": math.nan}})
@example(section={"initial_position": {"1": 1e308}})
def test_simulator_section_mutations_raise_only_simulator_config_errors(section):
    """``SimulatedBus.from_mapping`` on a config with a random [simulator] section (faults,
    extra servos, initial positions, options): SimulatorConfigError or a working bus."""
    doc = tomllib.loads(CONFIGS["sim.toml"].decode())
    doc["simulator"] = section
    try:
        bus = simulator.SimulatedBus.from_mapping(doc, source="sim.toml")
    except simulator.SimulatorConfigError as exc:
        assert "sim.toml" in str(exc)
        return
    assert bus.servo(1).present_position == bus.servo(1).present_position  # not NaN
