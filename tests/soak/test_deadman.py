"""Dead-man switch: kill -9 the controller mid-move; the Bus Watchdog stops the servos.

The simulator runs in its own process on a pty with ``--events``, which reports when each
servo's Bus Watchdog is armed and when it trips (the simulator's own record, on the shared
monotonic clock). The controller is a separate ``gimbalctl run`` process, killed with SIGKILL
once every watchdog is armed, so it can clean nothing up. Then the next ``gimbalctl`` run
connects, reports the tripped watchdogs, clears them, and moves. Every wait is a condition
with a bounded timeout.
"""

import json
import re
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "config" / "sim.toml"
WATCHDOG_S = tomllib.loads(SIM.read_text())["control"]["watchdog_ms"] / 1000
EVENT = re.compile(
    r"(?:watchdog )?(armed|tripped|moving|stopped) id=(\d+) t=([\d.]+)"
    r"(?: last_heard=([\d.]+))?(?: position=(\d+))?"
)

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux ptys"),
]


def wait_events(lines, kind, count, timeout):
    """The first ``count`` events of ``kind`` among the next ``lines`` (a ``line_reader``), by
    servo ID."""
    found, deadline = {}, time.monotonic() + timeout
    while len(found) < count:
        match = EVENT.match(lines.next(max(0.01, deadline - time.monotonic())))
        if match and match[1] == kind:
            found[int(match[2])] = (float(match[3]), float(match[4] or 0), int(match[5] or 0))
    return found


@pytest.fixture
def host_config(tmp_path):
    path = tmp_path / "host.toml"  # see tests/gimbalctl/cli/test_cli_pty.py: 16 ms reply budget
    path.write_text(SIM.read_text().replace("latency_timer_ms = 1 ", "latency_timer_ms = 16 "))
    return str(path)


def gimbalctl(config, device, *argv):
    return [sys.executable, "-m", "gimbalctl", "--config", config, "--port", device, *argv]


def test_kill_9_mid_move_the_watchdog_stops_the_servos_and_the_next_run_clears_it(
    host_config, line_reader, stop_process
):
    server = subprocess.Popen(
        [sys.executable, "-m", "simulator", "--config", str(SIM), "--pty", "--events"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    try:
        events = line_reader(server.stdout)
        device = events.next(20.0)
        mover = subprocess.Popen(
            gimbalctl(host_config, device, "run", str(ROOT / "config" / "tour.toml")),
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
        try:
            wait_events(events, "armed", 3, timeout=30.0)  # streaming has begun
            wait_events(events, "moving", 1, timeout=10.0)  # the yaw servo is on its way
            mover.send_signal(signal.SIGKILL)
            killed_at = time.monotonic()
            assert mover.wait(10) == -signal.SIGKILL
        finally:
            if mover.poll() is None:
                mover.kill()
        trips = wait_events(events, "tripped", 3, timeout=5.0)
        for servo_id, (tripped_at, last_heard, _) in trips.items():
            assert tripped_at - last_heard == pytest.approx(WATCHDOG_S, abs=0.005), servo_id
            assert tripped_at - killed_at <= WATCHDOG_S + 0.05, servo_id  # stopped in time
        assert trips[1][2] != 2048  # killed mid-move: the yaw servo had left its start

        status = subprocess.run(gimbalctl(host_config, device, "--json", "status"),
                                cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert status.returncode == 0, status.stderr
        assert sorted(json.loads(status.stdout)["status"]["watchdog_cleared"]) == [1, 2, 3]
        moved = subprocess.run(gimbalctl(host_config, device, "move", "--ypr", "10,0,0"),
                               cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert moved.returncode == 0, moved.stderr
    finally:
        stop_process(server)
