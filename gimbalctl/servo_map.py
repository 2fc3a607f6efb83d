"""Joint angles <-> servo ticks for the gimbal's servos, vectorised over whole trajectories.

tick = zero_tick + direction · angle · ticks_per_turn / 2π, per joint (its servo's model gives
ticks per turn). The tick range of each servo is its joint's angle range mapped through this
formula and rounded to the nearest tick like every goal, so an angle on a limit has its tick
(the range is also written to the servo's position limits at connect, as a hardware
backstop). A continuous (slip-ring) joint's servo runs in Extended Position Mode: its range is
±1,048,575 ticks (±256 turns), whatever the joint's angle keys say. A tick outside the range
is a :class:`~gimbalctl.errors.LimitError` naming the joint and the sample; nothing is clamped.

Owns :class:`ServoMap`. Imports the servo models (ticks per turn, tick range), the config's
:class:`~gimbalctl.formats.config.JointConfig` and the error tree; must not import the bus,
planning, the controller, ``Gimbal``, the CLI or the simulator.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gimbalctl.dynamixel.models import EXTENDED_TICK_LIMIT, ServoModel, get_model
from gimbalctl.errors import LimitError
from gimbalctl.formats.config import JointConfig

__all__ = ["ServoMap"]


@dataclass(frozen=True)
class ServoMap:
    """The servos of the joints, in joint order (base to camera).

    Attributes: ``names`` (joint names), ``models``, ``zero_tick``, ``direction`` (+1/-1),
    ``tick_min``/``tick_max`` (inclusive, ticks) — each an array with one entry per joint.
    """

    names: tuple[str, ...]
    models: tuple[ServoModel, ...]
    zero_tick: NDArray[np.int64]
    direction: NDArray[np.int64]
    tick_min: NDArray[np.int64]
    tick_max: NDArray[np.int64]

    @classmethod
    def from_joints(cls, joints: Sequence[JointConfig]) -> ServoMap:
        """Build the map from validated joint configs (their angle range gives the tick range).

        Raises :class:`LimitError` when a joint's range does not fit its servo's ticks.
        """
        models = tuple(get_model(j.model) for j in joints)
        lows, highs = [], []
        for j, m in zip(joints, models, strict=True):
            if j.continuous:  # Extended Position Mode: the servo's whole multi-turn range
                if not m.has("operating_mode"):
                    raise LimitError(
                        f"continuous = true needs a servo with Extended Position Mode "
                        f"(X series); {m.name} has none",
                        joint=j.name,
                    )
                lows.append(-EXTENDED_TICK_LIMIT)
                highs.append(EXTENDED_TICK_LIMIT)
                continue
            ends = [
                j.zero_tick + j.direction * a * m.ticks_per_rad for a in (j.min_angle, j.max_angle)
            ]
            # rounded as to_ticks rounds: every angle of the range, its ends too, has its tick
            lo, hi = int(np.rint(min(ends))), int(np.rint(max(ends)))
            if lo < m.tick_min or hi > m.tick_max:
                raise LimitError(
                    f"angle range [{np.degrees(j.min_angle):.1f}, {np.degrees(j.max_angle):.1f}]"
                    f" deg maps to ticks [{lo}, {hi}], outside {m.name}'s "
                    f"[{m.tick_min}, {m.tick_max}] (zero_tick {j.zero_tick})",
                    joint=j.name,
                )
            lows.append(lo)
            highs.append(hi)
        return cls(
            names=tuple(j.name for j in joints),
            models=models,
            zero_tick=np.array([j.zero_tick for j in joints], dtype=np.int64),
            direction=np.array([j.direction for j in joints], dtype=np.int64),
            tick_min=np.array(lows, dtype=np.int64),
            tick_max=np.array(highs, dtype=np.int64),
        )

    @cached_property
    def ticks_per_rad(self) -> NDArray[np.float64]:
        """Ticks per radian of each joint's servo (built once, read-only)."""
        array = np.array([m.ticks_per_rad for m in self.models])
        array.flags.writeable = False
        return array

    def to_ticks(self, joints: ArrayLike) -> NDArray[np.int64]:
        """Joint angles (rad), shape (..., n_joints), to ticks (int64, same shape).

        Raises :class:`LimitError` naming the joint, the sample and the numbers for the first
        tick outside its servo's range.
        """
        angles = np.asarray(joints, dtype=np.float64)
        columns = [
            model.to_ticks(
                angles[..., k],
                self.zero_tick[k],
                self.direction[k],
                tick_min=self.tick_min[k],
                tick_max=self.tick_max[k],
                what=self.names[k],
            )
            for k, model in enumerate(self.models)
        ]
        return np.stack(columns, axis=-1)

    def to_rad(self, ticks: ArrayLike) -> NDArray[np.float64]:
        """Ticks, shape (..., n_joints), to joint angles (rad)."""
        t = np.asarray(ticks, dtype=np.float64)
        return (t - self.zero_tick) * self.direction / self.ticks_per_rad
