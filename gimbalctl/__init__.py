"""gimbalctl: orientation control for a three-servo Dynamixel camera gimbal.

Conventions (see each module's docstring): quaternions are (x, y, z, w), scalar last; the
product is Hamilton's, ``p * q`` applies q first; Euler sequences are SciPy's strings
(upper case intrinsic); radians and seconds inside, degrees only at the edges.

Only the error tree is imported eagerly; every other public name is imported on first use
(PEP 562), so ``gimbalctl --help`` does not pay for numpy, the planner or dynamixel-sdk.

Owns the public names (``gimbalctl.X``) and the map from each to the module that defines it.
Must not import the CLI (the CLI imports this package), nor anything eagerly but the errors.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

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

if TYPE_CHECKING:
    from gimbalctl.control import LiveControl, LiveState, MoveHandle, MoveReport
    from gimbalctl.formats.config import GimbalConfig, load_config
    from gimbalctl.gimbal import Gimbal, GimbalStatus, find_config, open, packaged_configs
    from gimbalctl.planning.geometry import GimbalGeometry, Joint
    from gimbalctl.planning.kinematics import fk, ik
    from gimbalctl.planning.lookat import look_at
    from gimbalctl.planning.planner import plan
    from gimbalctl.planning.trajectory import Trajectory
    from gimbalctl.planning.waypoint import Waypoint
    from gimbalctl.recording import (
        ReadInfo,
        Recorder,
        Recording,
        Summariser,
        camera_speed,
        read_recording,
        scan_recording,
        summarise_recording,
    )
    from gimbalctl.rotation.quaternion import Quaternion
    from gimbalctl.rotation.slerp import slerp, slerp_chain

__version__ = "0.1.0"

_LAZY = {
    "GimbalConfig": "gimbalctl.formats.config",
    "load_config": "gimbalctl.formats.config",
    "MoveReport": "gimbalctl.control",
    "GimbalGeometry": "gimbalctl.planning.geometry",
    "Joint": "gimbalctl.planning.geometry",
    "Gimbal": "gimbalctl.gimbal",
    "GimbalStatus": "gimbalctl.gimbal",
    "open": "gimbalctl.gimbal",
    "find_config": "gimbalctl.gimbal",
    "packaged_configs": "gimbalctl.gimbal",
    "LiveControl": "gimbalctl.control",
    "LiveState": "gimbalctl.control",
    "MoveHandle": "gimbalctl.control",
    "fk": "gimbalctl.planning.kinematics",
    "ik": "gimbalctl.planning.kinematics",
    "look_at": "gimbalctl.planning.lookat",
    "Waypoint": "gimbalctl.planning.waypoint",
    "plan": "gimbalctl.planning.planner",
    "Quaternion": "gimbalctl.rotation.quaternion",
    "slerp": "gimbalctl.rotation.slerp",
    "slerp_chain": "gimbalctl.rotation.slerp",
    "Trajectory": "gimbalctl.planning.trajectory",
    "Recorder": "gimbalctl.recording",
    "Recording": "gimbalctl.recording",
    "read_recording": "gimbalctl.recording",
    "camera_speed": "gimbalctl.recording",
    "summarise_recording": "gimbalctl.recording",
    "scan_recording": "gimbalctl.recording",
    "Summariser": "gimbalctl.recording",
    "ReadInfo": "gimbalctl.recording",
}


def __getattr__(name: str) -> object:
    """Import a public name's module on first use."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'gimbalctl' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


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
    "LiveControl",
    "LiveState",
    "ModelMismatchError",
    "MoveHandle",
    "MoveReport",
    "NonUnitQuaternionWarning",
    "PlanError",
    "PortInUseError",
    "Quaternion",
    "ReadInfo",
    "Recorder",
    "Recording",
    "ServoAlarmError",
    "ServoError",
    "ServoStatusError",
    "Summariser",
    "Trajectory",
    "Waypoint",
    "__version__",
    "camera_speed",
    "find_config",
    "fk",
    "ik",
    "load_config",
    "look_at",
    "open",
    "packaged_configs",
    "plan",
    "read_recording",
    "scan_recording",
    "slerp",
    "slerp_chain",
    "summarise_recording",
]
