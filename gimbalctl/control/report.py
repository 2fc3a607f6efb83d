"""What one planned move reports, in its report and as telemetry events.

Owns :class:`MoveReport`, :func:`publish_start` and :func:`publish_end`. Imports numpy, the
planned trajectory and telemetry.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gimbalctl.planning.trajectory import Trajectory
from gimbalctl.telemetry import Telemetry

__all__ = ["MoveReport", "publish_end", "publish_start"]


@dataclass
class MoveReport:
    """What happened during one planned move.

    Attributes: ``steps`` (samples streamed), ``planned_duration_s`` and ``elapsed_s`` (s, on
    the cycle's clock), ``late_steps`` (cycles of the move that started more than one period
    late), ``max_tracking_error`` (rad, largest |present - commanded| seen during the move, one
    step behind), ``final_error`` (rad, per joint, at the end), ``health_checks``, ``stopped``
    (the move ended by a stop, a fault or a newer command, not at its goal), ``fault`` (the
    error text, if any), ``replaced_by`` (the mode of the command that replaced the move, e.g.
    ``"target"``, else None), ``joined`` (entered mid-motion through a join, see
    :mod:`gimbalctl.control.join`), ``bus`` (the driver's counters during the move: retries,
    timeouts, corrupt replies, watchdog re-arms), ``torque_switched_on`` (servo IDs whose torque
    was off and was switched on for the move).
    """

    steps: int = 0
    planned_duration_s: float = 0.0
    elapsed_s: float = 0.0
    late_steps: int = 0
    max_tracking_error: float = 0.0
    final_error: list[float] = field(default_factory=list)
    health_checks: int = 0
    stopped: bool = False
    fault: str | None = None
    replaced_by: str | None = None
    joined: bool = False
    bus: dict[str, int] = field(default_factory=dict)
    torque_switched_on: list[int] = field(default_factory=list)


def publish_start(telemetry: Telemetry, traj: Trajectory, now: float, rate_hz: float) -> None:
    """The ``plan`` event (waypoint times and targets) and ``move_start`` of ``traj``, at
    ``now`` s (a cycle at ``rate_hz`` Hz plays it)."""
    index = traj.waypoint
    ends = [*np.flatnonzero(np.diff(index) != 0).tolist(), len(index) - 1]
    telemetry.event(
        now,
        "plan",
        f"{len(traj.t)} samples, {traj.duration:.3f} s, {len(ends)} waypoints",
        duration_s=traj.duration,
        samples=len(traj.t),
        rate_hz=rate_hz,
        waypoint_t=[float(traj.t[i]) for i in ends],
        waypoint_joints=traj.joints[ends].tolist(),
        start_joints=traj.joints[0].tolist(),
    )
    telemetry.event(now, "move_start", f"move of {traj.duration:.3f} s started")


def publish_end(telemetry: Telemetry, report: MoveReport, now: float) -> None:
    """The ``move_end`` event of ``report``, at ``now`` s."""
    outcome = "stopped" if report.stopped else "ended at its goal"
    telemetry.event(
        now,
        "move_end",
        f"move {outcome} after {report.steps} steps ({report.late_steps} late)",
        steps=report.steps,
        late_steps=report.late_steps,
        stopped=report.stopped,
        fault=report.fault,
        max_tracking_error=report.max_tracking_error,
        final_error=list(report.final_error),
    )
