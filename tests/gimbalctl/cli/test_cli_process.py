"""The CLI in separate processes, as a user's shell runs it: the built-in simulator's state
file across runs, ``gimbalctl sim``'s first line, banner and exit status, and a Ctrl-C at start.

Each test has its own ``XDG_STATE_HOME`` (root conftest; the children inherit it). Every wait is
on a condition with a bounded timeout; none is a fixed sleep.
"""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux ptys"),
]


def test_the_state_file_carries_the_pose_from_one_run_to_the_next(gimbalctl):
    state = Path(os.environ["XDG_STATE_HOME"]) / "gimbalctl" / "sim-state.json"
    moved = gimbalctl("move", "--ypr", "30,0,0")
    assert moved.returncode == 0, moved.stderr
    assert state.is_file()
    status = gimbalctl("status", "--json")
    assert status.returncode == 0, status.stderr
    joints = json.loads(status.stdout)["status"]["joints_deg"]
    assert joints == pytest.approx({"yaw": 30.0, "pitch": 0.0, "roll": 0.0}, abs=0.5)
    reset = gimbalctl("sim", "--reset")
    assert reset.returncode == 0 and not state.exists()
    joints = json.loads(gimbalctl("--json", "status").stdout)["status"]["joints_deg"]
    assert joints == {"yaw": 0.0, "pitch": 0.0, "roll": 0.0}


def test_plot_dash_writes_a_png_to_stdout():
    pytest.importorskip("matplotlib")
    done = subprocess.run(
        [sys.executable, "-m", "gimbalctl", "plan", "zenith", "--plot", "-"],
        cwd=ROOT,
        capture_output=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"wrote <stdout>" in done.stderr and b"samples" in done.stderr


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_sim_prints_the_device_alone_then_a_banner_and_exits_128_plus_the_signal(
    line_reader, stop_process, signum, code
):
    proc = subprocess.Popen(
        [sys.executable, "-m", "gimbalctl", "sim"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        device = line_reader(proc.stdout, proc).next(20.0)
        assert device.startswith("/dev/pts/") and device.split() == [device]
        banner = line_reader(proc.stderr, proc)
        first, second = banner.next(20.0), banner.next(20.0)
        assert first.startswith("simulator: serving 3 servos (ID 1 XM430-W350, ID 2 XM430-W350")
        assert f"on {device}" in first and "1000000 bps, Protocol 2.0" in first
        assert "sim.toml" in second and second.endswith("Ctrl-C to stop")
        assert os.path.exists(device)
    finally:
        status = stop_process(proc, signum)
    assert status == code
    assert proc.stdout.read() == b""  # nothing after the first line on stdout


@pytest.mark.parametrize("after", ["gimbalctl.cli.dispatch", "numpy", "dynamixel_sdk"])
def test_ctrl_c_during_start_up_is_exit_130_without_a_traceback(line_reader, after):
    """SIGINT as soon as ``after`` is imported (``-X importtime`` says when: a condition, not a
    sleep), i.e. while the parser, numpy, the SDK or the simulator are still loading."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-X",
            "importtime",
            "-m",
            "gimbalctl",
            "--json",
            "move",
            "--ypr",
            "90,0,0",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        lines = line_reader(proc.stderr, proc)
        while lines.next(30.0).split("|")[-1].strip() != after:
            pass
        proc.send_signal(signal.SIGINT)
        assert proc.wait(60) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
    err = (lines.buffer + proc.stderr.read()).decode()
    assert "Traceback" not in err
    said = [line for line in err.splitlines() if not line.startswith("import time:")]
    assert said == ["interrupted before any move started; nothing moved"]
    assert json.loads(proc.stdout.read())["interrupted"] is True


def test_a_reader_that_leaves_early_ends_the_command_quietly_with_141():
    """`gimbalctl status | head -1`: the pipe closes after the first line; no traceback."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "gimbalctl", "status"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None and proc.stderr is not None
        os.close(proc.stdout.fileno())  # before anything is written: every write must fail
        err = proc.stderr.read()
        code = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert code == 141, err
    assert "Traceback" not in err and "BrokenPipeError" not in err
