"""Fixtures for the driver tests: the real simulator on its in-process port (virtual clock)."""

from __future__ import annotations

from pathlib import Path

import pytest
from dynamixel_sdk import PortHandler

import simulator
from gimbalctl.dynamixel.bus import DynamixelBus
from gimbalctl.dynamixel.setup import ServoSetup

ROOT = Path(__file__).resolve().parents[3]
SIM_TOML = ROOT / "config" / "sim.toml"
XM = "XM430-W350"


def empty_bus() -> simulator.SimulatedBus:
    """A simulated bus at 1 Mbps with no servo on it (its one XM430 detached)."""
    sim = simulator.SimulatedBus({200: XM}, baudrate=1_000_000)
    sim.detach(sim.servos[0])
    return sim


def setup_on(sim: simulator.SimulatedBus, port_class: type = simulator.InProcessPort) -> ServoSetup:
    """A ServoSetup on ``sim`` through ``port_class`` (an adapter), 1 ms latency."""
    return ServoSetup(lambda: port_class(sim), latency_ms=1)


@pytest.fixture
def sim() -> simulator.SimulatedBus:
    """Three XM430-W350 (IDs 1, 2, 3) at 1 Mbps on a virtual clock, from config/sim.toml."""
    return simulator.SimulatedBus.from_toml(SIM_TOML)


@pytest.fixture
def make_bus(sim):
    """Factory: a DynamixelBus on ``sim`` (not yet connected); closed after the test."""
    made: list[DynamixelBus] = []

    def make(servos=None, *, bus=None, **kwargs) -> DynamixelBus:
        target = sim if bus is None else bus
        servos = [(1, XM, 1024, 3072), (2, XM, 1024, 3072), (3, XM)] if servos is None else servos
        options = {"latency_ms": 1, "return_delay_us": 0, "watchdog_ms": 100} | kwargs
        dxl = DynamixelBus(simulator.InProcessPort(target), servos, **options)
        made.append(dxl)
        return dxl

    yield make
    for dxl in made:
        dxl.close()


class CapturePort(PortHandler):
    """Records what the stock SDK writes; never opens a device."""

    def __init__(self):
        super().__init__("capture")
        self.written = bytearray()
        self.is_open = True
        self.tx_time_per_byte = 0.01

    def writePort(self, packet):
        self.written += bytes(packet)
        return len(packet)

    def clearPort(self):
        pass

    def readPort(self, length):
        return b""


@pytest.fixture(scope="session")
def capture_port():
    """The class of a port that records what the stock SDK writes (session-scoped, so that
    hypothesis tests may take it): ``port = capture_port()``."""
    return CapturePort
