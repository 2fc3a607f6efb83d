"""End to end through a pty: `gimbalctl sim --pty` in one process, the CLI in others.

The stock dynamixel-sdk PortHandler (not our driver) reads back what the simulated servos
hold. Every wait is on a condition with a bounded timeout; none is a fixed sleep.
"""

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
# pty_sim, host_config and stock_read: tests/gimbalctl/cli/conftest.py. The host side runs with
# the SDK's default 16 ms latency budget (a 34 ms reply timeout) instead of the 1 ms of a tuned
# USB adapter: the simulator is a Python process on a loaded 2-core machine, and its scheduling
# jitter, not the wire, sets how late a reply is.
PRESENT_POSITION, MOVING = 132, 122  # XM430-W350 control table (e-Manual)

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux ptys"),
]


def test_move_then_status_over_a_pty(pty_sim, host_config, stock_read, gimbalctl_at):
    moved = gimbalctl_at(host_config, pty_sim, "move", "--ypr", "30,20,10")
    assert moved.returncode == 0, moved.stderr
    expected = [round(2048 + math.radians(a) * 4096 / (2 * math.pi)) for a in (30, 20, 10)]
    assert stock_read(pty_sim, PRESENT_POSITION) == expected
    status = gimbalctl_at(host_config, pty_sim, "--json", "status")
    assert status.returncode == 0, status.stderr
    joints = json.loads(status.stdout)["status"]["joints_deg"]
    assert joints == pytest.approx({"yaw": 30.0, "pitch": 20.0, "roll": 10.0}, abs=360 / 4096)


@pytest.mark.parametrize(
    ("signum", "code", "word"),
    [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")],
)
def test_a_signal_stops_the_servos_and_releases_the_port(
    pty_sim, host_config, signum, code, word, first_line, stock_read, gimbalctl_at
):
    run = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "gimbalctl",
            "--config",
            host_config,
            "--port",
            pty_sim,
            "run",
            str(ROOT / "config" / "tour.toml"),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        assert "moving" in first_line(run.stderr, 30.0)
        run.send_signal(signum)
        assert run.wait(15) == code
    finally:
        if run.poll() is None:
            run.kill()
            run.wait(5)
    assert word in run.stderr.read().decode()
    deadline = time.monotonic() + 5.0
    while any(stock_read(pty_sim, MOVING)):  # the brake takes < 0.3 s
        assert time.monotonic() < deadline, "servos still moving 5 s after Ctrl-C"
    held = stock_read(pty_sim, PRESENT_POSITION)
    assert not any(stock_read(pty_sim, MOVING))
    assert stock_read(pty_sim, PRESENT_POSITION) == held
    again = gimbalctl_at(
        host_config, pty_sim, "--json", "status", timeout=30.0
    )  # the port is free at once
    assert again.returncode == 0, again.stderr


def test_demo_with_a_port_tours_the_servos_there(pty_sim, host_config, stock_read, gimbalctl_at):
    moved = gimbalctl_at(host_config, pty_sim, "move", "--ypr", "30,20,10")
    assert moved.returncode == 0, moved.stderr
    demo = gimbalctl_at(host_config, pty_sim, "--json", "demo", timeout=120.0)
    assert demo.returncode == 0, demo.stderr
    assert json.loads(demo.stdout)["command"] == "demo"
    assert stock_read(pty_sim, PRESENT_POSITION) == [2048, 2048, 2048]  # tour ends home
