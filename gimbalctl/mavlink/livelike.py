"""What the MAVLink device needs of live control: the protocols :class:`LiveLike` (the calls)
and :class:`LiveStateLike` (the state snapshot), met by ``Gimbal.live()`` and by the tests'
fake.

Owns :class:`LiveLike` and :class:`LiveStateLike`. Imports numpy's typing, the servo health
type and the rotation types.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

from numpy.typing import ArrayLike

from gimbalctl.control.state import ServoHealth
from gimbalctl.rotation.arrays import FloatArray
from gimbalctl.rotation.quaternion import Quaternion

__all__ = ["LiveLike", "LiveStateLike"]


class LiveStateLike(Protocol):
    """What the device reads of ``LiveControl.state()`` (see BRIEF's LiveState)."""

    @property
    def joints(self) -> FloatArray: ...  # rad, (3,)
    @property
    def velocities(self) -> FloatArray: ...  # rad/s, (3,)
    @property
    def goal(self) -> FloatArray: ...  # rad, (3,)
    @property
    def orientation(self) -> Quaternion: ...  # measured, relative to the base
    @property
    def at_limit(self) -> tuple[bool, ...]: ...
    @property
    def health(self) -> Mapping[int, ServoHealth]: ...
    @property
    def fault(self) -> str | None: ...


class LiveLike(Protocol):
    """What the device calls of live control (``Gimbal.live()``)."""

    def set_target(self, orientation: Any, *, degrees: bool = False) -> None: ...
    def set_joint_target(self, joints_rad: ArrayLike) -> None: ...
    def set_rate(
        self,
        angular_velocity: ArrayLike,
        *,
        frame: str = "camera",
        degrees: bool = False,
        timeout_s: float | None = None,
    ) -> None: ...
    def stop(self) -> None: ...
    def state(self) -> Any: ...  # a LiveStateLike
    def close(self) -> None: ...
