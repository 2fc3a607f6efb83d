"""Shared fixtures for the simulator tests: buses on a virtual clock, the stock SDK on them,
and simulator server processes (pty / TCP) for end-to-end tests (reading their first line and
opening their ``socket://`` URL with the root conftest's helpers)."""

from __future__ import annotations

import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import dynamixel_sdk as sdk
import pytest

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


class ServerProcess:
    """``python -m simulator`` in a separate process; ``address`` is its first stdout line.

    ``helpers`` holds the root conftest's ``first_line``, ``url_port_handler`` and
    ``stop_process``.
    """

    def __init__(self, config: Path, mode: str, *extra: str, helpers: dict[str, Any]) -> None:
        args = [sys.executable, "-m", "simulator", "--config", str(config)]
        args += ["--pty"] if mode == "pty" else ["--tcp", "0"]
        args += list(extra)
        self.proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE)
        assert self.proc.stdout is not None
        self.address = helpers["first_line"](self.proc.stdout, 20.0, self.proc)
        self.mode = mode
        self._url_port = helpers["url_port_handler"]
        self._stop = helpers["stop_process"]

    def port(self) -> sdk.PortHandler:
        """A stock PortHandler (pty) or the URL subclass (TCP) for this server, not opened."""
        if self.mode == "pty":
            return sdk.PortHandler(self.address)
        return self._url_port(self.address)

    def stop(self, sig: int = signal.SIGTERM) -> int:
        """Send ``sig`` and wait (bounded) for the exit status."""
        return self._stop(self.proc, sig)


def _factory(helpers: dict[str, Any]) -> Iterator:
    started: list[ServerProcess] = []

    def start(config: Path, mode: str, *extra: str) -> ServerProcess:
        srv = ServerProcess(config, mode, *extra, helpers=helpers)
        started.append(srv)
        return srv

    yield start
    for srv in started:
        srv.stop()


@pytest.fixture
def server_factory(first_line, url_port_handler, stop_process) -> Iterator:
    """start(config, "pty" | "tcp", *args) -> ServerProcess; all are stopped after the test."""
    yield from _factory({"first_line": first_line, "url_port_handler": url_port_handler,
                         "stop_process": stop_process})


@pytest.fixture(scope="module")
def module_server_factory(first_line, url_port_handler, stop_process) -> Iterator:
    """Like ``server_factory``, the servers live for the whole test module."""
    yield from _factory({"first_line": first_line, "url_port_handler": url_port_handler,
                         "stop_process": stop_process})
