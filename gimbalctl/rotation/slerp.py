"""Shortest-arc slerp on :class:`~gimbalctl.Quaternion` values: one arc, or a chain of waypoints.

slerp(q0, q1, t) = sin((1−t)φ)/sin φ · q0 + sin(tφ)/sin φ · q1, after negating q1 when
q0·q1 < 0 so that the arc is the short one (φ <= π/2 on the 3-sphere, rotation angle <= π).
It is evaluated as cos(tφ)·q0 + sin(tφ)·q⊥ (q⊥ the unit quaternion orthogonal to q0 in their
plane), which is exact for small arcs, with normalised lerp below a half-angle of 1e-6 rad. The
angular speed is constant in t: the rotation angle from q0 grows as 2φ·t.

Inputs are validated here (InputError naming the bad value); the array kernels behind these
functions, for hot paths, are :func:`gimbalctl.rotation.kernels.slerp` and
:func:`gimbalctl.rotation.kernels.slerp_chain`.

Owns :func:`slerp` and :func:`slerp_chain` on Quaternion values. Imports the rotation kernels,
:mod:`.quaternion` and :mod:`.validate`; must not import ``planning/`` or anything above the
rotation maths.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from gimbalctl.errors import InputError
from gimbalctl.rotation import kernels as qk
from gimbalctl.rotation.quaternion import Quaternion, unit_array, wrap_trusted
from gimbalctl.rotation.validate import as_float_array, check_finite, fmt

__all__ = ["slerp", "slerp_chain"]


def _quat(value: Any, name: str) -> Quaternion:
    if isinstance(value, Quaternion):
        return value
    try:
        return Quaternion.from_xyzw(value)
    except InputError as exc:
        raise InputError(f"{name}: {exc}") from None


def _times(value: Any, name: str) -> np.ndarray:
    arr = as_float_array(value, name, "a number or a 1-D array of numbers")
    if arr.ndim > 1:
        raise InputError(f"{name}: expected a number or a 1-D array, got shape {arr.shape}")
    check_finite(arr, name, "value")
    return arr


def slerp(q0: Quaternion | ArrayLike, q1: Quaternion | ArrayLike, t: ArrayLike) -> Quaternion:
    """Shortest-arc spherical linear interpolation from q0 (t = 0) to q1 (t = 1).

    Parameters
    ----------
    q0, q1 : single quaternions, or stacks of N (interpolated pairwise); arrays are read as
        xyzw via :meth:`Quaternion.from_xyzw`.
    t : scalar or 1-D array (dimensionless). With single q0 and q1 and t of length M the
        result is a stack of M; with stacks of N, t must be a scalar or have length N.
        t outside [0, 1] extrapolates along the same great circle.

    Returns
    -------
    Quaternion: single for scalar t and single ends, else a stack. At t = 1 the result is q1
    or −q1 (whichever is nearer q0).
    """
    a, b = _quat(q0, "slerp: q0"), _quat(q1, "slerp: q1")
    ts = _times(t, "slerp: t")
    qa, qb = unit_array(a), unit_array(b)
    sizes = {x.shape[0] for x in (qa, qb) if x.ndim == 2}
    if ts.ndim == 1:
        sizes.add(ts.shape[0])
    if len(sizes) > 1:
        raise InputError(
            f"slerp: q0, q1 and t have lengths {sorted(sizes)}: expected one common length "
            "(or single quaternions / scalar t)"
        )
    return wrap_trusted(qk.slerp(qa, qb, ts))


def slerp_chain(
    waypoints: Quaternion | ArrayLike, t: ArrayLike, times: ArrayLike | None = None
) -> Quaternion:
    """Piecewise shortest-arc slerp through M waypoints at knot ``times``, sampled at ``t``.

    Parameters
    ----------
    waypoints : a stack of M >= 2 quaternions (or an (M, 4) xyzw array).
    t : scalar or 1-D array of sample times, within [times[0], times[-1]] (same unit as times).
    times : (M,) strictly increasing knot times; default 0, 1, ..., M − 1.

    Returns
    -------
    Quaternion (single for scalar t, else a stack). The chain is made sign-continuous first,
    so consecutive samples never jump between q and −q; at a knot the sample is ±waypoint.
    """
    wp = _quat(waypoints, "slerp_chain: waypoints")
    if wp.single or len(wp) < 2:
        raise InputError(
            f"slerp_chain: waypoints {wp!r}: expected a stack of at least 2 quaternions"
        )
    m = len(wp)
    if times is None:
        knots = np.arange(m, dtype=np.float64)
    else:
        knots = _times(times, "slerp_chain: times")
        if knots.shape != (m,):
            raise InputError(
                f"slerp_chain: times {fmt(knots)} has shape {knots.shape}: expected ({m},), one "
                "time per waypoint"
            )
        steps = np.diff(knots)
        if np.any(steps <= 0.0):
            i = int(np.flatnonzero(steps <= 0.0)[0])
            raise InputError(
                f"slerp_chain: times must be strictly increasing, but times[{i}] = "
                f"{knots[i]!r} and times[{i + 1}] = {knots[i + 1]!r}"
            )
    ts = _times(t, "slerp_chain: t")
    return wrap_trusted(qk.slerp_chain(unit_array(wp), ts, knots))
