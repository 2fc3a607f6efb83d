"""Differential kinematics of the gimbal: the joint axes and the IK Jacobian.

With A(q) the world-frame unit axes of the three joints (:func:`axes`), the camera's world
angular velocity is ω = A(q) q̇. A is singular exactly at gimbal lock; :func:`lock_distance` is
the distance from it (|det A|). :func:`path_derivatives` gives dq/ds and d²q/ds² along a path of
constant ω per unit s (a slerp), for the path grids of :mod:`.arcpath`.

Owns :func:`axes`, :func:`path_derivatives` (and its halves :func:`path_first`,
:func:`path_second`) and :func:`lock_distance`. Imports only numpy, the
array aliases and :mod:`.geometry`; must not import the IK, path, timing or planner modules
nor anything outside ``rotation/`` and ``planning/``.

Units: radians. Arrays: joints (..., 3) in sequence order.
"""

from __future__ import annotations

import numpy as np

from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.rotation.arrays import BoolArray, FloatArray

__all__ = ["axes", "lock_distance", "path_derivatives", "path_first", "path_second"]

_AXIS = {"x": 0, "y": 1, "z": 2}


def axes(geom: GimbalGeometry, joints: FloatArray) -> FloatArray:
    """World-frame unit axes of the three joints at ``joints`` (..., 3): (..., 3, 3), column j
    is joint j's axis, so the camera's world angular velocity is ω = axes @ q̇ (rad/s).

    The base joint's axis is fixed; each later axis is the previous rotations applied to its
    basis vector (elementary rotation matrices, built from cos and sin)."""
    j = np.asarray(joints, dtype=np.float64)
    letters = geom.sequence.lower()
    order = (0, 1, 2) if geom.intrinsic else (2, 1, 0)  # base -> camera
    out = np.empty((*j.shape[:-1], 3, 3))
    rot: FloatArray | None = None
    for pos, idx in enumerate(order):
        axis = _AXIS[letters[idx]]
        if rot is None:
            out[..., :, idx] = 0.0
            out[..., axis, idx] = 1.0
        else:
            out[..., :, idx] = rot[..., :, axis]
        if pos < 2:
            step = _elementary(axis, j[..., idx])
            rot = step if rot is None else rot @ step
    return out


def _elementary(axis: int, angle: FloatArray) -> FloatArray:
    """Rotation matrices (..., 3, 3) about basis axis 0, 1 or 2 by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros((*np.shape(angle), 3, 3))
    i, k = (axis + 1) % 3, (axis + 2) % 3
    m[..., axis, axis] = 1.0
    m[..., i, i] = c
    m[..., k, k] = c
    m[..., i, k] = -s
    m[..., k, i] = s
    return m


def path_derivatives(
    geom: GimbalGeometry, joints: FloatArray, omega: FloatArray, second: bool = True
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """The IK Jacobian along a path whose world angular velocity per unit s is ``omega``.

    With A(q) the joint axes (:func:`axes`), ω = A q' gives q' = A⁻¹ ω, and differentiating
    (ω constant, as on a slerp) q'' = −A⁻¹ (dA/ds) q', where column i of dA/ds is
    Σ_j (a_j × a_i) q'_j over the joints j between the base and joint i.

    Parameters
    ----------
    joints : (M, 3) rad.
    omega : (3,) rad per unit s, world frame.
    second : also compute d²q/ds² (zeros otherwise).

    Returns
    -------
    (dq/ds, d²q/ds², regular) : (M, 3), (M, 3) and a bool mask (M,) of the rows where A is
    invertible (|det A| > 1e-13); the other rows (at gimbal lock) hold zeros.
    """
    a, a_inv, dq, regular = path_first(geom, joints, omega)
    if not second:
        dq[~regular] = 0.0
        return dq, np.zeros_like(dq), regular
    ddq = path_second(geom, a, a_inv, dq)
    dq[~regular] = 0.0
    ddq[~regular] = 0.0
    return dq, ddq, regular


def path_first(
    geom: GimbalGeometry, joints: FloatArray, omega: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
    """The axes A (M, 3, 3), A⁻¹ (M, 3, 3), q' = A⁻¹ ω (M, 3) (garbage where A is singular)
    and the mask (M,) of the regular rows: the first half of :func:`path_derivatives`, row by
    row (a row's numbers do not depend on the other rows)."""
    a = axes(geom, joints)
    # det A as the triple product a0 · (a1 × a2) (LU's det differs by an ulp: only the rows
    # within ~1e-16 of the threshold could tell, and those are differenced as near the lock)
    inverse, regular = _inverse(a)
    dq = inverse @ np.asarray(omega, dtype=np.float64)
    return a, inverse, dq, regular


def path_second(
    geom: GimbalGeometry, a: FloatArray, a_inv: FloatArray, dq: FloatArray
) -> FloatArray:
    """q'' = −A⁻¹ (dA/ds) q' (M, 3) from :func:`path_first`'s A, A⁻¹ and q' (garbage on the
    singular rows), row by row."""
    order = (0, 1, 2) if geom.intrinsic else (2, 1, 0)
    da = np.zeros_like(a)
    for pos, i in enumerate(order):
        for j in order[:pos]:
            da[:, :, i] += _cross(a[:, :, j], a[:, :, i]) * dq[:, j : j + 1]
    rhs = -np.einsum("mij,mj->mi", da, dq)
    return np.einsum("mij,mj->mi", a_inv, rhs)


def _inverse(a: FloatArray) -> tuple[FloatArray, BoolArray]:
    """A⁻¹ (M, 3, 3) of axes stacks (M, 3, 3) by the adjugate: row i of A⁻¹ is
    (a_j × a_k) / det A for the cyclic (i, j, k) of the columns a_0, a_1, a_2, with det A the
    triple product a_0 · (a_1 × a_2); and the mask (M,) of the regular rows, |det A| > 1e-13
    (the identity elsewhere: garbage, but finite). For a 3 x 3 stack, several times faster
    than LU (``numpy.linalg.solve``) and as accurate, its error ~1e-16 / |det A|; rows within
    1e-6 of the lock are differenced, not solved (:mod:`.arcpath`)."""
    c0 = _cross(a[:, :, 1], a[:, :, 2])
    det = a[:, 0, 0] * c0[:, 0] + a[:, 1, 0] * c0[:, 1] + a[:, 2, 0] * c0[:, 2]
    regular = np.abs(det) > 1e-13
    inverse = np.empty_like(a)
    inverse[:, 0] = c0
    inverse[:, 1] = _cross(a[:, :, 2], a[:, :, 0])
    inverse[:, 2] = _cross(a[:, :, 0], a[:, :, 1])
    inverse /= np.where(regular, det, 1.0)[:, None, None]
    inverse[~regular] = np.eye(3)
    return inverse, regular


def _cross(u: FloatArray, v: FloatArray) -> FloatArray:
    """Row-wise u × v of (M, 3) arrays: numpy.cross's products and differences, in the same
    order (so the same numbers), without its axis handling."""
    out = np.empty_like(u)
    out[:, 0] = u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1]
    out[:, 1] = u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2]
    out[:, 2] = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    return out


def lock_distance(geom: GimbalGeometry, joints: FloatArray) -> FloatArray:
    """Distance (rad, to first order) of joints (..., 3) from gimbal lock: |cos| of the middle
    joint (Tait–Bryan, lock at ±90°) or |sin| (proper Euler, lock at 0 and 180°); (...,)."""
    mid = joints[..., 1]
    return np.abs(np.sin(mid) if geom.proper else np.cos(mid))
