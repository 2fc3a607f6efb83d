"""gimbalctl: orientation control for a three-servo Dynamixel camera gimbal.

Conventions (see each module's docstring): quaternions are (x, y, z, w), scalar last; the
product is Hamilton's, ``p * q`` applies q first; Euler sequences are SciPy's strings
(upper case intrinsic); radians and seconds inside, degrees only at the edges.
"""

from __future__ import annotations

from gimbalctl.config import GimbalConfig, load_config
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

_LAZY = {
    "open": "gimbalctl.gimbal",
    "Gimbal": "gimbalctl.gimbal",
    "GimbalStatus": "gimbalctl.gimbal",
    "MoveReport": "gimbalctl.controller",
}


def __getattr__(name: str) -> object:
    """``open``, ``Gimbal``, ... import the driver (dynamixel-sdk, pyserial) on first use only."""
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'gimbalctl' has no attribute {name!r}")


__all__ = [
    "BusError",
    "BusTimeoutError",
    "ConfigError",
    "CorruptReplyError",
    "DegenerateEulerWarning",
    "Gimbal",
    "GimbalConfig",
    "GimbalError",
    "GimbalGeometry",
    "GimbalStatus",
    "InputError",
    "Joint",
    "LimitError",
    "ModelMismatchError",
    "MoveReport",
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
    "load_config",
    "look_at",
    "open",
    "plan",
    "slerp",
    "slerp_chain",
]
