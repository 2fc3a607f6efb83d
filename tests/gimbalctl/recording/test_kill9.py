"""kill -9 of a recorded 10 s move, at 10 random instants: a real ``gimbalctl move --record``
process on a simulated bus served by another process (``sim_truth.py``), whose recorder of
every goal it received is the truth. Each file must read up to at most a second before the
kill, and every cycle read must be a goal the simulator received, in order, the last one
included. Waits are on conditions (the simulator's count of goals received), bounded."""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import gimbalctl

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
SIM = ROOT / "config" / "sim.toml"
RATE_HZ = 100.0  # config/sim.toml
SYNC_WRITE = 0x83
#: Tries of a run whose move ends by itself before the kill (a bus fault of a starved simulator
#: on a loaded machine: not what this test is about; each is listed if all fail).
ATTEMPTS = 5
INSTANTS = sorted(random.Random(24).uniform(0.3, 9.7) for _ in range(10))

pytestmark = pytest.mark.e2e


class Truth:
    """The simulator process and its recorder, asked over its stdin."""

    def __init__(self, line_reader):
        self.proc = subprocess.Popen(
            [sys.executable, str(HERE / "sim_truth.py"), str(SIM)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        self.lines = line_reader(self.proc.stdout, self.proc)
        self.url = self.lines.next(30.0)
        assert self.url.startswith("socket://127.0.0.1:")

    def ask(self, word):
        self.proc.stdin.write(f"{word}\n".encode())
        self.proc.stdin.flush()
        return json.loads(self.lines.next(30.0))

    def close(self):
        self.proc.stdin.close()
        self.proc.wait(10)


def wait_for(condition, timeout, what):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"not within {timeout} s: {what}")
        time.sleep(0.005)


def killed_move(line_reader, path, instant):
    """Run ``gimbalctl move --record path`` on a fresh simulator process and kill -9 it after
    ``instant`` s of its cycles; (goals the simulator received, the kill's monotonic time), or
    None with the reason if the move ended by itself first (a starved bus on a loaded
    machine)."""
    truth = Truth(line_reader)
    move = subprocess.Popen(
        [sys.executable, "-m", "gimbalctl", "--config", str(SIM), "--port", truth.url, "move",
         "--ypr", "160,0,0", "--duration", "10", "--record", str(path)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        # the move's first Sync Write, then `instant` seconds of them (3 goal records a cycle)
        wait_for(lambda: truth.ask("count") > 3 or move.poll() is not None, 60.0, "a move")
        goals_at_start = truth.ask("count")
        cycles = round(instant * RATE_HZ)
        wait_for(lambda: truth.ask("count") >= goals_at_start + 3 * cycles or
                 move.poll() is not None, 60.0, f"{cycles} cycles of the move")
        if move.poll() is not None:
            return None, move.stderr.read().decode(errors="replace")
        killed_at = time.monotonic()  # (the loop's clock: time.monotonic, as the simulator's)
        os.kill(move.pid, signal.SIGKILL)
        move.wait(10)
        return (truth.ask("dump"), killed_at), ""
    finally:
        if move.poll() is None:
            move.kill()
            move.wait(10)
        truth.close()


@pytest.mark.parametrize("instant", INSTANTS, ids=[f"{t:.2f}s" for t in INSTANTS])
def test_kill_9_mid_move_loses_at_most_the_last_second(tmp_path, line_reader, instant):
    path = tmp_path / "killed.mcap"
    why = []
    for _attempt in range(ATTEMPTS):
        got, reason = killed_move(line_reader, path, instant)
        if got is not None:
            break
        why.append(reason)
    else:
        pytest.fail(f"the move ended before the kill {ATTEMPTS} times: {why}")
    received, killed_at = got
    rec = gimbalctl.read_recording(path)
    assert not rec.complete and "read " in rec.info.stop_text()
    # the simulator's goals, one row per Sync Write of the three servos (IDs 1, 2, 3 in order)
    sync = [g for g in received if g[3] == SYNC_WRITE]
    assert [g[1] for g in sync[:3]] == [1, 2, 3] and len(sync) % 3 == 0
    sent = np.array([g[2] for g in sync]).reshape(-1, 3)
    sent_t = np.array([g[0] for g in sync[::3]])
    n = len(rec.t)
    assert n > 0, rec.info.stop_text()
    # every cycle read is a goal the simulator received, in order from the move's first
    # (the move's first cycle is the first or so Sync Write; its first goals repeat the start
    # pose for some cycles, so the first equal row alone does not place it: the offset is the
    # one at which every cycle read equals a Sync Write received)
    aligned = [k for k in range(3) if np.array_equal(rec.goal_ticks, sent[k : k + n])]
    assert aligned, [int(np.sum(np.any(rec.goal_ticks != sent[k : k + n], axis=1)))
                     if len(sent) >= k + n else "short" for k in range(3)]
    first = aligned[0]
    # the last cycle read is the simulator's goal at that time (same monotonic clock)
    assert rec.t[-1] - 1e-3 <= sent_t[first + n - 1] <= rec.t[-1] + 0.5
    # at most the last second is lost: in time, and in cycles received
    assert rec.t[-1] >= killed_at - 1.0, (killed_at - rec.t[0], rec.t[-1] - rec.t[0])
    assert n >= len(sent) - first - RATE_HZ
    assert rec.t[-1] - rec.t[0] >= (killed_at - rec.t[0]) - 1.0
