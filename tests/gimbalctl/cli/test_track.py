"""``gimbalctl track``: JSON lines on stdin followed live.

In-process runs use the built-in simulator on a virtual clock (the live loop's thread runs
on it, so nothing waits on the wall). End-to-end runs put the simulator in its own process on a
pty with ``--events`` (its own record of watchdog and motion events) and read what the servos
hold with the stock dynamixel-sdk; every wait is a condition with a deadline.
"""

import io
import json
import math
import re
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import gimbalctl
import simulator
from gimbalctl.cli import main
from gimbalctl.cli.track import parse_line
from gimbalctl.errors import InputError

ROOT = Path(__file__).resolve().parents[3]
SIM = ROOT / "config" / "sim.toml"
WATCHDOG_S = tomllib.loads(SIM.read_text())["control"]["watchdog_ms"] / 1000
PRESENT_POSITION, MOVING = 132, 122  # XM430-W350 control table (e-Manual)
EVENT = re.compile(r"(?:watchdog )?(armed|tripped|moving|stopped) id=(\d+) t=([\d.]+)")


def track(monkeypatch, capsys, lines, *flags):
    """Run ``gimbalctl --json track`` in-process on ``lines``; (exit code, JSON doc or None,
    stderr)."""
    monkeypatch.setattr(sys, "stdin", io.StringIO("".join(f"{line}\n" for line in lines)))
    code = main(["--json", "track", *flags], clock=simulator.VirtualClock())
    out, err = capsys.readouterr()
    doc = json.loads(out) if code == 0 else None
    return code, doc, err


def joints(doc):
    return [doc["status"]["joints_deg"][n] for n in ("yaw", "pitch", "roll")]


TICK = 360 / 4096


def test_each_kind_of_line_is_followed_and_the_last_target_is_held(monkeypatch, capsys):
    code, doc, _ = track(monkeypatch, capsys, ['{"ypr_deg": [30, -10, 5]}'])
    assert code == 0 and joints(doc) == pytest.approx([30, -10, 5], abs=TICK)
    half = math.sqrt(0.5)
    code, doc, _ = track(monkeypatch, capsys, [f'{{"quat": [0, 0, {half}, {half}]}}'])
    assert joints(doc) == pytest.approx([90, 0, 0], abs=TICK)
    code, doc, _ = track(monkeypatch, capsys, ['{"look_at": [1, 1, 0]}'])
    assert joints(doc) == pytest.approx([45, 0, 0], abs=TICK)
    lines = ['{"ypr_deg": [80, 0, 0]}', '{"ypr_deg": [-20, 10, 0]}', '{"ypr_deg": [10, 20, 30]}']
    code, doc, _ = track(monkeypatch, capsys, lines)
    assert code == 0 and doc["targets"] == 3
    assert joints(doc) == pytest.approx([10, 20, 30], abs=TICK)


def test_a_rate_line_turns_the_right_way_and_the_end_of_input_brakes_it(monkeypatch, capsys):
    code, doc, _ = track(monkeypatch, capsys, ['{"rate_deg_s": [0, 0, 60], "frame": "base"}'])
    assert code == 0 and doc["rates"] == 1
    yaw, pitch, roll = joints(doc)
    assert yaw > 0.5 and pitch == pytest.approx(0, abs=TICK) and roll == pytest.approx(0, abs=TICK)


def test_a_bad_line_is_named_skipped_and_the_last_valid_target_held(monkeypatch, capsys):
    lines = [
        '{"ypr_deg": [40, 0, 0]}',
        "not json",
        '{"ypr_deg": [0, 120, 0]}',  # pitch beyond its range
        '{"quat": [0, 0, 0, 1], "ypr_deg": [1, 2, 3]}',
        "",
        '{"rate_deg_s": [1, 2]}',
    ]
    code, doc, err = track(monkeypatch, capsys, lines)
    assert code == 0
    assert [r["line"] for r in doc["rejected"]] == [2, 3, 4, 6]
    assert "line 2: not JSON" in err and "holding the last valid target" in err
    assert "line 3" in err and "pitch" in err
    assert joints(doc) == pytest.approx([40, 0, 0], abs=TICK)


def test_strict_exits_2_at_the_first_bad_line_naming_it(monkeypatch, capsys):
    code, _, err = track(monkeypatch, capsys, ['{"ypr_deg": [10, 0, 0]}', "[1, 2]"], "--strict")
    assert code == 2 and "line 2" in err


def test_the_line_parser_names_the_line_and_what_was_wrong():
    assert parse_line('{"rate_deg_s": [1, 2, 3], "frame": "base"}', 1).frame == "base"
    cases = [
        ('{"ypr_deg": [1, 2]}', "3 finite numbers"),
        ('{"ypr_deg": [1, 2, NaN]}', "3 finite numbers"),
        ('{"ypr_deg": [1, true, 3]}', "3 finite numbers"),
        ('{"quat": [0, 0, 0, 1], "frame": "base"}', "with rate_deg_s only"),
        ('{"rate_deg_s": [1, 2, 3], "frame": "world"}', "frame must be"),
        ("{}", "exactly one of"),
        ('{"speed": 3}', "exactly one of"),
        ("3", "JSON object"),
    ]
    for text, message in cases:
        with pytest.raises(InputError, match=rf"line 7: .*{message}"):
            parse_line(text, 7)


# -- end to end: a simulator process on a pty --------------------------------------------------


@pytest.fixture
def event_sim(line_reader, stop_process):
    """A ``python -m simulator --pty --events`` process: (device path, its event lines)."""
    server = subprocess.Popen(
        [sys.executable, "-m", "simulator", "--config", str(SIM), "--pty", "--events"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        events = line_reader(server.stdout, server)
        yield events.next(20.0), events
    finally:
        stop_process(server)


def wait_events(lines, kind, count, timeout):
    """The times of the first ``count`` events of ``kind`` among the next ``lines``, by ID."""
    found, deadline = {}, time.monotonic() + timeout
    while len(found) < count:
        match = EVENT.match(lines.next(max(0.01, deadline - time.monotonic())))
        if match and match[1] == kind:
            found[int(match[2])] = float(match[3])
    return found


def tracker(config, device):
    return subprocess.Popen(
        [sys.executable, "-m", "gimbalctl", "--config", config, "--port", device, "track"],
        cwd=ROOT,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )


def ticks_of(deg):
    return round(2048 + math.radians(deg) * 4096 / (2 * math.pi))


@pytest.mark.e2e
def test_track_over_a_pty_simulator_follows_the_piped_targets(event_sim, host_config, stock_read):
    device, _ = event_sim
    run = tracker(host_config, device)
    out, err = run.communicate(b'{"ypr_deg": [-60, 0, 0]}\n{"ypr_deg": [25, -15, 10]}\n', 60)
    assert run.returncode == 0, err.decode()
    assert b"2 targets" in out
    assert stock_read(device, PRESENT_POSITION) == [ticks_of(a) for a in (25, -15, 10)]


@pytest.mark.parametrize(
    ("sig", "code", "word"),
    [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")],
)
@pytest.mark.e2e
def test_ctrl_c_and_sigterm_brake_release_the_port_and_exit_like_move(
    event_sim, host_config, first_line, sig, code, word, stock_read
):
    device, events = event_sim
    run = tracker(host_config, device)
    try:
        assert "following" in first_line(run.stderr, 30.0)
        run.stdin.write(b'{"ypr_deg": [160, 0, 0]}\n')
        run.stdin.flush()
        wait_events(events, "moving", 1, timeout=10.0)
        run.send_signal(sig)
        assert run.wait(15) == code
    finally:
        if run.poll() is None:
            run.kill()
            run.wait(5)
    err = run.stderr.read().decode()
    wait_events(events, "stopped", 1, timeout=5.0)
    held = stock_read(device, PRESENT_POSITION)  # the port is free again
    assert 2048 < held[0] < ticks_of(160)  # braked on its way, not at the target
    assert not any(stock_read(device, MOVING))
    # the message says where: the servo's own position (stock SDK), by the tick formula
    stopped = re.search(rf"{word}: the move was braked and stopped at yaw (-?[\d.]+)°", err)
    assert stopped, err
    assert float(stopped[1]) == pytest.approx((held[0] - 2048) * 360 / 4096, abs=TICK)


@pytest.mark.e2e
def test_kill_9_in_live_mode_the_bus_watchdog_stops_the_servos(event_sim, host_config, stock_read):
    device, events = event_sim
    run = tracker(host_config, device)
    try:
        wait_events(events, "armed", 3, timeout=30.0)  # the live loop streams
        run.stdin.write(b'{"ypr_deg": [160, 0, 0]}\n')
        run.stdin.flush()
        wait_events(events, "moving", 1, timeout=10.0)
        run.send_signal(signal.SIGKILL)
        killed_at = time.monotonic()
        assert run.wait(10) == -signal.SIGKILL
    finally:
        if run.poll() is None:
            run.kill()
            run.wait(5)
    trips = wait_events(events, "tripped", 3, timeout=5.0)
    assert sorted(trips) == [1, 2, 3]
    assert all(t - killed_at <= WATCHDOG_S + 0.05 for t in trips.values()), trips
    held = stock_read(device, PRESENT_POSITION)
    assert 2048 < held[0] < ticks_of(160)  # stopped on its way
    assert not any(stock_read(device, MOVING))


def test_track_moves_the_remembered_gimbal_that_status_shows_and_switches_torque_on(
    monkeypatch, capsys
):
    assert main(["torque", "off"], clock=simulator.VirtualClock()) == 0
    capsys.readouterr()
    code, doc, _ = track(monkeypatch, capsys, ['{"ypr_deg": [25, -5, 0]}'])
    assert code == 0 and joints(doc) == pytest.approx([25, -5, 0], abs=TICK)
    assert main(["--json", "status"], clock=simulator.VirtualClock()) == 0
    status = json.loads(capsys.readouterr().out)["status"]
    assert joints({"status": status}) == pytest.approx([25, -5, 0], abs=TICK)
    assert all(servo["torque"] for servo in status["servos"].values())


def test_record_writes_the_live_session_the_servos_ran(monkeypatch, capsys, tmp_path):
    path = tmp_path / "track.mcap"
    lines = ['{"ypr_deg": [30, -10, 5]}', '{"ypr_deg": [-20, 10, 0]}']
    code, doc, err = track(monkeypatch, capsys, lines, "--record", str(path))
    assert code == 0, err
    rec = gimbalctl.read_recording(path)
    assert len(rec.t) > 10 and set(rec.source) == {"live"}
    # the last cycle's present angles are where track says the gimbal holds
    assert np.degrees(rec.present[-1]) == pytest.approx(joints(doc), abs=TICK)
    assert np.degrees(rec.goal[-1]) == pytest.approx([-20, 10, 0], abs=TICK)
    # goals in ticks by the tick formula (XM430: 4096 per turn, zero 2048, direction +1)
    np.testing.assert_array_equal(rec.goal_ticks, np.rint(2048 + rec.goal * 4096 / (2 * math.pi)))
    assert "retarget" in [e["kind"] for e in rec.events]


class InterruptAfter(io.StringIO):
    """stdin whose lines run out in a Ctrl-C (KeyboardInterrupt) instead of an end of input."""

    def readline(self, size=-1):
        if line := super().readline(size):
            return line
        raise KeyboardInterrupt("Ctrl-C in track")


def test_ctrl_c_in_track_says_where_the_gimbal_stopped(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdin", InterruptAfter('{"ypr_deg": [40, 0, 0]}\n'))
    code = main(["--json", "track"], clock=simulator.VirtualClock())
    out, err = capsys.readouterr()
    assert code == 130
    doc = json.loads(out)
    assert doc["interrupted"] is True and doc["kind"] == "KeyboardInterrupt"
    yaw = doc["status"]["joints_deg"]["yaw"]
    assert f"interrupted: the move was braked and stopped at yaw {yaw:.2f}°" in err
