"""Typing only: what the parts of :class:`simulator.servo.EmulatedServo` may assume of ``self``.

:class:`ServoState` declares, once, every slot the servo holds (with its type) and the methods
one part calls on another. :mod:`simulator.servo_table`, :mod:`simulator.servo_motion` and
:mod:`simulator.servo_alarms` derive from it for the type checker only (``if TYPE_CHECKING``);
at run time they derive from ``object`` as before, so nothing here changes the servo's layout,
its method resolution order or its speed. Nothing imports this module at run time.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable
from typing import TYPE_CHECKING, Self

if TYPE_CHECKING:
    from simulator.models import Item, ServoModel
    from simulator.profile import Profile

__all__ = ["ServoState"]


class ServoState:
    """The servo as its parts see it: the slots of ``EmulatedServo`` and the cross-part calls."""

    # ------------------------------------------------------------------ identity and settings
    model: ServoModel
    is_x: bool
    goal_limit: str  # "error" or "clamp"
    mem: bytearray
    # called with each accepted Goal Position; a part calling it annotates ``self: Self``
    on_goal: Callable[[Self, int], None] | None
    _on_id_change: Callable[[], None] | None
    _item_at: list[Item | None]
    _valid: bytes
    _starts: bytes
    _ends: bytes
    _dyn_lo: int
    _dyn_hi: int
    _id_addr: int
    _baud_addr: int
    _torque_addr: int
    return_delay_addr: int
    status_level_addr: int
    # ------------------------------------------------------------------ environment
    _temperature: float
    _voltage: float
    _load: float
    _injected_hw: int
    # ------------------------------------------------------------------ state
    t: float
    boot_time: float
    last_heard: float
    hw_error: int
    watchdog_tripped: bool
    watchdog_trip_time: float | None
    registered: tuple[int, bytes] | None
    _backup: bytes | None
    _step_goal: float | None
    # ------------------------------------------------------------------ motion
    _m: float
    _profile: Profile
    _cache_t: float
    _pos: float
    _vel: float
    _done: bool

    # ------------------------------------------------------------------ ControlTable
    @abstractmethod
    def _u(self, addr: int, size: int) -> int: ...
    @abstractmethod
    def _set(self, addr: int, size: int, value: int) -> None: ...

    # ------------------------------------------------------------------ ServoMotion
    @abstractmethod
    def _eval(self) -> None: ...
    @abstractmethod
    def _freeze(self) -> None: ...
    @abstractmethod
    def _torque_off(self) -> None: ...
    @abstractmethod
    def _offset(self) -> int: ...
    @abstractmethod
    def _present_from_phys(self, m: float) -> float: ...
    @abstractmethod
    def _reset_turn(self, *, always: bool = False) -> None: ...
    @abstractmethod
    def present_position_bytes(self) -> bytes: ...
    @abstractmethod
    def write_goal(self, value: int) -> int: ...
    @abstractmethod
    def _mode_reset(self) -> None: ...
    @abstractmethod
    def _goal_position(self, goal_present: int) -> None: ...
    @abstractmethod
    def _goal_velocity(self, goal_vel: int) -> None: ...
    @abstractmethod
    def _ax_move(self) -> None: ...

    # ------------------------------------------------------------------ ServoAlarms
    @abstractmethod
    def _check_alarms(self) -> None: ...
