"""What the live loop reports: a frozen snapshot of the latest cycle.

Owns :class:`LiveState` and :data:`MODES`. Imports the servo health record and the
:class:`~gimbalctl.rotation.quaternion.Quaternion` type only.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from gimbalctl.dynamixel.health import ServoHealth
from gimbalctl.rotation.arrays import FloatArray
from gimbalctl.rotation.quaternion import Quaternion

__all__ = ["MODES", "LiveState"]

MODES = ("idle", "target", "rate", "stopping")
"""The live loop's modes: holding still; going to a target; following a rate; braking to rest."""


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
    loop, else None).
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
