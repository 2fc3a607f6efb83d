"""The kinematic geometry a validated config describes: the axis chain, every joint's range,
speed, acceleration and jerk limit, and the home pose as joint angles (checked against the
ranges, so a home no joint solution reaches is a ConfigError naming ``gimbal.home_ypr_deg``).
Imports the config, the planning geometry and kinematics, rotation and the error tree."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from gimbalctl.errors import ConfigError, LimitError
from gimbalctl.formats.config import GimbalConfig
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.kinematics import ik
from gimbalctl.rotation.quaternion import Quaternion

__all__ = ["geometry_from_config"]


def geometry_from_config(config: GimbalConfig) -> GimbalGeometry:
    """The kinematic geometry (axis chain, limits, home joints) of a validated config.

    Raises ConfigError naming ``gimbal.home_ypr_deg`` when no joint solution of the home pose
    lies inside the joint ranges."""
    limits = _geometry_without_home(config)
    home = Quaternion.from_euler("ZYX", config.home)
    try:
        home_joints = ik(limits, home, np.zeros(3))
    except LimitError:
        nearest = ik(limits.without_angle_limits(), home, np.zeros(3))
        joint, angle = next(
            (j, a)
            for j, a in zip(limits.joints, nearest, strict=True)
            if not j.lower <= a <= j.upper
        )
        raise ConfigError(
            f"joint {joint.name!r} home {math.degrees(angle):.1f} deg is outside "
            f"[{math.degrees(joint.min_angle):.1f}, {math.degrees(joint.max_angle):.1f}] deg",
            path=config.source,
            key="gimbal.home_ypr_deg",
        ) from None
    yaw, pitch, roll = (float(a) for a in home_joints)
    return replace(limits, home=(yaw, pitch, roll))


def _geometry_without_home(config: GimbalConfig) -> GimbalGeometry:
    joints = config.joints
    return GimbalGeometry.from_values(
        config.sequence,
        max_speeds=[j.max_speed for j in joints],
        max_accels=[j.max_accel for j in joints],
        min_angles=[j.min_angle for j in joints],
        max_angles=[j.max_angle for j in joints],
        continuous=[j.continuous for j in joints],
        names=[j.name for j in joints],
        max_jerks=[j.max_jerk for j in joints],
    )
