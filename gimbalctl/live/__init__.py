"""Live control: targets and rates followed online, jerk-limited, from any state.

Rooms, in import order: :mod:`.inputs` (orientations, rates and their units, checked at the
call), :mod:`.motion` (Ruckig, one cycle at a time, inside the joint ranges), :mod:`.state`
(the snapshot), :mod:`.loop` (:class:`LiveControl`: the loop that owns the bus) and
:mod:`.handle` (:class:`MoveHandle` of ``Gimbal.move_to(..., wait=False)``).

The wing imports the driver's bus, the servo map, planning (geometry, IK, Jacobian), rotations,
the clock, telemetry and errors; it must not import ``Gimbal``, the controller, the file
formats, the CLI or the simulator.
"""

from gimbalctl.live.handle import MoveHandle
from gimbalctl.live.loop import DEAD_MAN_S, LiveControl
from gimbalctl.live.state import MODES, LiveState

__all__ = ["DEAD_MAN_S", "MODES", "LiveControl", "LiveState", "MoveHandle"]
