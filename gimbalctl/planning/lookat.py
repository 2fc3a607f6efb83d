"""Look-at: a target point (or direction) -> the camera orientation that points at it.

The camera's x axis (optical axis) points from ``origin`` toward ``target``; the horizon is kept
level: the camera's y axis is horizontal (perpendicular to ``up``) and its z axis is on the
``up`` side. In the world frame of REP 103 (z up) this is the orientation with yaw and pitch
toward the target and roll = 0 in the default ``"ZYX"`` chain.

When the target is straight above or below the origin (within 1e-9 rad of ``up``) the horizon
is undefined; the camera's y axis is then taken as the world y axis (made perpendicular to the
direction), i.e. the pose yaw 0, pitch ∓90° in ``"ZYX"`` terms, so the result is still defined
and continuous with targets approaching the vertical from the +x side.

Units: any length unit (only directions matter).

Owns :func:`look_at`. Imports only the rotation maths; must not import the other planning
modules nor anything outside ``rotation/`` and ``planning/``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gimbalctl.errors import InputError
from gimbalctl.rotation import kernels as qk
from gimbalctl.rotation.quaternion import Quaternion, wrap_trusted
from gimbalctl.rotation.validate import fmt, safe_norm, stack_array

__all__ = ["look_at"]

_VERTICAL = 1e-9


def look_at(target: Any, origin: Any = (0.0, 0.0, 0.0), up: Any = (0.0, 0.0, 1.0)) -> Quaternion:
    """Orientation (one or a stack) pointing the camera x axis from ``origin`` to ``target``.

    Parameters
    ----------
    target : (3,) or (N, 3) point(s) to look at (a direction when ``origin`` is zero).
    origin : (3,) the camera's position, same unit.
    up : (3,) the world's up direction (the horizon is perpendicular to it), non-zero.

    Raises
    ------
    InputError when the target coincides with the origin, ``up`` is zero, or a value is not
    finite.
    """
    tgt = stack_array(target, "look_at target", 3, "a point (x, y, z)")
    org = stack_array(origin, "look_at origin", 3, "a point (x, y, z)")
    upv = stack_array(up, "look_at up", 3, "a direction (x, y, z)")
    if org.ndim != 1 or upv.ndim != 1:
        raise InputError("look_at: origin and up must each be one vector of shape (3,)")
    up_n = float(safe_norm(upv))
    if up_n == 0.0:
        raise InputError(f"look_at up: {fmt(upv)} has zero length")
    upv = upv / up_n
    with np.errstate(over="ignore"):
        d = np.atleast_2d(tgt - org)
    if not np.all(np.isfinite(d)):
        raise InputError(f"look_at: target {fmt(tgt)} - origin {fmt(org)} overflows")
    dist = safe_norm(d)
    if np.any(dist == 0.0):
        i = int(np.flatnonzero(dist == 0.0)[0])
        where = "" if tgt.ndim == 1 else f" {i}"
        raise InputError(
            f"look_at target{where} {fmt(np.atleast_2d(tgt)[i])} is the origin {fmt(org)}: "
            "no direction"
        )
    x = d / dist[:, None]
    y = np.cross(upv, x)
    ny = np.linalg.norm(y, axis=1)
    vertical = ny < _VERTICAL
    if vertical.any():
        ref = np.array([0.0, 1.0, 0.0])
        if abs(float(ref @ upv)) > 0.9:  # an unusual `up` along world y
            ref = np.array([1.0, 0.0, 0.0])
        yv = ref[None, :] - (x[vertical] @ ref)[:, None] * x[vertical]
        y[vertical] = yv
        ny[vertical] = np.linalg.norm(yv, axis=1)
    y /= ny[:, None]
    z = np.cross(x, y)
    m = np.stack([x, y, z], axis=2)  # columns: camera axes in the world
    q = qk.from_matrix(m)
    return wrap_trusted(q[0] if tgt.ndim == 1 else q)
