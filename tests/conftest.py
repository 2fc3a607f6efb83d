"""Fixtures for the whole suite, and the test helpers more than one folder needs.

Under ``--import-mode=importlib`` a test module cannot import a conftest, so each helper is
handed out by a session-scoped fixture (usable from fixtures of any scope):

- ``line_reader``: :class:`LineReader`, the lines a child process prints, each awaited with a
  deadline (``line_reader(proc.stdout).next(20.0)``);
- ``first_line``: :func:`first_line`, the first of them (a server's device path or URL);
- ``url_port_handler``: :class:`UrlPortHandler`, the stock SDK ``PortHandler`` on a
  ``socket://`` URL (``python -m simulator --tcp``);
- ``stop_process``: :func:`stop_process`, a signal to a child and a bounded wait for its exit.

Owns these helpers and the suite-wide autouse fixtures (the SDK's latency timer restored, a
private ``XDG_STATE_HOME``), and runs the suite at the repository's root whatever directory
pytest was started from (``pytest gimbalctl/tests``); imports no project code.
"""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import time
from pathlib import Path
from typing import IO

import dynamixel_sdk as sdk
import pytest
import serial
from dynamixel_sdk import port_handler

REPO_ROOT = Path(__file__).resolve().parents[1]


def pytest_configure(config: pytest.Config) -> None:
    """Tests and the configs they name (``config/sim.toml``) are relative to the repository's
    root: work there, so that ``pytest gimbalctl/tests`` from outside the clone runs the same
    suite as ``pytest`` inside it (``pythonpath = ["."]`` makes it import this checkout)."""
    os.chdir(REPO_ROOT)
    # A shell without job control starts background commands (``nohup ... &``, a CI script's
    # ``&``) with SIGINT ignored, and an ignored signal stays ignored across exec: every child
    # the suite starts would then shrug off the Ctrl-C the signal tests send it. Children get
    # the SIGINT a terminal would deliver, whatever started the suite.
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(autouse=True)
def _private_state_home(tmp_path_factory, monkeypatch):
    """The built-in simulator remembers its servos in ``$XDG_STATE_HOME/gimbalctl``: every test
    gets a fresh, empty state directory of its own (child processes inherit it), so no test
    touches the user's state or depends on which CLI commands ran before it."""
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path_factory.mktemp("state")))


@pytest.fixture(autouse=True)
def _restore_sdk_latency_timer():
    """The SDK's LATENCY_TIMER is a process-wide global that the driver sets from the config;
    restore it after every test so no test depends on which tests ran before it."""
    saved = port_handler.LATENCY_TIMER
    yield
    port_handler.LATENCY_TIMER = saved


class LineReader:
    """The lines a child process writes to ``stream`` (its binary stdout or stderr pipe).

    Parameters
    ----------
    stream : binary file
        The pipe; read with ``os.read`` on its descriptor (do not mix with its own buffered
        reads before this reader is done).
    proc : subprocess.Popen or None
        The child: when given, it is killed if no line comes in time, and its stderr is quoted
        when the stream closes first.
    """

    def __init__(self, stream: IO[bytes], proc: subprocess.Popen | None = None) -> None:
        self.stream, self.proc, self.buffer = stream, proc, b""
        self.selector = selectors.DefaultSelector()
        self.selector.register(stream, selectors.EVENT_READ)

    def next(self, timeout: float) -> str:
        """The next line (without its newline), within ``timeout`` s; fails the test if none
        comes in time or the stream closes first."""
        deadline = time.monotonic() + timeout
        while b"\n" not in self.buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                self._fail(f"no line within {timeout} s (got {self.buffer!r})")
            if self.selector.select(left):
                chunk = os.read(self.stream.fileno(), 4096)
                if not chunk:
                    self._fail(f"the stream closed (got {self.buffer!r})")
                self.buffer += chunk
        line, self.buffer = self.buffer.split(b"\n", 1)
        return line.decode()

    def _fail(self, why: str) -> None:
        proc = self.proc
        if proc is not None:
            if proc.poll() is None:
                proc.kill()
            try:
                _out, err = proc.communicate(timeout=5)
            except (subprocess.TimeoutExpired, ValueError):
                err = b""
            if err:
                why += f"; its stderr: {err.decode(errors='replace')}"
        pytest.fail(why)


def first_line(stream: IO[bytes], timeout: float, proc: subprocess.Popen | None = None) -> str:
    """The first line a child prints on ``stream``, within ``timeout`` s (see
    :class:`LineReader` for ``proc``)."""
    return LineReader(stream, proc).next(timeout)


def stop_process(proc: subprocess.Popen, sig: int = signal.SIGTERM, timeout: float = 10.0) -> int:
    """Send ``sig`` to a running ``proc`` and wait for it at most ``timeout`` s; returns its exit
    status. If it does not exit in time it is killed and TimeoutExpired is raised."""
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)
        raise


class UrlPortHandler(sdk.PortHandler):
    """The stock PortHandler, opening ``socket://`` URLs through pyserial (test-side only: the
    stock one takes every port name for a device file)."""

    def setupPort(self, cflag_baud):
        if self.is_open:
            self.closePort()
        self.ser = serial.serial_for_url(self.port_name, baudrate=self.baudrate, timeout=0)
        self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True


@pytest.fixture(name="line_reader", scope="session")
def line_reader_fixture() -> type[LineReader]:
    """:class:`LineReader`: ``line_reader(stream, proc=None).next(timeout)``."""
    return LineReader


@pytest.fixture(name="first_line", scope="session")
def first_line_fixture():
    """:func:`first_line`: ``first_line(stream, timeout, proc=None) -> str``."""
    return first_line


@pytest.fixture(name="url_port_handler", scope="session")
def url_port_handler_fixture() -> type[UrlPortHandler]:
    """:class:`UrlPortHandler`: ``url_port_handler("socket://127.0.0.1:PORT")``, not opened."""
    return UrlPortHandler


@pytest.fixture(name="stop_process", scope="session")
def stop_process_fixture():
    """:func:`stop_process`: ``stop_process(proc, sig=SIGTERM, timeout=10.0) -> int``."""
    return stop_process
