"""``gimbalctl jog`` in a pseudo-terminal with scripted keystrokes.

The CLI runs as its own process with a pty as its terminal (so it sees a real tty in cbreak
mode); the test types keys into the pty's master side and reads the redrawn status line. Keys
are paced by the redraws (one key per new line drawn), never by fixed sleeps; every wait is a
condition with a deadline. Where the servos ended up is read back by the stock dynamixel-sdk
from a ``gimbalctl sim --pty`` process, not by our driver.
"""

import fcntl
import os
import pty
import re
import select
import signal
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest

from gimbalctl.cli.jog import FINE_KEYS, HELP, KEYS, split_keys

ROOT = Path(__file__).resolve().parents[3]
SIM = ROOT / "config" / "sim.toml"
PRESENT_POSITION, MOVING = 132, 122  # XM430-W350 control table (e-Manual)
LEFT, RIGHT, UP, DOWN = b"\x1b[D", b"\x1b[C", b"\x1b[A", b"\x1b[B"
ANGLES = re.compile(r"yaw\s+([+-]\d+\.\d+)°\s+pitch\s+([+-]\d+\.\d+)°\s+roll\s+([+-]\d+\.\d+)°")

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux ptys")


def test_split_keys_keeps_escape_sequences_whole():
    assert split_keys(b"\x1b[Da]\x1bOA\x1b[") == ([LEFT, b"a", b"]", UP], b"\x1b[")
    assert set(KEYS) >= {LEFT, RIGHT, UP, DOWN, b"[", b"]"}


def controlling_terminal():
    """In the child: a new session whose controlling terminal is the pty on stdin, so a typed
    Ctrl-C becomes SIGINT as in a real terminal."""
    os.setsid()
    fcntl.ioctl(0, termios.TIOCSCTTY, 0)


class Terminal:
    """A ``gimbalctl jog`` process on a pty; ``lines()`` are its redraws, parsed."""

    def __init__(self, *argv):
        master, slave = pty.openpty()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "gimbalctl", *argv, "jog", "--key-timeout", "0.4"],
            cwd=ROOT,
            stdin=slave,
            stdout=slave,
            stderr=subprocess.PIPE,
            preexec_fn=controlling_terminal,
        )
        os.close(slave)
        self.master, self.buffer, self.text = master, b"", ""

    def next_angles(self, timeout=20.0):
        """The joint angles (deg) of the next redraw."""
        deadline = time.monotonic() + timeout
        while True:
            parts = re.split(rb"[\r\n]", self.buffer)
            for i, part in enumerate(parts[:-1]):
                match = ANGLES.search(part.decode(errors="replace"))
                if match:
                    self.buffer = b"\r".join(parts[i + 1 :])
                    return [float(g) for g in match.groups()], part.decode()
            self.buffer = parts[-1] if len(parts) > 1 else self.buffer
            left = deadline - time.monotonic()
            assert left > 0, f"no redraw within {timeout} s; stderr: {self.stderr()}"
            if select.select([self.master], [], [], left)[0]:
                try:
                    chunk = os.read(self.master, 4096)
                except OSError:
                    chunk = b""
                assert chunk, f"the terminal closed; stderr: {self.stderr()}"
                self.text += chunk.decode(errors="replace")
                self.buffer += chunk

    def rest_of_output(self, timeout=10.0):
        """Everything printed until the terminal closes (after the process exited)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if not select.select([self.master], [], [], deadline - time.monotonic())[0]:
                break
            try:
                chunk = os.read(self.master, 4096)
            except OSError:  # EIO: the process and its terminal are gone
                break
            if not chunk:
                break
            self.text += chunk.decode(errors="replace")
        return self.text

    def type(self, key):
        os.write(self.master, key)

    def hold(self, key, redraws):
        """Type ``key`` once per redraw, ``redraws`` times (a held key, repeated)."""
        for _ in range(redraws):
            self.type(key)
            angles, _ = self.next_angles()
        return angles

    def until_rest(self, timeout=10.0):
        """The angles once two redraws in a row show them unchanged and at rest."""
        deadline = time.monotonic() + timeout
        previous = None
        while time.monotonic() < deadline:
            angles, line = self.next_angles()
            if angles == previous and " rest" in line:
                return angles
            previous = angles
        pytest.fail("jog did not come to rest")

    def stderr(self):
        if self.proc.poll() is None:
            return "(running)"
        return self.proc.stderr.read().decode(errors="replace")

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5)
        os.close(self.master)


@pytest.fixture
def terminal():
    made = []

    def start(*argv):
        made.append(Terminal(*argv))
        return made[-1]

    yield start
    for term in made:
        term.close()


@pytest.mark.parametrize(
    ("key", "joint", "sign"),
    [(LEFT, 0, 1), (RIGHT, 0, -1), (UP, 1, -1), (DOWN, 1, 1), (b"]", 2, 1)],
)
@pytest.mark.e2e
def test_keys_move_the_right_joint_the_right_way_and_it_stops_when_they_stop(
    terminal, key, joint, sign
):
    term = terminal()
    start, _ = term.next_angles()
    held = term.hold(key, 8)
    rest = term.until_rest()
    moved = [r - s for r, s in zip(rest, start, strict=True)]
    assert sign * moved[joint] > 3.0, (moved, held)
    assert all(abs(m) < 0.2 for k, m in enumerate(moved) if k != joint), moved
    term.type(b"q")
    assert term.proc.wait(20) == 0, term.stderr()
    assert "jog: holding" in term.rest_of_output()


@pytest.mark.e2e
def test_speed_keys_space_and_home(terminal):
    term = terminal()
    term.next_angles()
    slow = term.hold(LEFT, 6)[0]
    term.until_rest()
    term.type(b"+")
    term.type(b"+")
    start = term.next_angles()[0][0]
    fast = term.hold(LEFT, 6)[0] - start
    assert fast > 1.5 * slow  # 2.25 x the speed, same key count
    term.type(LEFT)
    term.next_angles()
    term.type(b" ")  # stop at once (before the dead-man would)
    term.until_rest(timeout=2.0)
    term.type(b"h")
    assert term.until_rest() == pytest.approx([0.0, 0.0, 0.0], abs=0.1)
    term.type(b"q")
    assert term.proc.wait(20) == 0, term.stderr()


@pytest.mark.e2e
def test_shift_arrows_turn_one_degree_and_stop(terminal):
    """One Shift+← is a fine step: yaw +1° (not the 15° a tap of ← turns), then rest; two
    Shift+↓ tilt 2° down; the other joints stay."""
    term = terminal()
    start, _ = term.next_angles()
    term.type(b"\x1b[1;2D")
    rest = term.until_rest()
    assert rest[0] - start[0] == pytest.approx(1.0, abs=0.1), (start, rest)
    term.type(b"\x1b[1;2B")
    term.type(b"\x1b[1;2B")
    rest2 = term.until_rest()
    assert rest2[1] - rest[1] == pytest.approx(2.0, abs=0.1), (rest, rest2)
    assert rest2[0] == pytest.approx(rest[0], abs=0.1)
    assert rest2[2] == pytest.approx(start[2], abs=0.1)
    term.type(b"q")
    assert term.proc.wait(20) == 0, term.stderr()


def test_fine_keys_split_whole_and_the_header_fits_80_columns():
    keys, rest = split_keys(b"\x1b[1;2Da\x1b[C{\x1b[1;")
    assert keys == [b"\x1b[1;2D", b"a", b"\x1b[C", b"{"] and rest == b"\x1b[1;"
    assert set(FINE_KEYS) >= {b"\x1b[1;2D", b"\x1b[1;2C", b"\x1b[1;2A", b"\x1b[1;2B", b"{", b"}"}
    assert all(len(line) <= 80 for line in HELP.split("\r\n"))


def test_jog_refuses_a_stdin_that_is_not_a_terminal():
    done = subprocess.run(
        [sys.executable, "-m", "gimbalctl", "jog"],
        cwd=ROOT,
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2 and "needs a terminal" in done.stderr


@pytest.mark.e2e
def test_jog_over_a_pty_simulator_moves_the_servos_the_stock_sdk_reads(
    terminal, pty_sim, host_config, stock_read
):
    term = terminal("--config", host_config, "--port", pty_sim)
    term.next_angles()
    term.hold(LEFT, 6)
    yaw = term.until_rest()[0]
    term.type(b"q")
    assert term.proc.wait(20) == 0, term.stderr()
    ticks = stock_read(pty_sim, PRESENT_POSITION)
    assert ticks[0] > 2048 + 30  # positive yaw (left), at least 2.6°
    assert abs((ticks[0] - 2048) * 360 / 4096 - yaw) < 0.1
    assert not any(stock_read(pty_sim, MOVING))


@pytest.mark.parametrize(
    ("sig", "code", "word"),
    [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")],
)
@pytest.mark.e2e
def test_ctrl_c_and_sigterm_brake_release_the_port_and_exit_like_move(
    terminal, pty_sim, host_config, sig, code, word, stock_read
):
    term = terminal("--config", host_config, "--port", pty_sim)
    term.next_angles()
    term.hold(LEFT, 4)  # moving now
    if sig == signal.SIGINT:
        term.type(b"\x03")  # Ctrl-C typed at the terminal
    else:
        term.proc.send_signal(sig)
    assert term.proc.wait(20) == code
    assert word in term.proc.stderr.read().decode()
    deadline = time.monotonic() + 5.0
    while any(stock_read(pty_sim, MOVING)):  # the port is free: the SDK can open it
        assert time.monotonic() < deadline, "servos still moving 5 s after the signal"
    held = stock_read(pty_sim, PRESENT_POSITION)
    assert held[0] > 2048
    assert stock_read(pty_sim, PRESENT_POSITION) == held
