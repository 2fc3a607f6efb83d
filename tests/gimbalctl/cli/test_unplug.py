"""The simulator killed mid-move (an adapter unplugged): one ``error:`` line, details with -v.

A simulator serves TCP on 127.0.0.1 in its own process; ``gimbalctl move`` (a child process
too, as a user runs it) starts a slow move on it; once the move has started (its ``move:
moving`` line) the simulator is killed with SIGKILL. The move must end with exit 4 and one
error line naming the port, without a traceback (it used to print ~60 lines of chained
traceback, "could not disarm the Bus Watchdog after an error", and one line per servo). With
``-v`` the details are there: the servos that could not be held, the library's records. Every
wait is a condition with a deadline.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
SIM = ROOT / "config" / "sim.toml"


def _killed_mid_move(line_reader, stop_process, tmp_path, *flags: str) -> tuple[int, str]:
    """(exit code, stderr) of a move whose simulator is killed mid-move. On a loaded machine
    a connect-time read over TCP may time out before the move starts (not what this tests):
    the move's config allows the most retries, and a run that fails before moving is tried
    again, up to three times."""
    config = tmp_path / "unplug.toml"
    config.write_text(SIM.read_text().replace("retries = 2", "retries = 10"))
    for _attempt in range(3):
        result = _attempt_kill(line_reader, stop_process, config, *flags)
        if result is not None:
            return result
    raise AssertionError("the move never started: the simulator did not answer at connect")


def _attempt_kill(line_reader, stop_process, config, *flags: str) -> tuple[int, str] | None:
    server = subprocess.Popen(
        [sys.executable, "-m", "simulator", "--config", str(SIM), "--tcp", "0", "--events"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    try:
        events = line_reader(server.stdout, server)
        url = events.next(30.0)
        assert url.startswith("socket://127.0.0.1:")
        move = subprocess.Popen(
            [sys.executable, "-m", "gimbalctl", "--config", str(config), "--port", url, *flags,
             "move", "--ypr",
             "-150,0,0", "--speed", "20"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        )
        reader = line_reader(move.stderr, move)
        seen = []
        while not (line := reader.next(60.0)).startswith("move: moving"):
            seen.append(line)  # -v: connect time and such
            if line.startswith("error: "):  # it failed at connect, before moving
                move.wait(60)
                return None
        seen.append(line)
        while not events.next(60.0).startswith("moving id="):  # the servos are turning
            pass
        stop_process(server, signal.SIGKILL)
        code = move.wait(60)
        rest = (reader.buffer + move.stderr.read()).decode()  # it has exited: read to the end
        return code, "\n".join([*seen, rest.rstrip("\n")])
    finally:
        if server.poll() is None:
            stop_process(server, signal.SIGKILL)


def test_an_unplugged_bus_mid_move_is_one_error_line(line_reader, stop_process, tmp_path):
    code, err = _killed_mid_move(line_reader, stop_process, tmp_path)
    assert code == 4, err
    assert "Traceback" not in err and "disarm" not in err, err
    errors = [line for line in err.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1 and "I/O failed" in errors[0], err
    others = [line for line in err.splitlines() if not line.startswith(("error: ", "move: "))]
    assert others == [], err


def test_with_v_the_details_are_shown(line_reader, stop_process, tmp_path):
    code, err = _killed_mid_move(line_reader, stop_process, tmp_path, "-v")
    assert code == 4, err
    assert len([line for line in err.splitlines() if line.startswith("error: ")]) == 1, err
    assert "servos not held after the fault: [1, 2, 3]" in err, err
    assert "during the move, at step" in err, err
