"""The reader's fast path (``msgspec`` structs checking many cycle messages at once, or one
health read) against the one-by-one checks it stands in for (``cycle_row``, ``health_dict`` of
``decode_json``): whatever the fast path accepts, the one-by-one path accepts with the same
values; what it refuses goes the slow way, which names the field. Random messages (good, wrong
in one field, with extra keys, nested, cut or glued together) and the tricks that would fool a
decoder of the messages joined into one JSON array."""

import importlib.util
import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gimbalctl.cli import main
from gimbalctl.recording import fields, topics

_spec = importlib.util.spec_from_file_location("crafted", Path(__file__).with_name("crafted.py"))
crafted = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(crafted)


def slow_cycles(run):
    """The one-by-one path: the columns, or None if any message is refused."""
    rows = []
    for data in run:
        try:
            rows.append(fields.cycle_row(fields.decode_json(data)))
        except fields.FieldError:
            return None
    return tuple(list(c) for c in zip(*rows, strict=True))


def same(a, b):
    """Equal as the reader uses them: sequences alike whether tuples or lists, numbers by
    value (a JSON int read as a float), no bool for a number."""
    if isinstance(a, list | tuple) or isinstance(b, list | tuple):
        return (isinstance(a, list | tuple) and isinstance(b, list | tuple) and len(a) == len(b)
                and all(same(x, y) for x, y in zip(a, b, strict=True)))
    if type(a) in (int, float) or type(b) in (int, float):
        return type(a) in (int, float) and type(b) in (int, float) and float(a) == float(b)
    return type(a) is type(b) and a == b


def check(run):
    fast = fields.fast_cycles(run)
    slow = slow_cycles(run)
    if fast is not None:
        assert slow is not None, run
        for f, s in zip(fast, slow, strict=True):
            assert len(f) == len(s) == len(run)
            for x, y in zip(f, s, strict=True):
                assert same(x, y), (run, x, y)
    return fast, slow


numbers = (
    st.floats(allow_nan=False, allow_infinity=False)
    | st.integers(-(2**40), 2**40)
    | st.sampled_from([10**400, -(10**400), True, None, "1.0", 1e308, -0.0])
)
ticks = st.integers(-(2**31) - 2, 2**31 + 1) | st.sampled_from([2048.0, True, None, 10**30])
vec3 = st.lists(numbers, min_size=2, max_size=4) | st.sampled_from([None, [], "x", {}])
names = st.text(max_size=70) | st.sampled_from([None, 3, [], "live", "move", "a[b", "{"])


def nest(depth):
    value = []
    for _ in range(depth - 1):
        value = [value]
    return value


extra = st.dictionaries(
    st.sampled_from(["x", "t", "goal", "note"]),
    st.integers() | st.text(max_size=4) | st.integers(1, 45).map(nest),
    max_size=2,
)


@st.composite
def cycle_message(draw):
    body = crafted.cycle(draw(st.integers(0, 50)))
    body = {k: v for k, v in body.items()}
    for key, strategy in (
        ("t", numbers),
        ("source", names),
        ("goal", vec3),
        ("goal_ticks", st.lists(ticks, min_size=2, max_size=4)),
        ("present", vec3),
        ("error", vec3),
    ):
        roll = draw(st.integers(0, 9))
        if roll == 0:
            body.pop(key)
        elif roll == 1:
            body[key] = draw(strategy)
    if draw(st.integers(0, 4)) == 0:
        body.update(draw(extra))
    text = json.dumps(body, allow_nan=True)
    roll = draw(st.integers(0, 19))
    if roll == 0:
        text = " " + text
    elif roll == 1:
        text = text[: draw(st.integers(0, len(text)))]
    elif roll == 2:
        text = text + "," + text
    return text.encode()


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(cycle_message(), min_size=1, max_size=6))
def test_what_the_fast_path_accepts_the_one_by_one_path_accepts_the_same(run):
    check(run)


def test_a_good_run_takes_the_fast_path():
    run = [json.dumps(crafted.cycle(k)).encode() for k in range(50)]
    fast, slow = check(run)
    assert fast is not None and slow is not None
    assert fast[0] == [10.0 + 0.01 * k for k in range(50)]
    assert [list(g) for g in fast[3]] == [[2048 + k, 2048, 2048] for k in range(50)]


GOOD = [json.dumps(crafted.cycle(k)).encode() for k in range(4)]
A, B = GOOD[0], GOOD[1]


@pytest.mark.parametrize(
    "run",
    [
        # one object split across the joining comma, and two objects in one message: joined,
        # they make as many objects as messages, none of which stands alone
        [A[:-1].rsplit(b', "error"', 1)[0], b'"error": null}', A + b", " + B],
        [A + b"," + B, A[: A.index(b', "goal"')], A[A.index(b'"goal"') :]],
        # a string running across the comma (no bracket in it)
        [A[:-1] + b', "x": "a', b'b"}', A + b"," + B],
        # a bracket in a string, a nested extra key deeper than the limit
        [A[:-1] + b', "x": "[{"}'],
        [A[:-1] + b', "x": ' + b"[" * 40 + b"]" * 40 + b"}"],
        [A[:-1] + b', "x": ' + b"[" * 5000 + b"]" * 5000 + b"}"],
        [b"", A],
        [b" " + A],
        [A.replace(b'"source": "move"', b'"source": "\\ud800"')],
        [A.replace(b'"t": 10.0', b'"t": NaN')],
        [A.replace(b'"t": 10.0', b'"t": 1' + b"0" * 400)],
        [A.replace(b'"t": 10.0', b'"t": 1e999')],
        [A.replace(b'"t": 10.0', b'"t": "x", "t": 1.5')],
        [A.replace(b'"t": 10.0', b'"t": 1.5, "t": "x"')],
        [A.replace(b'"present": ', b'"present": null, "present": ')],
        [A.replace(b'"goal_ticks": [2048', b'"goal_ticks": [2048.0')],
        [A.replace(b"\xff", b"").replace(b'"move"', b'"\xff"')],
    ],
)
def test_tricks_on_the_joined_messages_go_the_slow_way_or_agree(run):
    fast, slow = check(run)
    if slow is None:
        assert fast is None


def test_the_writers_own_messages_never_take_the_slow_way(tmp_path, monkeypatch):
    """Recordings gimbalctl's writer makes (a first cycle without error, unread cycles with
    nulls, 'move' and 'live', health reads) are checked by the fast path; a slow one-by-one
    pass would still be right, only slower."""
    import numpy as np

    import gimbalctl
    from gimbalctl.dynamixel.health import ServoHealth
    from gimbalctl.recording import GimbalInfo
    from gimbalctl.recording.writer import McapSink
    from gimbalctl.telemetry import CycleSample

    root = Path(__file__).resolve().parents[3]
    with gimbalctl.open(root / "config" / "sim.toml", connect=False) as g:
        info = GimbalInfo(g.geometry, g.config.servo_ids, 100.0, "test")
    sink = McapSink(tmp_path / "w.mcap", info)
    health = {i: ServoHealth(i, 0, (), 35.0, 12.0) for i in (1, 2, 3)}
    for k in range(300):
        goal = np.array([0.001 * k, -0.002 * k, 0.0])
        present = None if k % 7 == 3 else goal + 1e-4
        ticks = np.rint(2048 + goal * 651.9).astype(int)
        sink.write_cycles([CycleSample(0.01 * k, goal, ticks, present, "move" if k < 150
                                       else "live")])
        if k % 20 == 0:
            sink.write_health(0.01 * k, health)
        if k % 50 == 49:
            sink.flush()
    sink.close({"cycles": 300, "healths": 15, "events": 0, "dropped": 0})

    def refuse(*_):
        raise AssertionError("the slow path was taken")

    monkeypatch.setattr(fields, "cycle_row", refuse)
    monkeypatch.setattr(fields, "health_dict", refuse)
    rec = gimbalctl.read_recording(tmp_path / "w.mcap")
    assert len(rec.t) == 300 and rec.source.count("live") == 150 and len(rec.health) == 15
    assert np.isnan(rec.present[3]).all() and not np.isnan(rec.present[4]).any()
    assert rec.goal_ticks[299].tolist() == np.rint(2048 + np.array([0.299, -0.598, 0]) *
                                                   651.9).astype(int).tolist()


def health_body(**servo):
    body = crafted.health(4)
    body["servos"][1].update(servo)
    return body


@pytest.mark.parametrize(
    "body",
    [
        crafted.health(4),
        {"t": 1.0, "servos": []},
        health_body(errors=["overload"]),
        health_body(id=253), health_body(id=-1), health_body(id=True), health_body(id=1.0),
        health_body(hardware_error=256), health_body(hardware_error=None),
        health_body(temperature_c=10**400), health_body(voltage_v="12"),
        health_body(errors=None), health_body(errors=["x" * 65]), health_body(errors=[1]),
        {"t": 1.0}, {"t": 1.0, "servos": "1,2,3"}, {"t": None, "servos": []},
        {"t": 1.0, "servos": [{"id": 1}] * 254},
        [1, 2], "text",
    ],
)
def test_health_fast_path_agrees(body):
    data = json.dumps(body).encode()
    fast = fields.fast_health(data)
    try:
        slow = fields.health_dict(fields.decode_json(data))
    except fields.FieldError:
        slow = None
    if fast is not None:
        assert fast == slow
    elif body == crafted.health(4):
        pytest.fail("a good health read took the slow path")


def test_health_with_missing_defaults_agrees():
    body = {"t": 1.0, "servos": [{"id": 3, "temperature_c": 30, "voltage_v": 12}]}
    data = json.dumps(body).encode()
    assert fields.fast_health(data) == fields.health_dict(fields.decode_json(data))
    assert fields.fast_health(data)["servos"][0] == {
        "id": 3, "hardware_error": 0, "temperature_c": 30.0, "voltage_v": 12.0, "errors": []}


@pytest.mark.parametrize(
    ("topic", "old", "new", "field"),
    [
        (topics.CYCLE_TOPIC, b'"t": 10.05', b'"t": 1' + b"0" * 400, "field t:"),
        (topics.CYCLE_TOPIC, b'"goal": [0.0', b'"goal": [1' + b"0" * 400, "goal[0]"),
        (topics.HEALTH_TOPIC, b'"voltage_v": 12.0', b'"voltage_v": 1' + b"0" * 400,
         "servos[0].voltage_v"),
    ],
)
def test_an_integer_too_large_for_a_float_is_one_line_naming_it(tmp_path, capsys, topic, old,
                                                                 new, field):
    """10**400 is a JSON number Python reads as an int; it was an OverflowError traceback."""
    messages = crafted.base_messages()
    k = next(i for i, (t, body) in enumerate(messages)
             if t == topic and old in json.dumps(body).encode())
    messages[k] = (topic, json.dumps(messages[k][1]).encode().replace(old, new, 1))
    path = crafted.write(tmp_path / "big.mcap", messages, raw=False)
    assert main(["report", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and field in err and "Traceback" not in err, err


def test_a_limit_too_large_for_a_float_is_one_line_naming_it(tmp_path, capsys):
    meta = dict(crafted.GOOD_META, max_deg="[1" + "0" * 400 + ", 100, 150]")
    path = crafted.write(tmp_path / "big.mcap", crafted.base_messages(), meta)
    assert main(["report", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "field max_deg[0]" in err, err
