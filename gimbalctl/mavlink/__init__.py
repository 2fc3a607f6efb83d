"""The MAVLink gimbal device (Gimbal Protocol v2): gimbalctl as the firmware of a Dynamixel
camera gimbal that ArduPilot, PX4 and ground stations drive as a gimbal manager.

- :mod:`.frames` MAVLink's FRD/NED and (w, x, y, z) <-> gimbalctl's REP 103 (the one place);
- :mod:`.setpoint` a setpoint and its lock flags -> reachable joint angles;
- :mod:`.status` failure flags, the reported attitude's frame, information fields;
- :mod:`.messages` the messages sent, from plain values;
- :mod:`.device` the protocol (:class:`GimbalDevice`), on a live control and a clock;
- :mod:`.transport` the pymavlink link and the serving loop.

Use :meth:`gimbalctl.Gimbal.serve_mavlink` (or ``gimbalctl mavlink``) to run it. Imports
nothing of the gimbal façade, the driver's bus or the CLI.
"""

from __future__ import annotations

from gimbalctl.mavlink.device import GimbalDevice, LiveLike, LiveStateLike
from gimbalctl.mavlink.transport import DEFAULT_URL, MavlinkLink, run_device, serve

__all__ = [
    "DEFAULT_URL",
    "GimbalDevice",
    "LiveLike",
    "LiveStateLike",
    "MavlinkLink",
    "run_device",
    "serve",
]
