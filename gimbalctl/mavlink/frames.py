"""MAVLink's frames <-> gimbalctl's frames: the one place where axes change sign.

MAVLink's quaternions are (w, x, y, z); its vehicle frame is FRD (x forward, y right, z down:
positive pitch looks up, positive yaw turns right) and its earth frame NED. gimbalctl's frame is
REP 103 (x forward, y left, z up: positive pitch looks down, positive yaw turns left), and the
earth frame that matches NED is NWU (x north, y west, z up). The two are related by the 180°
rotation C about x: R_mav = C · R_ours · C. For a quaternion (x, y, z, w) that conjugation
flips the y and z components; for an angular velocity vector it flips y and z; for a ZYX
(yaw, pitch, roll) triple it flips yaw and pitch, roll keeps its sign.

Owns :func:`from_mavlink_q`, :func:`to_mavlink_q`, :func:`rate_from_mavlink`,
:func:`rate_to_mavlink`, :func:`ypr_to_mavlink`. Imports only numpy and the rotation maths;
nothing else in ``gimbalctl/mavlink/`` converts frames.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gimbalctl.errors import InputError
from gimbalctl.rotation.arrays import FloatArray
from gimbalctl.rotation.quaternion import Quaternion, wrap_trusted

__all__ = [
    "NORM_TOL",
    "from_mavlink_q",
    "is_nan_quaternion",
    "rate_from_mavlink",
    "rate_to_mavlink",
    "to_mavlink_q",
    "ypr_to_mavlink",
]

NORM_TOL = 0.1  # a MAVLink quaternion whose norm is further than this from 1 is refused


def is_nan_quaternion(wxyz: Sequence[float]) -> bool:
    """True when a MAVLink quaternion field means "ignore": any NaN, or all zero (no rotation
    can be read from it)."""
    values = [float(c) for c in wxyz]
    return any(math.isnan(c) for c in values) or not any(values)


def from_mavlink_q(wxyz: Sequence[float]) -> Quaternion:
    """A MAVLink (w, x, y, z) quaternion in FRD/NED as gimbalctl's Quaternion (REP 103/NWU).

    Normalised; raises InputError on a non-finite quaternion or one whose norm is not within
    :data:`NORM_TOL` of 1 (not an attitude: a corrupt or mis-scaled field). Check
    :func:`is_nan_quaternion` first.
    """
    w, x, y, z = (float(c) for c in wxyz)
    norm = math.sqrt(w * w + x * x + y * y + z * z)  # inf for a huge one, NaN for a NaN
    if not abs(norm - 1.0) <= NORM_TOL:
        raise InputError(f"MAVLink quaternion {(w, x, y, z)!r}: norm {norm:.6g} is not 1")
    # checked finite and near unit above: normalised here without the general constructor's
    # validation, a tenth of its time on every setpoint (FRD -> FLU: y and z change sign)
    return wrap_trusted(np.array([x / norm, -y / norm, -z / norm, w / norm]))


def to_mavlink_q(q: Quaternion) -> tuple[float, float, float, float]:
    """gimbalctl's Quaternion (REP 103/NWU) as MAVLink's (w, x, y, z) in FRD/NED, w >= 0."""
    x, y, z, w = (float(c) for c in q.as_xyzw())
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    return (w, x, -y, -z)


def rate_from_mavlink(xyz: Sequence[float]) -> FloatArray:
    """An FRD angular velocity (rad/s) as REP 103 (rad/s); NaN components stay NaN."""
    x, y, z = (float(c) for c in xyz)  # conjugation by C = diag(1, -1, -1)
    return np.array([x, -y, -z])


def rate_to_mavlink(omega: Sequence[float] | FloatArray) -> tuple[float, float, float]:
    """A REP 103 angular velocity (rad/s) as FRD (rad/s)."""
    x, y, z = (float(c) for c in omega)
    return (x, -y, -z)


def ypr_to_mavlink(yaw: float, pitch: float, roll: float) -> tuple[float, float, float]:
    """ZYX angles (rad) of REP 103 as ZYX angles of FRD (rad): yaw and pitch change sign."""
    return (-yaw, -pitch, roll)
