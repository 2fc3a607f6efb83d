"""The one exception tree of gimbalctl.

Every error gimbalctl raises on purpose is a :class:`GimbalError`; no other module defines
exception classes. Each message names what was wrong and where: the file and key of a bad
config, the waypoint and joint that breaks a limit, the servo ID that did not answer.

::

    GimbalError
    ├── InputError (ValueError)         bad orientation, array shape, NaN, unknown Euler sequence
    ├── UsageError                      a malformed command-line argument (CLI exit code 2)
    ├── ConfigError (ValueError)        bad config or waypoint file: .path, .key
    ├── PlanError (ValueError)          a plan that cannot be built or timed
    │   └── LimitError                  a joint limit (angle, speed, acceleration) would be broken:
    │                                   .joint, .waypoint
    ├── BusError                        the port or the bus failed (open, write, wedged)
    │   ├── PortInUseError              the port is opened by another process
    │   ├── BusTimeoutError             a servo did not answer: .servo_id
    │   └── CorruptReplyError           a reply failed its CRC / framing: .servo_id
    └── ServoError                      a servo answered, but reported a problem: .servo_id
        ├── ServoStatusError            the status packet's error number (Access, Range, ...)
        ├── ServoAlarmError             Hardware Error Status bits (overheat, overload, ...)
        └── ModelMismatchError          the model number is not the configured one

Warnings (not errors): :class:`NonUnitQuaternionWarning`, :class:`DegenerateEulerWarning`.
:class:`Terminated` is a ``KeyboardInterrupt`` the CLI raises on SIGTERM, so that a
terminated move brakes and stops exactly as on Ctrl-C.

Every module may import this one; it imports no other module of gimbalctl (nor anything
heavy), so ``import gimbalctl`` and ``gimbalctl --help`` stay cheap.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "BusError",
    "BusTimeoutError",
    "ConfigError",
    "CorruptReplyError",
    "DegenerateEulerWarning",
    "GimbalError",
    "InputError",
    "LimitError",
    "ModelMismatchError",
    "NonUnitQuaternionWarning",
    "PlanError",
    "PortInUseError",
    "ServoAlarmError",
    "ServoError",
    "ServoStatusError",
    "Terminated",
    "UsageError",
]


class GimbalError(Exception):
    """Root of every error gimbalctl raises on purpose."""


class InputError(GimbalError, ValueError):
    """A value handed to the API is not what was expected (shape, NaN, zero norm, sequence)."""


class UsageError(GimbalError):
    """A command-line argument is malformed (CLI exit code 2)."""


class ConfigError(GimbalError, ValueError):
    """A configuration or waypoint file is invalid.

    Parameters
    ----------
    message : str
        What is wrong and what was expected.
    path : str or None
        The file that holds the bad value.
    key : str or None
        The dotted key of the bad value, e.g. ``joint[1].max_speed_deg_s``.
    """

    def __init__(self, message: str, *, path: str | None = None, key: str | None = None) -> None:
        self.path = path
        self.key = key
        where = ": ".join(part for part in (path, key) if part)
        super().__init__(f"{where}: {message}" if where else message)


class PlanError(GimbalError, ValueError):
    """A plan cannot be built or timed (bad waypoint, impossible duration)."""


class LimitError(PlanError):
    """A joint limit (angle, speed or acceleration) would be broken.

    Parameters
    ----------
    message : str
        The numbers: the value asked for and the limit.
    joint : str or None
        The joint's name, e.g. ``"pitch"``.
    waypoint : int or None
        The index of the waypoint whose segment breaks the limit.
    details : dict or None
        Machine-readable particulars (JSON-able), e.g. of an unreachable target: the angle
        needed (deg), the range (deg) and the nearest reachable joint angles (deg).
    """

    def __init__(
        self,
        message: str,
        *,
        joint: str | None = None,
        waypoint: int | None = None,
        details: dict[str, Any] | None = None,
    ) -> None:
        self.joint = joint
        self.waypoint = waypoint
        self.details = details
        where = []
        if waypoint is not None:
            where.append(f"waypoint {waypoint}")
        if joint is not None:
            where.append(f"joint {joint!r}")
        super().__init__(f"{', '.join(where)}: {message}" if where else message)


class BusError(GimbalError):
    """The port or the bus failed: it could not be opened, written, or read."""


class PortInUseError(BusError):
    """The serial port is held by another process."""


class _ServoScoped:
    """Mixin giving an error a ``servo_id`` that prefixes its message."""

    servo_id: int | None

    @staticmethod
    def _prefix(message: str, servo_id: int | None) -> str:
        return f"servo ID {servo_id}: {message}" if servo_id is not None else message


class BusTimeoutError(BusError, _ServoScoped):
    """A servo did not answer within the packet timeout."""

    def __init__(self, message: str, *, servo_id: int | None = None) -> None:
        self.servo_id = servo_id
        super().__init__(self._prefix(message, servo_id))


class CorruptReplyError(BusError, _ServoScoped):
    """A reply arrived but failed its CRC, checksum or framing."""

    def __init__(self, message: str, *, servo_id: int | None = None) -> None:
        self.servo_id = servo_id
        super().__init__(self._prefix(message, servo_id))


class ServoError(GimbalError, _ServoScoped):
    """A servo answered but reported a problem."""

    def __init__(self, message: str, *, servo_id: int | None = None) -> None:
        self.servo_id = servo_id
        super().__init__(self._prefix(message, servo_id))


class ServoStatusError(ServoError):
    """The status packet carried an error number (Result Fail, Access, Data Range, ...)."""


class ServoAlarmError(ServoError):
    """The servo raised a hardware alarm (Hardware Error Status: overheat, overload, voltage...)."""


class ModelMismatchError(ServoError):
    """The servo's model number differs from the configured model."""


class NonUnitQuaternionWarning(UserWarning):
    """A quaternion given at an edge (CLI, config) was far from unit norm and was normalised."""


class DegenerateEulerWarning(UserWarning):
    """Euler angles were taken at or near gimbal lock; the split of the free angle is a policy."""


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: handled like Ctrl-C (brake, stop, release the port)."""
