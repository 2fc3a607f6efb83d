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

import math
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
    one = _look_at_one(target, origin, up)
    if one is not None:
        return wrap_trusted(np.array(one))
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


def _floats3(value: Any) -> tuple[float, float, float] | None:
    """Three finite floats from a (3,) list, tuple or array, else None (the checked path)."""
    if isinstance(value, np.ndarray):
        if value.shape != (3,) or value.dtype.kind not in "fiu":
            return None
        value = value.tolist()
    elif not isinstance(value, list | tuple) or len(value) != 3:
        return None
    try:
        a, b, c = (float(v) for v in value)
    except (TypeError, ValueError):
        return None
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return None
    return a, b, c


def _norm3(a: float, b: float, c: float) -> float:
    """:func:`safe_norm` of one vector in floats (the same operations)."""
    scale = max(abs(a), abs(b), abs(c))
    unit = scale if scale > 0.0 else 1.0
    a, b, c = a / unit, b / unit, c / unit
    return scale * math.sqrt((a * a + c * c) + b * b)  # numpy's einsum sums in this order


def _look_at_one(target: Any, origin: Any, up: Any) -> list[float] | None:
    """:func:`look_at` of one target in floats, the array path's operations (the same numbers
    to an ulp or two: einsum's summation order is its own; pinned by a test), or None for
    anything else: a stack, a bad value, a vertical direction, an overflow (the array path
    handles and names those)."""
    tgt, org, upv = _floats3(target), _floats3(origin), _floats3(up)
    if tgt is None or org is None or upv is None:
        return None
    up_n = _norm3(*upv)
    if not up_n > 0.0:
        return None
    u0, u1, u2 = upv[0] / up_n, upv[1] / up_n, upv[2] / up_n
    d0, d1, d2 = tgt[0] - org[0], tgt[1] - org[1], tgt[2] - org[2]
    dist = _norm3(d0, d1, d2)
    if not (math.isfinite(d0) and math.isfinite(d1) and math.isfinite(d2)) or not dist > 0.0:
        return None
    x0, x1, x2 = d0 / dist, d1 / dist, d2 / dist
    y0, y1, y2 = u1 * x2 - u2 * x1, u2 * x0 - u0 * x2, u0 * x1 - u1 * x0
    ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    if ny < _VERTICAL:
        return None
    y0, y1, y2 = y0 / ny, y1 / ny, y2 / ny
    z0, z1, z2 = x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0
    return qk.from_matrix_one(((x0, y0, z0), (x1, y1, z1), (x2, y2, z2)))
