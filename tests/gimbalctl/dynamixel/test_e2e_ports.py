"""The driver through a real pty and TCP, served by a separate `python -m simulator` process."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import simulator
from gimbalctl.dynamixel.bus import DynamixelBus
from gimbalctl.dynamixel.ports import SerialPortHandler, open_port
from gimbalctl.errors import BusError, PortInUseError

from .conftest import ROOT, SIM_TOML

pytestmark = pytest.mark.e2e
XM = "XM430-W350"


@pytest.fixture(params=["--pty", "--tcp"])
def served(request, first_line):
    """A separate simulator process on a pty or TCP; yields its port name."""
    args = [sys.executable, "-m", "simulator", "--config", str(SIM_TOML), request.param]
    if request.param == "--tcp":
        args.append("0")
    proc = subprocess.Popen(
        args,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    try:
        yield first_line(proc.stdout, 10.0, proc).strip()
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_connect_stream_and_read_back_over_a_separate_process(served):
    dxl = DynamixelBus(
        served,
        [(i, XM, 1024, 3072) for i in (1, 2, 3)],
        # 16 ms, not 1: a loaded CI machine may not schedule the server within a 4 ms timeout.
        latency_ms=16,
        return_delay_us=0,
        watchdog_ms=100,
    )
    with dxl:
        assert dxl.fast
        goal = np.array([2100, 2000, 2048])
        with dxl.streaming():
            for _ in range(200):  # bounded: the step settles in well under 200 cycles
                dxl.write_goals(goal)
                if np.array_equal(dxl.read_positions(), goal):
                    break
        assert dxl.read_positions().tolist() == goal.tolist()
        health = dxl.read_health()
        assert sorted(health) == [1, 2, 3] and all(h.hardware_error == 0 for h in health.values())
        assert [s.servo_id for s in dxl.scan(ids=[1, 2, 3, 4])] == [1, 2, 3]


def test_second_open_of_a_pty_is_port_in_use():
    master, slave = os.openpty()
    try:
        path = os.ttyname(slave)
        first = open_port(path, 1_000_000, latency_ms=1)
        assert isinstance(first, SerialPortHandler)
        with pytest.raises(PortInUseError, match=path):
            open_port(path, 1_000_000)
        first.closePort()
        open_port(path, 1_000_000).closePort()  # free again once closed
    finally:
        os.close(master)
        os.close(slave)


def test_bad_port_names_raise_our_errors():
    with pytest.raises(BusError, match="no such device"):
        open_port("/dev/does-not-exist-gimbalctl", 1_000_000)


def test_a_simulated_port_at_a_baud_rate_the_sdk_refuses_is_a_bus_error():
    one = {"bus": {"baudrate": 1_000_000, "protocol": 2.0}, "joint": [{"id": 1, "model": XM}]}
    port = simulator.InProcessPort(simulator.SimulatedBus.from_mapping(one))
    with pytest.raises(BusError, match="baud rate 4500000"):
        DynamixelBus(port, [(1, XM)], baudrate=4_500_000).open()


def test_sim_port_from_the_config_mapping():
    import tomllib

    with open(SIM_TOML, "rb") as fh:
        config = tomllib.load(fh)
    port = simulator.InProcessPort(simulator.SimulatedBus.from_mapping(config))
    dxl = DynamixelBus(port, [(1, XM), (2, XM), (3, XM)], latency_ms=1)
    with dxl:
        assert dxl.read_positions().tolist() == [2048, 2048, 2048]
        assert dxl.clock is dxl.port.clock  # the simulator's virtual clock


def test_a_vanished_device_is_a_bus_error_not_a_serial_exception():
    master, slave = os.openpty()
    path = os.ttyname(slave)
    port = open_port(path, 1_000_000, latency_ms=1)
    dxl = DynamixelBus(port, [(1, XM)], latency_ms=1, connect_timeout_s=0.0)
    os.close(master)  # the far end goes away, like an unplugged adapter
    os.close(slave)
    try:
        with pytest.raises(BusError, match=r"port '/dev/pts/\d+': I/O failed"):
            dxl.connect()
    finally:
        dxl.close()
