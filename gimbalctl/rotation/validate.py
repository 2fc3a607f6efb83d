"""Input checks for the rotation maths: turn array-likes into float64 arrays or raise InputError.

Every function names the argument (``name``) and shows the offending value in its message, so a
bad waypoint can be found from the traceback alone. Kernels in :mod:`.kernels` trust
their input; the :class:`~.quaternion.Quaternion` layer and the public functions call
these checks once, at the boundary.

Owns the input checks. Imports only numpy, the error tree and :mod:`.arrays`; must not import
the other rotation modules (they import this one), ``planning/`` or anything above.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gimbalctl.errors import InputError
from gimbalctl.rotation.arrays import FloatArray

__all__ = [
    "as_float_array",
    "check_finite",
    "fmt",
    "matrix_array",
    "quat_array",
    "stack_array",
]


def fmt(value: Any) -> str:
    """Short printable form of a value for an error message (long arrays are elided)."""
    try:
        arr = np.asarray(value)
        if arr.dtype.kind in "fciub":
            return np.array2string(arr, threshold=12, edgeitems=2, precision=6)
    except Exception:
        pass
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


def as_float_array(value: Any, name: str, expected: str) -> FloatArray:
    """Convert ``value`` to a float64 array or raise InputError naming ``name`` and ``expected``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected {expected}, got {fmt(value)} ({exc})") from None
    return arr


def check_finite(arr: FloatArray, name: str, item: str) -> None:
    """Raise InputError if any entry of ``arr`` is NaN or infinite, naming the first bad row."""
    finite = np.isfinite(arr)
    if finite.all():
        return
    if arr.ndim <= 1:
        raise InputError(f"{name}: {fmt(arr)} is not finite: expected finite numbers")
    rows = ~finite.reshape(arr.shape[0], -1).all(axis=1)
    index = int(np.flatnonzero(rows)[0])
    raise InputError(
        f"{name}: {item} {index} is not finite: {fmt(arr[index])} (expected finite numbers)"
    )


def safe_norm(arr: FloatArray) -> FloatArray:
    """Euclidean norm over the last axis, with the largest component factored out first, so it
    overflows only when the norm itself exceeds the float range (then inf); zero rows give 0."""
    scale = np.abs(arr).max(axis=-1)
    unit = np.where(scale > 0.0, scale, 1.0)
    scaled = arr / unit[..., None]
    with np.errstate(over="ignore"):  # a norm beyond the float range is inf, as documented
        return scale * np.sqrt(np.einsum("...i,...i->...", scaled, scaled))


def unit_rows(arr: FloatArray) -> FloatArray:
    """Rows scaled to unit norm without overflow, even when the norm itself exceeds the float
    range (components near 1.8e308); rows must be non-zero."""
    scale = np.abs(arr).max(axis=-1, keepdims=True)
    scaled = arr / np.where(scale > 0.0, scale, 1.0)
    return scaled / np.sqrt(np.einsum("...i,...i->...", scaled, scaled))[..., None]


def quat_array(value: Any, name: str = "quaternion") -> tuple[FloatArray, FloatArray]:
    """Validate a quaternion (4,) or a stack (N, 4), components (x, y, z, w).

    Returns
    -------
    (array, norm) : the float64 array as given (not normalised) and its norm(s), shape () or (N,).
    """
    expected = "a quaternion (x, y, z, w) of shape (4,) or a stack of shape (N, 4)"
    arr = as_float_array(value, name, expected)
    if arr.ndim not in (1, 2) or arr.shape[-1] != 4:
        raise InputError(f"{name}: expected {expected}, got shape {arr.shape}: {fmt(arr)}")
    check_finite(arr, name, "quaternion")
    norm = safe_norm(arr)
    zero = norm == 0.0
    if zero.any():
        if arr.ndim == 1:
            raise InputError(f"{name}: zero quaternion {fmt(arr)} is not a rotation (norm 0)")
        index = int(np.flatnonzero(zero)[0])
        raise InputError(
            f"{name}: quaternion {index} is zero, {fmt(arr[index])}, and not a rotation (norm 0)"
        )
    return arr, norm


def stack_array(value: Any, name: str, width: int, what: str) -> FloatArray:
    """Validate finite ``(width,)`` or ``(N, width)`` data, e.g. vectors, Euler angles, rotvecs."""
    expected = f"{what} of shape ({width},) or ({'N'}, {width})"
    arr = as_float_array(value, name, expected)
    if arr.ndim not in (1, 2) or arr.shape[-1] != width:
        raise InputError(f"{name}: expected {expected}, got shape {arr.shape}: {fmt(arr)}")
    check_finite(arr, name, "row")
    return arr


def matrix_array(value: Any, name: str = "matrix", atol: float = 1e-6) -> FloatArray:
    """Validate a rotation matrix (3, 3) or a stack (N, 3, 3).

    A matrix is accepted when max |MᵀM − I| <= ``atol`` and det(M) > 0 (so det = +1 within
    the same tolerance); anything else (a reflection, a scaled or sheared matrix) raises.
    """
    expected = "a rotation matrix of shape (3, 3) or a stack of shape (N, 3, 3)"
    arr = as_float_array(value, name, expected)
    if arr.ndim not in (2, 3) or arr.shape[-2:] != (3, 3):
        raise InputError(f"{name}: expected {expected}, got shape {arr.shape}: {fmt(arr)}")
    check_finite(arr, name, "matrix")
    gram = np.einsum("...ki,...kj->...ij", arr, arr)
    gram[..., [0, 1, 2], [0, 1, 2]] -= 1.0
    err = np.abs(gram).reshape(*arr.shape[:-2], 9).max(axis=-1)
    det = np.linalg.det(arr)
    bad = (err > atol) | (det <= 0.0)
    if bad.any():
        if arr.ndim == 2:
            index_txt, m, e, d = "", arr, float(err), float(det)
        else:
            index = int(np.flatnonzero(bad)[0])
            index_txt, m, e, d = f" {index}", arr[index], float(err[index]), float(det[index])
        raise InputError(
            f"{name}: matrix{index_txt} is not a rotation: max|MᵀM − I| = {e:.3g} "
            f"(tolerance {atol:g}), "
            f"det = {d:.6g} (expected +1): {fmt(m)}"
        )
    return arr
