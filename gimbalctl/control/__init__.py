"""The control wing: the one control cycle of a connected gimbal and what it plays.

Rooms, in import order: :mod:`.settings` (the loop's settings), :mod:`.rates` (joint
rates of a camera rate), :mod:`.motion` (Ruckig, one cycle at a time, inside the joint ranges
and the camera speed cap), :mod:`.join` (entering a planned move mid-motion), :mod:`.report`
(a planned move's report), :mod:`.sources` (the motion sources: planned, target, rate, hold),
:mod:`.guard` (the limit check of online samples), :mod:`.state` (the snapshot),
:mod:`.cycle` (:class:`ControlCycle`: the only code that paces the bus), :mod:`.live`
(:class:`LiveControl`) and :mod:`.handle` (:class:`MoveHandle` of
``Gimbal.move_to(..., wait=False)``).

Orientations and rates as callers give them are checked at the input boundary,
:mod:`gimbalctl.rotation.inputs`. The wing imports the driver's bus, the servo map, planning
(geometry, trajectory, IK, Jacobian, look-at), rotations, the clock, telemetry and errors; it
must not import ``Gimbal``, the file formats, the CLI or the simulator.
"""

from gimbalctl.control.cycle import ControlCycle, PlannedMove
from gimbalctl.control.handle import MoveHandle
from gimbalctl.control.live import DEAD_MAN_S, LiveControl
from gimbalctl.control.report import MoveReport
from gimbalctl.control.settings import LoopSettings
from gimbalctl.control.state import MODES, LiveState

__all__ = [
    "DEAD_MAN_S",
    "MODES",
    "ControlCycle",
    "LiveControl",
    "LiveState",
    "LoopSettings",
    "MoveHandle",
    "MoveReport",
    "PlannedMove",
]
