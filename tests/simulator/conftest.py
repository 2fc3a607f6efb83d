"""Shared fixtures for the simulator tests: buses on a virtual clock, the stock SDK on them,
and simulator server processes (pty / TCP) for end-to-end tests."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import dynamixel_sdk as sdk
import pytest
import serial

import simulator

ROOT = Path(__file__).resolve().parents[2]
SIM_TOML = ROOT / "config" / "sim.toml"


def make_bus(servos: dict[int, str] | None = None, **kwargs) -> simulator.SimulatedBus:
    """A bus on a fresh virtual clock (default: three XM430-W350, IDs 1-3, 1 Mbps)."""
    kwargs.setdefault("baudrate", 1_000_000)
    return simulator.SimulatedBus(servos or {1: "XM430-W350", 2: "XM430-W350",
                                             3: "XM430-W350"}, **kwargs)


def open_port(bus: simulator.SimulatedBus, baudrate: int | None = None) -> simulator.InProcessPort:
    """An opened InProcessPort on ``bus`` at ``baudrate`` (default: the bus's)."""
    port = simulator.InProcessPort(bus)
    assert port.openPort()
    assert port.setBaudRate(baudrate or bus.baudrate)
    return port


@pytest.fixture(name="make_bus")
def make_bus_fixture():
    """The :func:`make_bus` factory (test modules cannot import conftest under importlib)."""
    return make_bus


@pytest.fixture(name="open_port")
def open_port_fixture():
    """The :func:`open_port` factory."""
    return open_port


@pytest.fixture
def bus() -> simulator.SimulatedBus:
    return make_bus()


@pytest.fixture
def port(bus: simulator.SimulatedBus) -> simulator.InProcessPort:
    return open_port(bus)


@pytest.fixture
def ph() -> sdk.Protocol2PacketHandler:
    return sdk.PacketHandler(2.0)


class UrlPortHandler(sdk.PortHandler):
    """The stock PortHandler, opening ``socket://`` URLs through pyserial (test-side only)."""

    def setupPort(self, cflag_baud):
        if self.is_open:
            self.closePort()
        self.ser = serial.serial_for_url(self.port_name, baudrate=self.baudrate, timeout=0)
        self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True


def _readline(proc: subprocess.Popen, timeout: float) -> str:
    """The first stdout line of ``proc`` within ``timeout`` s (fails the test otherwise)."""
    assert proc.stdout is not None
    fd = proc.stdout.fileno()
    deadline = time.monotonic() + timeout
    buf = b""
    while b"\n" not in buf:
        left = deadline - time.monotonic()
        if left <= 0:
            proc.kill()
            pytest.fail(f"simulator server printed no line within {timeout} s")
        ready, _, _ = select.select([fd], [], [], left)
        if ready:
            chunk = os.read(fd, 4096)
            if not chunk:
                err = proc.stderr.read().decode() if proc.stderr else ""
                pytest.fail(f"simulator server exited early: {err}")
            buf += chunk
    return buf.split(b"\n", 1)[0].decode()


class ServerProcess:
    """``python -m simulator`` in a separate process; ``address`` is its first stdout line."""

    def __init__(self, config: Path, mode: str, *extra: str) -> None:
        args = [sys.executable, "-m", "simulator", "--config", str(config)]
        args += ["--pty"] if mode == "pty" else ["--tcp", "0"]
        args += list(extra)
        self.proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE)
        self.address = _readline(self.proc, 20.0)
        self.mode = mode

    def port(self) -> sdk.PortHandler:
        """A stock PortHandler (pty) or the URL subclass (TCP) for this server, not opened."""
        if self.mode == "pty":
            return sdk.PortHandler(self.address)
        return UrlPortHandler(self.address)

    def stop(self, sig: int = signal.SIGTERM) -> int:
        """Send ``sig`` and wait (bounded) for the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            return self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
            raise


def _factory() -> Iterator:
    started: list[ServerProcess] = []

    def start(config: Path, mode: str, *extra: str) -> ServerProcess:
        srv = ServerProcess(config, mode, *extra)
        started.append(srv)
        return srv

    yield start
    for srv in started:
        srv.stop()


@pytest.fixture
def server_factory() -> Iterator:
    """start(config, "pty" | "tcp", *args) -> ServerProcess; all are stopped after the test."""
    yield from _factory()


@pytest.fixture(scope="module")
def module_server_factory() -> Iterator:
    """Like ``server_factory``, the servers live for the whole test module."""
    yield from _factory()
