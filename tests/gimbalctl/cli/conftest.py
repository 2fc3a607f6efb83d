"""Helpers of the CLI tests: run ``gimbalctl`` in-process on the simulator's virtual clock,
check a JSON document against the published schema (``gimbalctl/cli/output.schema.json``),
and, for the end-to-end tests, a ``gimbalctl sim --pty`` process, a host config for it and
reads of its servos with the stock SDK."""

import json
import signal
import subprocess
import sys
from pathlib import Path

import dynamixel_sdk as sdk
import jsonschema
import pytest

import simulator
from gimbalctl.cli import main

ROOT = Path(__file__).resolve().parents[3]
SCHEMA = json.loads((ROOT / "gimbalctl" / "cli" / "output.schema.json").read_text())
SIM = ROOT / "config" / "sim.toml"
PRESENT_POSITION = 132  # XM430-W350 control table (e-Manual)


class Runner:
    """``runner(*argv) -> (code, out, err)``; ``runner.json(*argv) -> (code, doc, err)`` also
    validates the document against the schema."""

    def __init__(self, capsys, clock=None):
        self.capsys = capsys
        self.clock = clock

    def __call__(self, *argv, clock=None):
        code = main(list(argv), clock=clock or self.clock or simulator.VirtualClock())
        out, err = self.capsys.readouterr()
        return code, out, err

    def json(self, *argv, clock=None):
        code, out, err = self(*argv, clock=clock)
        doc = json.loads(out)
        jsonschema.validate(doc, SCHEMA)
        return code, doc, err


def run_cli_process(*argv: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """``python -m gimbalctl *argv`` as a separate process at the repository's root (its own
    built-in simulator state, inherited ``XDG_STATE_HOME``), output captured as text."""
    return subprocess.run(
        [sys.executable, "-m", "gimbalctl", *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture
def gimbalctl():
    """:func:`run_cli_process`: the CLI as a process, for the tests of process behaviour."""
    return run_cli_process


@pytest.fixture
def cli(capsys):
    return Runner(capsys)


@pytest.fixture
def validate():
    return lambda doc: jsonschema.validate(doc, SCHEMA)


@pytest.fixture
def pty_sim(first_line, stop_process):
    """The device path of a ``gimbalctl --config config/sim.toml sim --pty`` process (Ctrl-C at
    the end)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "gimbalctl", "--config", str(SIM), "sim", "--pty"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        yield first_line(proc.stdout, 20.0)
    finally:
        stop_process(proc, signal.SIGINT)


@pytest.fixture
def host_config(tmp_path):
    """config/sim.toml for the client side of a pty: the SDK's default 16 ms latency budget
    (its reply timeouts at 1 ms are too tight on a loaded machine)."""
    path = tmp_path / "host.toml"
    path.write_text(SIM.read_text().replace("latency_timer_ms = 1 ", "latency_timer_ms = 16 "))
    assert "latency_timer_ms = 16" in path.read_text()
    return str(path)


STOCK_LATENCY_MS = 100
"""The stock SDK's LATENCY_TIMER for the truth reads: its reply budget is 2 x this + 2 ms.
The default 16 ms is a USB adapter's; the simulator across a pty is another process, which a
loaded host may not schedule within 34 ms (restored after each test by the root conftest)."""


def read_with_stock_sdk(device, address, tries=3):
    """A 4-byte (Present Position) or 1-byte item of servos 1..3, read with the unmodified SDK
    (each read tried up to ``tries`` times on a timeout, as a driver would)."""
    sdk.port_handler.LATENCY_TIMER = STOCK_LATENCY_MS
    port, handler = sdk.PortHandler(device), sdk.PacketHandler(2.0)
    assert port.openPort() and port.setBaudRate(1_000_000)
    try:
        values = []
        for servo_id in (1, 2, 3):
            read = handler.read4ByteTxRx if address == PRESENT_POSITION else handler.read1ByteTxRx
            for _ in range(tries):
                value, result, error = read(port, servo_id, address)
                if result != sdk.COMM_RX_TIMEOUT:
                    break
            assert result == sdk.COMM_SUCCESS and error == 0, (servo_id, result, error)
            values.append(value)
        return values
    finally:
        port.closePort()


@pytest.fixture
def stock_read():
    """:func:`read_with_stock_sdk`: ``stock_read(device, address) -> [value of ID 1, 2, 3]``."""
    return read_with_stock_sdk


def run_gimbalctl(config, device, *argv, timeout=60.0):
    """``gimbalctl --config CONFIG --port DEVICE ARGV...`` in a separate process; the
    CompletedProcess (text output), within ``timeout`` s."""
    return run_cli_process("--config", config, "--port", device, *argv, timeout=timeout)


@pytest.fixture
def gimbalctl_at():
    """:func:`run_gimbalctl`: ``gimbalctl_at(config, device, *argv, timeout=60.0)``."""
    return run_gimbalctl
