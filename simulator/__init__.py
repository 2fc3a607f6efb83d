"""A byte-faithful simulated Dynamixel bus, written from the ROBOTIS e-Manual.

Emulates XM430-W350, XM430-W210, XL430-W250 (Protocol 2.0) and AX-12A (Protocol 1.0) servos
closely enough that the unmodified ``dynamixel-sdk`` cannot tell them from hardware: packets,
CRC, stuffing, status packets and error bits, the control table's access rules, alarms, the Bus
Watchdog, and the servo's own motion profiles, on an injected clock. It does not import gimbalctl.

::

    import simulator
    bus = simulator.SimulatedBus.from_toml("config/sim.toml")  # virtual clock by default
    port = simulator.InProcessPort(bus)      # use wherever a dynamixel_sdk.PortHandler goes
    bus.servo(1).present_position            # direct access for tests
    bus.faults.drop_reply(nth=2)             # fault injection
    bus.recorder.goals                       # every Goal Position written, with time

Separate process: ``python -m simulator --config FILE --pty`` (or ``--tcp PORT``), which is
:func:`main`; ``gimbalctl sim`` calls it too.

Owns: the package's public names (this list is the API; everything else is internal) and
:func:`main`. Must not import gimbalctl, nor anything at import time that serving needs
(argparse, sockets, the pty server): :func:`main` loads those when it is called.
"""

from simulator.bus import SimulatedBus
from simulator.clock import VirtualClock, WallClock
from simulator.errors import SimulatorConfigError, SimulatorError
from simulator.faults import FaultRule, Faults
from simulator.models import MODELS, Item, ServoModel
from simulator.port import InProcessPort
from simulator.recorder import GoalRecord, InstructionRecord, Recorder
from simulator.servo import EmulatedServo

__all__ = [
    "MODELS",
    "EmulatedServo",
    "FaultRule",
    "Faults",
    "GoalRecord",
    "InProcessPort",
    "InstructionRecord",
    "Item",
    "Recorder",
    "ServoModel",
    "SimulatedBus",
    "SimulatorConfigError",
    "SimulatorError",
    "VirtualClock",
    "WallClock",
    "main",
]


def main(argv: list[str] | None = None, *, signal_status: bool = False) -> int:
    """``python -m simulator --config FILE (--pty | --tcp PORT) [--events] [--no-wire-timing]``:
    serve the bus ``FILE`` describes until SIGINT or SIGTERM (see :mod:`simulator.cli`).

    ``argv`` defaults to ``sys.argv[1:]``. Returns the exit status: 0 when stopped (with
    ``signal_status``, 128 + the signal's number: 130 for SIGINT, 143 for SIGTERM), 2 for a bad
    config or port; a usage error raises ``SystemExit(2)``.
    """
    from simulator.cli import run  # the server's modules load only when a bus is served

    return run(argv, signal_status=signal_status)
