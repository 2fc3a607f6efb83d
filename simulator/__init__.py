"""A byte-faithful simulated Dynamixel bus, written from the ROBOTIS e-Manual.

Emulates XM430-W350, XL430-W250 (Protocol 2.0) and AX-12A (Protocol 1.0) servos closely enough
that the unmodified ``dynamixel-sdk`` cannot tell them from hardware: packets, CRC, stuffing,
status packets and error bits, the control table's access rules, alarms, the Bus Watchdog, and
the servo's own motion profiles, on an injected clock. It does not import gimbalctl.

::

    import simulator
    bus = simulator.SimulatedBus.from_toml("config/sim.toml")  # virtual clock by default
    port = simulator.InProcessPort(bus)      # use wherever a dynamixel_sdk.PortHandler goes
    bus.servo(1).present_position            # direct access for tests
    bus.faults.drop_reply(nth=2)             # fault injection
    bus.recorder.goals                       # every Goal Position written, with time

Separate process: ``python -m simulator --config FILE --pty`` (or ``--tcp PORT``).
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
]
