"""The remembered built-in simulator in separate processes (issue 22): one owner at a time (a
second process is refused, naming the first), and its pose saved during a move, so a kill -9
loses at most one second of motion.

Each test has its own ``XDG_STATE_HOME`` (root conftest; the children inherit it). Every wait is
on a condition with a bounded timeout; none is a fixed sleep.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
GOAL_DEG = 160.0
TICKS_PER_DEG = 4096 / 360.0

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs flock and signals"),
]


def state_dir() -> Path:
    return Path(os.environ["XDG_STATE_HOME"]) / "gimbalctl"


def read_state() -> dict | None:
    try:
        return json.loads((state_dir() / "sim-state.json").read_text())
    except FileNotFoundError:
        return None


def wait_for(what, timeout: float, proc: subprocess.Popen):
    """Poll ``what()`` until it returns something true (bounded); fails if ``proc`` ends."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = what()
        if got:
            return got
        if proc.poll() is not None:
            pytest.fail(f"the move ended early: {proc.communicate()[1]!r}")
        time.sleep(0.02)  # a poll interval, not a wait for motion
    pytest.fail(f"not within {timeout} s")


@pytest.fixture
def slow_move(request):
    """``gimbalctl move --ypr 160,0,0 --duration D`` on the built-in simulator, running (D: the
    test's indirect parameter, 8 s by default)."""
    duration = getattr(request, "param", 8)
    proc = subprocess.Popen(
        [sys.executable, "-m", "gimbalctl", "move", "--ypr", f"{GOAL_DEG:g},0,0",
         "--duration", str(duration)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    yield proc
    if proc.poll() is None:
        proc.kill()
    proc.communicate(timeout=10)


def moving_state() -> dict | None:
    state = read_state()
    return state if state and state.get("moving") else None


# 20 s: the move must outlast two more processes' start-up on a loaded host (at load 20
# an 8 s move had ended before `sim --reset` ran); Ctrl-C ends it as soon as they are done
@pytest.mark.parametrize("slow_move", [20], indirect=True)
def test_a_second_process_is_refused_naming_the_owner(gimbalctl, slow_move):
    wait_for(moving_state, 60.0, slow_move)  # it owns the simulator and is moving
    second = gimbalctl("move", "--ypr", "20,0,0")
    assert second.returncode != 0
    assert f"in use by pid {slow_move.pid} (gimbalctl move --ypr 160,0,0" in second.stderr
    assert "Traceback" not in second.stderr
    assert gimbalctl("sim", "--reset").returncode != 0  # nor forgotten under its feet
    slow_move.send_signal(signal.SIGINT)  # Ctrl-C: it stops and saves where it stopped
    slow_move.wait(30)
    after = gimbalctl("--json", "status")  # the owner is gone: the next command may start
    assert after.returncode == 0, after.stderr
    yaw = json.loads(after.stdout)["status"]["joints_deg"]["yaw"]
    assert 0.0 < yaw < GOAL_DEG  # stopped mid-move, and the second move never ran


def test_a_kill_9_mid_move_loses_at_most_one_second_of_motion(gimbalctl, slow_move):
    start = 2048  # yaw's zero tick: a fresh state directory starts at home
    # well into the move: a quarter of the way
    wait_for(
        lambda: (s := moving_state()) and s["servos"]["1"]["position"] > start + 40 * TICKS_PER_DEG,
        60.0, slow_move,
    )
    killed_at = time.time()
    slow_move.send_signal(signal.SIGKILL)
    slow_move.wait(10)
    state = read_state()
    saved = state["servos"]["1"]["position"]
    # the last save was taken within a second of the kill: the true pose at the kill is at
    # most one second of motion further on
    assert killed_at - state["sampled_at"] <= 1.0
    assert state["moving"] is True
    assert start < saved < start + GOAL_DEG * TICKS_PER_DEG
    status = gimbalctl("--json", "status")  # the kernel released the dead owner's lock
    assert status.returncode == 0, status.stderr
    yaw = json.loads(status.stdout)["status"]["joints_deg"]["yaw"]
    assert yaw == pytest.approx((saved - start) / TICKS_PER_DEG, abs=0.1)
