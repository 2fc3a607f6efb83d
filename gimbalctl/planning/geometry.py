"""Gimbal geometry: the axis chain and each joint's limits (pure data, validated once).

A gimbal is three revolute joints whose axes are the axes of an Euler sequence (SciPy strings:
upper case intrinsic, lower case extrinsic; all 12 sequences). The **joint angle is the Euler
angle** of that axis: joint ``i`` holds angle ``i`` of ``sequence``, so the camera attitude is
``Rotation.from_euler(sequence, joints)``. For an intrinsic sequence the joints run from the base
to the camera (default ``"ZYX"``: yaw, pitch, roll, R = Rz(yaw)·Ry(pitch)·Rx(roll)); for an
extrinsic one joint 0 is the camera-side axis and joint 2 the base axis.

Servo zero tick and direction are the servo layer's business (tick = zero_tick + direction ·
angle · 4096/2π); they are not part of the geometry, so the kinematic zero is the servo's zero
tick and positive angles follow the right-hand rule about each axis.

Units: radians, rad/s and rad/s² (a config file's degrees are converted by
:mod:`gimbalctl.formats.config`; :func:`gimbalctl.gimbal.geometry_from_config` builds the
geometry from it).

Owns :class:`Joint` and :class:`GimbalGeometry` (data, validated once). Imports only the error
tree and the rotation maths' sequence list and array aliases; must not import the other
planning modules (they all import this one) nor anything outside ``rotation/`` and
``planning/``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np

from gimbalctl.errors import InputError
from gimbalctl.rotation.arrays import FloatArray
from gimbalctl.rotation.euler import SEQUENCES

__all__ = ["GimbalGeometry", "Joint"]


DEFAULT_JERK_RAMP_S = 0.1
"""Without ``max_jerk_deg_s3`` a joint's jerk limit is its acceleration limit over this time, s."""


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class Joint:
    """One revolute joint.

    Parameters
    ----------
    name : str
        Name used in messages, e.g. ``"yaw"``.
    max_speed : float
        Speed limit, rad/s (> 0).
    max_accel : float
        Acceleration limit, rad/s² (> 0).
    max_jerk : float or None
        Jerk limit, rad/s³ (> 0), or None when the config sets none (then planned moves are
        not jerk-limited and live modes use :attr:`jerk_limit`, the default).
    min_angle, max_angle : float
        Angle range, rad (min < max). Ignored (treated as unbounded) when ``continuous``.
    continuous : bool
        The joint turns without limit (slip ring); any 2πk turn of it is admissible.
    """

    name: str
    max_speed: float
    max_accel: float
    min_angle: float = -math.pi
    max_angle: float = math.pi
    continuous: bool = False
    max_jerk: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InputError(f"joint name: expected a non-empty string, got {self.name!r}")
        for label in ("max_speed", "max_accel"):
            value = getattr(self, label)
            if not _finite(value) or value <= 0:
                raise InputError(
                    f"joint {self.name!r}: {label} must be a finite number > 0, got {value!r}"
                )
        if self.max_jerk is not None and (not _finite(self.max_jerk) or self.max_jerk <= 0):
            raise InputError(
                f"joint {self.name!r}: max_jerk must be a finite number > 0 or None, "
                f"got {self.max_jerk!r}"
            )
        for label in ("min_angle", "max_angle"):
            value = getattr(self, label)
            if not _finite(value):
                raise InputError(
                    f"joint {self.name!r}: {label} must be a finite number (rad), got {value!r}"
                )
        if not self.min_angle < self.max_angle:
            raise InputError(
                f"joint {self.name!r}: min_angle {self.min_angle!r} rad must be < max_angle "
                f"{self.max_angle!r} rad"
            )
        if not isinstance(self.continuous, bool):
            raise InputError(
                f"joint {self.name!r}: continuous must be True or False, got {self.continuous!r}"
            )

    @property
    def jerk_limit(self) -> float:
        """The jerk limit the live modes honour, rad/s³: ``max_jerk`` when configured, else
        ``max_accel / DEFAULT_JERK_RAMP_S`` (full acceleration is reached in 0.1 s)."""
        if self.max_jerk is not None:
            return self.max_jerk
        return self.max_accel / DEFAULT_JERK_RAMP_S

    @property
    def lower(self) -> float:
        """The effective lower angle bound, rad (−inf for a continuous joint)."""
        return -math.inf if self.continuous else self.min_angle

    @property
    def upper(self) -> float:
        """The effective upper angle bound, rad (+inf for a continuous joint)."""
        return math.inf if self.continuous else self.max_angle


@dataclass(frozen=True)
class GimbalGeometry:
    """The axis chain and the three joints.

    Parameters
    ----------
    sequence : str
        SciPy Euler sequence of the joint axes, e.g. ``"ZYX"`` (see the module docstring).
    joints : tuple of three :class:`Joint`
        In the order of ``sequence``.
    home : tuple of three floats
        Home joint angles, rad (inside the limits).
    """

    sequence: str
    joints: tuple[Joint, Joint, Joint]
    home: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))

    def __post_init__(self) -> None:
        if self.sequence not in SEQUENCES:
            raise InputError(
                f"sequence {self.sequence!r}: expected one of SciPy's 12 Euler sequences, upper "
                "case intrinsic (e.g. 'ZYX') or lower case extrinsic (e.g. 'xyz')"
            )
        joints = tuple(self.joints)
        if len(joints) != 3 or not all(isinstance(j, Joint) for j in joints):
            raise InputError(f"joints: expected 3 Joint objects, got {self.joints!r}")
        names = [j.name for j in joints]
        if len(set(names)) != 3:
            raise InputError(f"joints: names must be distinct, got {names}")
        object.__setattr__(self, "joints", joints)
        home = tuple(self.home)
        if len(home) != 3 or not all(_finite(h) for h in home):
            raise InputError(f"home: expected 3 finite angles (rad), got {self.home!r}")
        for joint, angle in zip(joints, home, strict=True):
            if not joint.lower <= angle <= joint.upper:
                raise InputError(
                    f"home: joint {joint.name!r} angle {math.degrees(angle):.3f} deg is outside "
                    f"[{math.degrees(joint.min_angle):.3f}, {math.degrees(joint.max_angle):.3f}] "
                    "deg"
                )
        object.__setattr__(self, "home", tuple(float(h) for h in home))

    # --- constructors ------------------------------------------------------------------

    @classmethod
    def from_values(
        cls,
        sequence: str = "ZYX",
        *,
        max_speeds: Sequence[float],
        max_accels: Sequence[float],
        min_angles: Sequence[float] = (-math.pi,) * 3,
        max_angles: Sequence[float] = (math.pi,) * 3,
        continuous: Sequence[bool] = (False, False, False),
        names: Sequence[str] | None = None,
        home: Sequence[float] = (0.0, 0.0, 0.0),
        max_jerks: Sequence[float | None] = (None, None, None),
    ) -> GimbalGeometry:
        """Build a geometry from plain per-joint values (rad, rad/s, rad/s²).

        Parameters
        ----------
        sequence : Euler sequence of the axes.
        max_speeds, max_accels : three limits each, rad/s and rad/s².
        min_angles, max_angles : three angle bounds each, rad.
        continuous : three flags (slip ring).
        names : three names; default ``("joint0", "joint1", "joint2")``.
        home : home joint angles, rad.
        max_jerks : three jerk limits, rad/s³, each None when not configured.
        """
        columns = {
            "max_speeds": max_speeds,
            "max_accels": max_accels,
            "min_angles": min_angles,
            "max_angles": max_angles,
            "continuous": continuous,
            "home": home,
            "max_jerks": max_jerks,
        }
        for label, column in columns.items():
            if len(column) != 3:
                raise InputError(f"{label}: expected 3 values, got {column!r}")
        if names is None:
            names = ("joint0", "joint1", "joint2")
        if len(names) != 3:
            raise InputError(f"names: expected 3 names, got {names!r}")
        joints = tuple(
            Joint(
                name=names[i],
                max_speed=max_speeds[i],
                max_accel=max_accels[i],
                min_angle=min_angles[i],
                max_angle=max_angles[i],
                continuous=continuous[i],
                max_jerk=max_jerks[i],
            )
            for i in range(3)
        )
        return cls(sequence, joints, tuple(home))  # type: ignore[arg-type]

    def without_angle_limits(self) -> GimbalGeometry:
        """The same axes, speed and acceleration limits and names with every joint continuous
        (no angle range): where a joint range blocks a solution, this geometry finds the
        solution it blocks. Made once per geometry (front ends ask for it per setpoint)."""
        return self._free

    @cached_property
    def _free(self) -> GimbalGeometry:
        joints = tuple(replace(j, continuous=True) for j in self.joints)
        return GimbalGeometry(self.sequence, joints, self.home)  # type: ignore[arg-type]

    # --- vector views (read-only arrays, in joint order) -------------------------------

    @cached_property
    def lower(self) -> FloatArray:
        """(3,) lower angle bounds, rad (−inf for continuous joints)."""
        return _frozen([j.lower for j in self.joints])

    @cached_property
    def upper(self) -> FloatArray:
        """(3,) upper angle bounds, rad (+inf for continuous joints)."""
        return _frozen([j.upper for j in self.joints])

    @cached_property
    def max_speeds(self) -> FloatArray:
        """(3,) speed limits, rad/s."""
        return _frozen([j.max_speed for j in self.joints])

    @cached_property
    def max_accels(self) -> FloatArray:
        """(3,) acceleration limits, rad/s²."""
        return _frozen([j.max_accel for j in self.joints])

    @cached_property
    def jerk_limits(self) -> FloatArray:
        """(3,) jerk limits the live modes honour, rad/s³ (see :attr:`Joint.jerk_limit`)."""
        return _frozen([j.jerk_limit for j in self.joints])

    @property
    def jerk_configured(self) -> bool:
        """True when every joint has ``max_jerk`` set: planned moves are then jerk-limited."""
        return all(j.max_jerk is not None for j in self.joints)

    @property
    def names(self) -> tuple[str, str, str]:
        """The joint names in order."""
        return tuple(j.name for j in self.joints)  # type: ignore[return-value]

    @property
    def intrinsic(self) -> bool:
        """True for an intrinsic (upper case) sequence."""
        return self.sequence.isupper()

    @property
    def outer(self) -> int:
        """Index of the base-side joint (0 for intrinsic sequences, 2 for extrinsic)."""
        return 0 if self.intrinsic else 2

    @property
    def inner(self) -> int:
        """Index of the camera-side joint (2 for intrinsic sequences, 0 for extrinsic)."""
        return 2 - self.outer

    @property
    def proper(self) -> bool:
        """True for a proper Euler sequence (first axis = third, e.g. ``"ZXZ"``)."""
        return self.sequence[0] == self.sequence[2]


def _frozen(values: Sequence[float]) -> FloatArray:
    arr = np.array(values, dtype=np.float64)
    arr.flags.writeable = False
    return arr
