"""Rate setpoints: one definition of rates in and out, and how long a rate lasts.

**Definition, in and out.** The angular velocities of GIMBAL_DEVICE_SET_ATTITUDE and
GIMBAL_MANAGER_SET_ATTITUDE (x, y, z) and the pitch/yaw rates of GIMBAL_MANAGER_SET_PITCHYAW
and MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW are the time derivatives of the camera's roll, pitch
and yaw: ZYX Euler angles in FRD (positive roll right, pitch up, yaw right), of the attitude in
the frame the message's flags pick. A yaw rate turns about the vertical, a pitch rate tilts
about the camera's own horizontal axis whatever its yaw, a roll rate rolls about the optical
axis. GIMBAL_DEVICE_ATTITUDE_STATUS reports the same three derivatives of the attitude it
reports (NaN for roll and yaw rate within :data:`GIMBAL_LOCK_COS` of pitch ±90°, where they
are undefined), so a rate commanded reads back as itself.

**Duration.** A streamed rate (a message meant to be repeated) lasts its dead-man time after
each message; a one-shot rate (the command, common.xml: "an angular rate only will result in
continuous turning") lasts until another setpoint, a stop, its timeout, or until the system
that commanded it has been silent for the manager timeout. The device picks the durations
(:class:`~gimbalctl.formats.mavlinkconfig.MavlinkConfig`); this module keeps the rate going.

Live control gets the rate as a base-frame angular velocity, re-evaluated every
:data:`RENEW_S` at the present orientation (so a pitch rate keeps tilting about the camera's
axis while it yaws), each with a dead-man of at most :data:`RENEW_TIMEOUT_S`: when the device
stops renewing, live control brakes on its own.

Owns :class:`RateKeeper`, :func:`euler_rates_to_base`, :func:`euler_rates_of`. Imports numpy
and the rotation maths; no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from gimbalctl.clock import Clock
from gimbalctl.rotation.arrays import FloatArray
from gimbalctl.rotation.quaternion import Quaternion

__all__ = [
    "GIMBAL_LOCK_COS",
    "RENEW_S",
    "RENEW_TIMEOUT_S",
    "RateKeeper",
    "euler_rates_of",
    "euler_rates_to_base",
]

RENEW_S = 0.05  # a held rate is re-sent to live control this often, s
RENEW_TIMEOUT_S = 0.3  # the dead-man of each re-sent rate, s
GIMBAL_LOCK_COS = 1e-3  # |cos(pitch)| below this: roll and yaw rates are undefined (NaN)


def euler_rates_to_base(rates_ypr: ArrayLike, orientation: Quaternion) -> FloatArray:
    """The angular velocity (rad/s, REP 103, in the parent frame of ``orientation``) that
    turns the camera's ZYX yaw, pitch and roll at ``rates_ypr`` (rad/s, REP 103 signs).

    ω = ψ̇·z + θ̇·Rz(ψ)·y + φ̇·Rz(ψ)·Ry(θ)·x.
    """
    yaw_rate, pitch_rate, roll_rate = (float(r) for r in np.asarray(rates_ypr, dtype=float))
    yaw, pitch, _ = (float(a) for a in orientation.as_euler("ZYX"))
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    return np.array(
        [
            -pitch_rate * sy + roll_rate * cy * cp,
            pitch_rate * cy + roll_rate * sy * cp,
            yaw_rate - roll_rate * sp,
        ]
    )


def euler_rates_of(omega: ArrayLike, orientation: Quaternion) -> FloatArray:
    """The ZYX (yaw, pitch, roll) rates (rad/s, REP 103 signs) of a camera at ``orientation``
    turning at ``omega`` (rad/s, in the parent frame): the inverse of
    :func:`euler_rates_to_base`. Yaw and roll rate are NaN near pitch ±90°."""
    w = np.asarray(omega, dtype=float)
    yaw, pitch, _ = (float(a) for a in orientation.as_euler("ZYX"))
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    a = cy * w[0] + sy * w[1]  # ω in the yawed frame: x
    b = -sy * w[0] + cy * w[1]  # y: the pitch rate
    c = float(w[2])
    if abs(cp) < GIMBAL_LOCK_COS:
        return np.array([math.nan, b, math.nan])
    roll_rate = a / cp
    return np.array([c + roll_rate * sp, b, roll_rate])


@dataclass
class _Hold:
    rates_ypr: FloatArray  # rad/s, REP 103 (yaw, pitch, roll)
    until: float  # clock time the rate ends, s
    commander: tuple[int, int] | None  # one-shot: ends when this system goes silent
    next_renew: float


class RateKeeper:
    """Keeps one rate setpoint going on live control.

    ``set_rate(omega_base, timeout_s) -> bool`` and ``stop() -> bool`` call live control (False
    when it raised); ``orientation()`` is the camera relative to the base now; ``silent(system)``
    tells whether a commanding (system, component) has gone quiet.
    """

    def __init__(
        self,
        clock: Clock,
        set_rate: Callable[[FloatArray, float], bool],
        stop: Callable[[], bool],
        orientation: Callable[[], Quaternion],
        silent: Callable[[tuple[int, int]], bool],
    ) -> None:
        self.clock, self._set_rate, self._stop = clock, set_rate, stop
        self._orientation, self._silent = orientation, silent
        self.hold: _Hold | None = None

    @property
    def active(self) -> bool:
        """True while a rate is held."""
        return self.hold is not None

    def start(
        self,
        rates_ypr: ArrayLike,
        duration_s: float,
        commander: tuple[int, int] | None = None,
    ) -> bool:
        """Turn at ``rates_ypr`` (rad/s, REP 103 yaw, pitch, roll; NaN counts as 0) for
        ``duration_s`` s (one-shot with ``commander``: also until that system goes silent).
        All zero: stop now. Returns False when live control raised."""
        rates = np.nan_to_num(np.asarray(rates_ypr, dtype=float), nan=0.0)
        if not np.any(rates):
            self.hold = None
            return self._stop()
        now = self.clock.now()
        self.hold = _Hold(rates, now + duration_s, commander, now)
        return self._renew(now)

    def cancel(self) -> None:
        """Forget the held rate (another setpoint took over)."""
        self.hold = None

    def due(self) -> float:
        """Clock time of the next renewal (inf when no rate is held)."""
        return math.inf if self.hold is None else self.hold.next_renew

    def tick(self) -> None:
        """Renew the held rate when due, or end it (brake) when its time is up."""
        hold = self.hold
        now = self.clock.now()
        if hold is None or now < hold.next_renew:
            return
        if now >= hold.until or (hold.commander is not None and self._silent(hold.commander)):
            self.hold = None
            self._stop()
            return
        self._renew(now)

    def _renew(self, now: float) -> bool:
        hold = self.hold
        assert hold is not None
        hold.next_renew = now + RENEW_S
        omega = euler_rates_to_base(hold.rates_ypr, self._orientation())
        timeout = max(1e-3, min(RENEW_TIMEOUT_S, hold.until - now))
        return self._set_rate(omega, timeout)
