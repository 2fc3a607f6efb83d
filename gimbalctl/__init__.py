"""gimbalctl: orientation control for a three-servo Dynamixel camera gimbal.

Conventions (see each module's docstring): quaternions are (x, y, z, w), scalar last; the
product is Hamilton's, ``p * q`` applies q first; Euler sequences are SciPy's strings
(upper case intrinsic); radians and seconds inside, degrees only at the edges.
"""

from __future__ import annotations

from gimbalctl.errors import (
    BusError,
    BusTimeoutError,
    ConfigError,
    CorruptReplyError,
    DegenerateEulerWarning,
    GimbalError,
    InputError,
    LimitError,
    ModelMismatchError,
    NonUnitQuaternionWarning,
    PlanError,
    PortInUseError,
    ServoAlarmError,
    ServoError,
    ServoStatusError,
)
from gimbalctl.geometry import GimbalGeometry, Joint
from gimbalctl.kinematics import fk, ik
from gimbalctl.lookat import look_at
from gimbalctl.planner import Waypoint, plan
from gimbalctl.quaternion import Quaternion
from gimbalctl.slerp import slerp, slerp_chain
from gimbalctl.trajectory import Trajectory

__version__ = "0.1.0"

__all__ = [
    "BusError",
    "BusTimeoutError",
    "ConfigError",
    "CorruptReplyError",
    "DegenerateEulerWarning",
    "GimbalError",
    "GimbalGeometry",
    "InputError",
    "Joint",
    "LimitError",
    "ModelMismatchError",
    "NonUnitQuaternionWarning",
    "PlanError",
    "PortInUseError",
    "Quaternion",
    "ServoAlarmError",
    "ServoError",
    "ServoStatusError",
    "Trajectory",
    "Waypoint",
    "__version__",
    "fk",
    "ik",
    "look_at",
    "plan",
    "slerp",
    "slerp_chain",
]
