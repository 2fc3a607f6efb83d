"""What the gimbal reports: the control cycle's frozen snapshot, and a one-off status read.

Owns :class:`LiveState`, :data:`MODES` and :class:`GimbalStatus` (a one-off status read).
Imports the servo health record and the
:class:`~gimbalctl.rotation.quaternion.Quaternion` type only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gimbalctl.dynamixel.health import ServoHealth
from gimbalctl.rotation.arrays import FloatArray
from gimbalctl.rotation.quaternion import Quaternion

__all__ = ["MODES", "GimbalStatus", "LiveState", "ServoHealth"]

MODES = ("idle", "target", "rate", "stopping", "planned")
"""The control cycle's modes: holding still; going to a target; following a rate; braking to
rest; playing a planned move."""


@dataclass(frozen=True)
class LiveState:
    """A thread-safe snapshot of the live loop after its latest cycle.

    Attributes: ``t`` (the loop clock's time of the cycle, s); ``joints`` ((3,) present joint
    angles read back, rad); ``velocities`` ((3,) commanded joint velocities, rad/s); ``goal``
    ((3,) the joint goals written that cycle, rad); ``orientation`` (the camera orientation of
    the present joints); ``moving`` (the commanded motion has not come to rest, or the servos
    are still outside the position tolerance of the goal); ``mode`` (one of :data:`MODES`);
    ``at_limit`` (per joint: braked or held at its range's end by rate mode); ``health``
    (servo ID -> the latest health read); ``fault`` (the text of the fault that stopped the
    loop, else None); ``cycles`` and ``late_cycles`` (control cycles run since connect, and
    those that started more than one period late).
    """

    t: float
    joints: FloatArray
    velocities: FloatArray
    goal: FloatArray
    orientation: Quaternion
    moving: bool
    mode: str
    at_limit: tuple[bool, bool, bool]
    health: Mapping[int, ServoHealth]
    fault: str | None
    cycles: int = 0
    late_cycles: int = 0


@dataclass(frozen=True)
class GimbalStatus:
    """A snapshot: ``joints`` (rad, joint order), ``quaternion`` (camera, xyzw), ``servos``
    (servo ID -> :class:`~gimbalctl.dynamixel.bus.ServoHealth`), ``names`` (joint names),
    ``torque`` (servo ID -> torque on), ``cycles`` and ``late_cycles`` (control cycles run
    since connect, and those that started more than one period late)."""

    names: tuple[str, ...]
    joints: NDArray[np.float64]
    quaternion: Quaternion
    servos: dict[int, ServoHealth]
    torque: dict[int, bool] = field(default_factory=dict)
    cycles: int = 0
    late_cycles: int = 0

    @property
    def joints_deg(self) -> dict[str, float]:
        """Joint angles in degrees, by joint name."""
        return {n: math.degrees(a) for n, a in zip(self.names, self.joints, strict=True)}

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (degrees, quaternion as x, y, z, w, per-servo data)."""
        return {
            "joints_deg": self.joints_deg,
            "quaternion_xyzw": [float(c) for c in self.quaternion.as_xyzw()],
            "ypr_deg": [float(a) for a in self.quaternion.as_euler("ZYX", degrees=True)],
            "cycles": self.cycles,
            "late_cycles": self.late_cycles,
            "servos": {
                str(sid): {
                    "temperature_c": h.temperature_c,
                    "voltage_v": round(h.voltage_v, 2),
                    "hardware_error": h.hardware_error,
                    "errors": list(h.errors),
                    "torque": self.torque.get(sid),
                }
                for sid, h in self.servos.items()
            },
        }
