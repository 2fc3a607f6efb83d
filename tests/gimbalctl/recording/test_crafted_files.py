"""Well-formed but wrong recordings (written with the ``mcap`` library's own writer): each is
one error line naming the file, the topic and message or metadata record, and the field, exit 2,
never a traceback; the six files of issue 24 first, then oversized chunks, then a structured fuzz
of 1,000 files, each with one part of a good recording replaced by a value its schema forbids."""

import importlib.util
import io
import json
import random
from pathlib import Path

import pytest
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import Chunk, DataEnd, Footer, Header, Metadata

import gimbalctl
from gimbalctl.cli import main
from gimbalctl.recording import Summariser, scan_recording, topics
from gimbalctl.recording.mcapstream import MAX_CHUNK_BYTES

_spec = importlib.util.spec_from_file_location("crafted", Path(__file__).with_name("crafted.py"))
crafted = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(crafted)


def report(capsys, path):
    code = main(["report", str(path)])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_error_line(capsys, path, *fragments):
    code, out, err = report(capsys, path)
    assert code == 2 and out == "", (code, out, err)
    assert err.startswith(f"error: {path}: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, (fragment, err)
    return err


def with_cycle(**changes):
    messages = crafted.base_messages()
    body = dict(messages[5][1], **changes)
    messages[5] = (topics.CYCLE_TOPIC, body)
    return messages


def test_the_base_file_is_a_good_recording(tmp_path, capsys):
    path = crafted.write(tmp_path / "good.mcap", crafted.base_messages())
    code, out, err = report(capsys, path)
    assert code == 0 and "20 cycles" in out and err == ""
    rec = gimbalctl.read_recording(path)
    assert rec.complete and len(rec.t) == 20 and rec.rate_hz == 100.0


# -- the six files of issue 24 ----------------------------------------------------------------


def test_rate_hz_zero(tmp_path, capsys):
    path = crafted.write(tmp_path / "rate0.mcap", crafted.base_messages(),
                         dict(crafted.GOOD_META, rate_hz="0"))
    assert_one_error_line(capsys, path, "metadata 'gimbal' field rate_hz", '"0"')


def test_nested_100k_deep(tmp_path, capsys):
    deep = b'{"t": 1.0, "kind": "x", "text": "", "data": {"a": ' + b"[" * 100_000 + b"]" * 100_000
    messages = [*crafted.base_messages(), (topics.EVENTS_TOPIC, deep + b"}}")]
    path = crafted.write(tmp_path / "deep.mcap", messages)
    assert_one_error_line(capsys, path, "/gimbal/events message 4", "nested deeper than 32")


def test_metadata_for_two_joints(tmp_path, capsys):
    meta = dict(crafted.GOOD_META, names='["yaw", "pitch"]', servo_ids="[1, 2]")
    path = crafted.write(tmp_path / "two.mcap", crafted.base_messages(), meta)
    assert_one_error_line(capsys, path, "field names: expected 3 joint names")


def test_goal_ticks_of_ten_to_the_thirty(tmp_path, capsys):
    path = crafted.write(tmp_path / "huge.mcap", with_cycle(goal_ticks=[10**30, 2048, 2048]))
    assert_one_error_line(capsys, path, "/gimbal/cycle message 4", "goal_ticks[0]", "±2**31")


def test_events_that_are_lists(tmp_path, capsys):
    messages = crafted.base_messages()
    messages[1] = (topics.EVENTS_TOPIC, [1.0, "move_start", "x", {}])
    path = crafted.write(tmp_path / "list.mcap", messages)
    assert_one_error_line(capsys, path, "/gimbal/events message 2", "expected a JSON object")


def test_health_with_a_string_for_servos(tmp_path, capsys):
    messages = [(t, dict(b, servos="1,2,3") if t == topics.HEALTH_TOPIC else b)
                for t, b in crafted.base_messages()]
    path = crafted.write(tmp_path / "servos.mcap", messages)
    assert_one_error_line(capsys, path, "/gimbal/health message 1", "field servos: expected a list")


def test_a_message_longer_than_the_limit_is_refused_before_it_is_decoded(tmp_path, capsys):
    from gimbalctl.recording.fields import MAX_MESSAGE_BYTES

    text = b'"' + b"x" * MAX_MESSAGE_BYTES + b'"'
    body = b'{"t": 1.0, "kind": "note", "text": "", "data": {"x": ' + text + b"}}"
    path = crafted.write(tmp_path / "long.mcap", [*crafted.base_messages(), (topics.EVENTS_TOPIC,
                                                                           body)])
    assert_one_error_line(capsys, path, "/gimbal/events message 4", f"{len(body)} bytes")


def test_the_json_report_of_a_bad_file_is_the_common_failure_document(tmp_path, capsys):
    path = crafted.write(tmp_path / "rate0.mcap", crafted.base_messages(),
                         dict(crafted.GOOD_META, rate_hz="0"))
    assert main(["--json", "report", str(path)]) == 2
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert doc["ok"] is False and doc["command"] == "report" and doc["schema_version"] == 1
    assert "rate_hz" in doc["error"] and err.count("\n") == 1


# -- chunks that inflate past the limit --------------------------------------------------------


def bomb(path, inflated, stated):
    """An MCAP file whose one zstd chunk inflates to ``inflated`` zero bytes and states
    ``stated`` bytes, records written with the library's own record classes."""
    out = io.BytesIO()
    with zstandard.ZstdCompressor().stream_writer(out, closefd=False) as z:
        block = bytes(1 << 20)
        for _ in range(inflated >> 20):
            z.write(block)
    b = RecordBuilder()
    Header(profile="", library="crafted").write(b)
    Metadata(name=topics.META_GIMBAL, metadata=crafted.GOOD_META).write(b)
    Chunk(compression="zstd", data=out.getvalue(), message_start_time=0, message_end_time=0,
          uncompressed_crc=0, uncompressed_size=stated).write(b)
    DataEnd(data_section_crc=0).write(b)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(b)
    path.write_bytes(b"\x89MCAP0\r\n" + b.end() + b"\x89MCAP0\r\n")
    return path


def test_a_chunk_stating_more_than_the_limit_is_refused_before_it_is_inflated(tmp_path, capsys):
    size = MAX_CHUNK_BYTES + (1 << 20)
    path = bomb(tmp_path / "bomb.mcap", size, size)
    assert path.stat().st_size < 10_000
    assert_one_error_line(capsys, path, f"a chunk states {size} bytes decompressed",
                          f"the limit of {MAX_CHUNK_BYTES}")


def test_a_chunk_inflating_past_what_it_states_is_stopped_there(tmp_path, capsys):
    path = bomb(tmp_path / "liar.mcap", MAX_CHUNK_BYTES + (1 << 20), 1000)
    assert_one_error_line(capsys, path, "a chunk inflates past the 1000 bytes it states")


# -- a structured fuzz: one part of a good file replaced by what its schema forbids ------------

NOT_NUMBERS = ["1.0", None, True, [], {}, [1.0], float("inf"), float("nan"), -float("inf")]
NOT_VEC3 = [None, "1,2,3", 3.0, [], [0.0, 0.0], [0.0] * 4, [0.0, "x", 0.0], [0.0, None, 0.0],
            [0.0, float("nan"), 0.0], [0.0, float("inf"), 0.0], [True, 0.0, 0.0], {"x": 0}]
NOT_NULLABLE_VEC3 = [v for v in NOT_VEC3 if v is not None]
NOT_TICKS = [None, "2048", [2048, 2048], [2048, 2048, 2048, 0], [2048.0, 2048, 2048],
             [2048, "2048", 2048], [2048, 2048, 2**31], [-(2**31) - 1, 0, 0], [10**30, 0, 0],
             [True, 0, 0], [2048, None, 2048]]
NOT_NAMES = [None, 1, [], ["x"] * 65, "x" * 65, {"a": 1}]
NOT_OBJECTS = [[1, 2], "text", 3.5, None, True]
NOT_IDS = [None, "1", -1, 253, 10**30, 1.0, True]

CYCLE_FIELDS = {
    "t": NOT_NUMBERS, "source": [*NOT_NAMES[:3], "x" * 65], "goal": NOT_VEC3,
    "goal_ticks": NOT_TICKS, "present": NOT_NULLABLE_VEC3, "error": NOT_NULLABLE_VEC3,
}
EVENT_FIELDS = {"t": NOT_NUMBERS, "kind": [None, 3, [], "k" * 65], "text": [None, 3, {},
                "x" * 4097], "data": NOT_OBJECTS}
META_FIELDS = {
    "names": ["", "yaw", "[]", '["yaw", "pitch"]', '["yaw", "yaw", "roll"]', '["a", 1, "b"]',
              '["a", "", "b"]', '{"a": 1}', "[" * 40 + "]" * 40, "not json"],
    "servo_ids": ["[1, 2]", '["1", 2, 3]', "[1, 2, 253]", "[-1, 2, 3]", "[1.0, 2, 3]", "null"],
    "min_deg": ['[0, 0, "x"]', "[0, 0]", "[NaN, 0, 0]", "[200, 0, 0]", "null"],
    "max_deg": ['[0, 0, "x"]', "[0, 0, 0, 0]", "[0, NaN, 0]", "[-200, 100, 150]", "{}"],
    "max_speed_deg_s": ["[0, 180, 180]", "[-1, 180, 180]", "[Infinity, 180, 180]",
                        '[180, 180, "fast"]', "[180, 180]", "[NaN, 1, 1]"],
    "rate_hz": ["0", "-100", "abc", "nan", "inf", "1e9", "", "100 Hz", "-0"],
    "sequence": ["", "ZZX", "ZYx", "abc", "ZYXZ", "XY", "zyz1", "Z Y"],
}


def mutation(rng):
    """(messages, meta, fragment the error line must contain) of one random wrong file."""
    messages, meta = crafted.base_messages(), dict(crafted.GOOD_META)
    where = rng.choice(["cycle", "event", "health", "meta", "message"])
    if where == "meta":
        key = rng.choice(sorted(META_FIELDS))
        if rng.random() < 0.1:
            del meta[key]
        else:
            meta[key] = rng.choice(META_FIELDS[key])
        return messages, meta, ("metadata 'gimbal' field ", key)
    if where == "message":  # a whole message that is not an object, or not JSON
        k = rng.randrange(len(messages))
        topic = messages[k][0]
        if rng.random() < 0.5:
            messages[k] = (topic, rng.choice(NOT_OBJECTS))
            return messages, meta, f"{topic} message"
        messages[k] = (topic, rng.choice([b"{", b"\xff\xfe", b"", b'{"t": 1,}', b"nul"]))
        return messages, meta, "not JSON"
    if where == "health":
        k = rng.choice([i for i, (t, _) in enumerate(messages) if t == topics.HEALTH_TOPIC])
        body = json.loads(json.dumps(messages[k][1]))
        choice = rng.choice(["t", "servos", "servo", "id", "temperature_c", "voltage_v",
                             "hardware_error", "errors", "error name"])
        servo = body["servos"][rng.randrange(3)]
        index = body["servos"].index(servo)
        if choice == "t":
            body["t"], field = rng.choice(NOT_NUMBERS), "field t"
        elif choice == "servos":
            body["servos"] = rng.choice(["1,2,3", None, 3, {}, [{}] * 254])
            field = "field servos"
        elif choice == "servo":
            body["servos"][index], field = rng.choice(NOT_OBJECTS), f"servos[{index}]"
        elif choice == "id":
            servo["id"], field = rng.choice(NOT_IDS), f"servos[{index}].id"
        elif choice == "hardware_error":
            servo[choice] = rng.choice([-1, 256, 1.0, "0", None, True])
            field = f"servos[{index}].hardware_error"
        elif choice in ("temperature_c", "voltage_v"):
            servo[choice], field = rng.choice(NOT_NUMBERS), f"servos[{index}].{choice}"
        elif choice == "errors":
            servo["errors"], field = rng.choice(["Overheating", None, 3, {}]), "errors"
        else:
            servo["errors"], field = [rng.choice([3, None, [], "x" * 65])], "errors[0]"
        messages[k] = (topics.HEALTH_TOPIC, body)
        return messages, meta, field
    topic, fields = ((topics.CYCLE_TOPIC, CYCLE_FIELDS) if where == "cycle"
                     else (topics.EVENTS_TOPIC, EVENT_FIELDS))
    k = rng.choice([i for i, (t, _) in enumerate(messages) if t == topic])
    body = dict(messages[k][1])
    key = rng.choice(sorted(fields))
    if rng.random() < 0.1:
        del body[key]
    else:
        body[key] = rng.choice(fields[key])
    if where == "event" and body.get("kind") == "plan" and rng.random() < 0.5:
        body = dict(crafted.plan_event(0), data={"waypoint_t": rng.choice(
            ["0.5", [0.5, "1"], [None], {"a": 1}, [float("inf")]])})
        key = "data.waypoint_t"
    messages[k] = (topic, body)
    return messages, meta, f"field {key}"


def first_error(path):
    """The InputError line of reading ``path`` as ``report`` does (in-process), or None."""
    try:
        scan_recording(path, Summariser())
    except gimbalctl.InputError as exc:
        return str(exc)
    return None


def test_a_structured_fuzz_of_1000_wrong_files_gives_one_line_naming_each(tmp_path, capsys):
    rng = random.Random(20261223)
    path = tmp_path / "fuzz.mcap"
    for case in range(1000):
        messages, meta, fragment = mutation(rng)
        crafted.write(path, messages, meta)
        line = first_error(path)
        assert line is not None, (case, fragment)
        assert line.startswith(f"{path}: ") and "\n" not in line, (case, line)
        for part in (fragment,) if isinstance(fragment, str) else fragment:
            assert part in line, (case, part, line)
        if case % 100 == 0:  # the command line too: exit 2, the same line, no traceback
            assert assert_one_error_line(capsys, path) == f"error: {line}\n"


@pytest.mark.parametrize("compression", ["none", "lz4"])
def test_other_chunk_compressions_read_the_same(tmp_path, compression):
    from mcap.writer import CompressionType

    kind = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4}[compression]
    path = crafted.write(tmp_path / "c.mcap", crafted.base_messages(), compression=kind)
    rec = gimbalctl.read_recording(path)
    assert rec.complete and len(rec.t) == 20
    assert rec.goal_ticks[:, 0].tolist() == [2048 + k for k in range(20)]
