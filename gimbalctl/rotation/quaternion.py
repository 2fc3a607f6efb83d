"""The :class:`Quaternion` type: one rotation or a stack of N, stored (x, y, z, w).

Conventions (docs/conventions.md, stated once here)
-----------------------------------------
====================  =============================================================================
array order           ``(x, y, z, w)``, scalar last (lecture, SciPy, ROS). Other orders only by
                      name: :meth:`Quaternion.from_wxyz`, :meth:`Quaternion.as_wxyz`
product               Hamilton (i² = j² = k² = ijk = −1, ij = k); ``p * q`` applies q first, then p,
                      like ``P @ Q``; ``(p * q).as_matrix() == p.as_matrix() @ q.as_matrix()``
rotating a vector     active, v' = q v q*; ``q.rotate(v) == q.as_matrix() @ v``
sign                  q and −q are the same rotation; the stored sign is kept as given (no
                      canonicalisation); ``isclose``/``angle_to`` are sign-blind, slerp takes the
                      shortest arc; :meth:`Quaternion.canonical` gives w >= 0
norm                  constructors normalise (``normalize=False`` keeps a general quaternion for
                      algebra; rotation methods then use q/|q|). At CLI/config edges use
                      :meth:`Quaternion.from_user`, which warns :class:`NonUnitQuaternionWarning`
                      when | |q| − 1 | > 1e-3 (usually a typo or the wrong component order)
Euler angles          SciPy's strings, upper case intrinsic (``"ZYX"``:
                      R = Rz(yaw)·Ry(pitch)·Rx(roll)), lower case extrinsic; all 12 sequences;
                      see :mod:`gimbalctl.rotation.euler` for gimbal lock (angles always rebuild the
                      rotation; degeneracy is a flag, not a warning)
units                 radians; ``degrees=True`` only at the edges
matrices              ``from_matrix`` accepts max|MᵀM − I| <= 1e-6 (``atol``) and det > 0,
                      else raises
====================  =============================================================================

Bad input (NaN, inf, zero norm, wrong shape, a non-rotation matrix, an unknown Euler sequence)
raises :class:`gimbalctl.errors.InputError` (a ``ValueError``) naming the value and what was
expected. Array-level kernels for hot paths are in :mod:`gimbalctl.rotation.kernels`.

Owns :class:`Quaternion`. Imports the rotation kernels, :mod:`.euler` and :mod:`.validate`;
must not import :mod:`.slerp`, ``planning/`` or anything above the rotation maths.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from typing import Any, ClassVar, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gimbalctl.errors import DegenerateEulerWarning, InputError, NonUnitQuaternionWarning
from gimbalctl.rotation import kernels as qk
from gimbalctl.rotation.arrays import FloatArray
from gimbalctl.rotation.euler import DEGENERATE_EULER_TOL, euler_to_quat_one, parse_seq
from gimbalctl.rotation.validate import (
    fmt,
    matrix_array,
    quat_array,
    safe_norm,
    stack_array,
    unit_rows,
)

__all__ = ["NON_UNIT_WARN_TOL", "Quaternion", "unit_array", "wrap_trusted"]

#: | |q| − 1 | above which :meth:`Quaternion.from_user` warns.
NON_UNIT_WARN_TOL = 1e-3

_UNIT_EXACT = 4.0 * 2.0**-52  # a norm this close to 1 is left alone by the constructors


class Quaternion:
    """One quaternion (array shape (4,)) or a stack of N (shape (N, 4)), components x, y, z, w.

    Construct from components in the order x, y, z, w (scalar last), by position or by name:
    ``Quaternion(0, 0, 0.3826834, 0.9238795)``, ``Quaternion(z=0.3826834, w=0.9238795)`` (each
    a number or a length-N array; a component not given is 0); ``Quaternion()`` is the identity,
    as is :data:`Quaternion.IDENTITY`. Or :meth:`from_xyzw`, :meth:`from_wxyz`,
    :meth:`identity`, :meth:`from_matrix`, :meth:`from_euler`, :meth:`from_axis_angle`,
    :meth:`from_rotvec`, :meth:`from_user`. Quaternions are immutable; every operation returns
    a new one.
    """

    __slots__ = ("_q", "_unit")

    _q: FloatArray
    _unit: bool

    #: The identity rotation (0, 0, 0, 1) (assigned below the class).
    IDENTITY: ClassVar[Quaternion]

    def __init__(
        self,
        x: ArrayLike | None = None,
        y: ArrayLike | None = None,
        z: ArrayLike | None = None,
        w: ArrayLike | None = None,
        *,
        normalize: bool = True,
    ) -> None:
        """Build from components x, y, z, w (dimensionless, scalar last); normalised unless
        ``normalize=False``. With no component given, the identity; else a missing one is 0."""
        if x is None and y is None and z is None and w is None:
            w = 1.0
        x, y, z, w = (0.0 if c is None else c for c in (x, y, z, w))
        try:
            parts = np.broadcast_arrays(*(np.asarray(c, dtype=np.float64) for c in (x, y, z, w)))
        except (TypeError, ValueError) as exc:
            raise InputError(
                f"Quaternion(x={fmt(x)}, y={fmt(y)}, z={fmt(z)}, w={fmt(w)}): expected numbers "
                f"or equal-length 1-D arrays ({exc})"
            ) from None
        if parts[0].ndim > 1:
            raise InputError(
                f"Quaternion(x=, y=, z=, w=): expected numbers or 1-D arrays, got shape "
                f"{parts[0].shape}"
            )
        arr, nrm = quat_array(np.stack(parts, axis=-1), "Quaternion(x=, y=, z=, w=)")
        self._set(arr, nrm, normalize)

    # --- construction ---------------------------------------------------------------------

    def _set(self, arr: FloatArray, nrm: FloatArray, normalize: bool) -> None:
        """Store ``arr`` (owned by this object), normalised unless ``normalize`` is False."""
        off = np.abs(nrm - 1.0) > _UNIT_EXACT
        if normalize and np.any(off):
            # rows already unit to rounding are kept bit-exact (round trips stay exact)
            arr = np.where(off[..., None], unit_rows(arr), arr)
        self._q = arr
        self._q.flags.writeable = False
        self._unit = normalize

    @classmethod
    def _wrap(cls, arr: FloatArray, unit: bool = True) -> Quaternion:
        """Wrap a trusted (4,) or (N, 4) float64 array of unit quaternions without checks.

        For kernels' outputs in hot paths (the planner, kinematics). The array is not copied:
        the Quaternion holds a read-only view, so the caller must not modify ``arr`` later.
        """
        obj = object.__new__(cls)
        obj._q = arr.view()
        obj._q.flags.writeable = False
        obj._unit = unit
        return obj

    @classmethod
    def from_xyzw(cls, a: ArrayLike, *, normalize: bool = True) -> Quaternion:
        """From (4,) or (N, 4) components in the order x, y, z, w (scalar last)."""
        arr, nrm = quat_array(a, "Quaternion.from_xyzw")
        obj = object.__new__(cls)
        obj._set(np.array(arr), nrm, normalize)
        return obj

    @classmethod
    def from_wxyz(cls, a: ArrayLike, *, normalize: bool = True) -> Quaternion:
        """From (4,) or (N, 4) components in the order w, x, y, z (scalar first)."""
        arr, nrm = quat_array(a, "Quaternion.from_wxyz")
        obj = object.__new__(cls)
        obj._set(np.roll(arr, -1, axis=-1), nrm, normalize)
        return obj

    @classmethod
    def from_user(
        cls,
        values: ArrayLike,
        *,
        order: str = "xyzw",
        where: str = "quaternion",
        warn_tol: float = NON_UNIT_WARN_TOL,
    ) -> Quaternion:
        """Quaternion typed by a person (CLI flag, config key): validated, normalised, warned.

        Parameters
        ----------
        values : (4,) or (N, 4) components.
        order : ``"xyzw"`` or ``"wxyz"``, the order the values are written in.
        where : where the values came from, e.g. ``"waypoints.toml: waypoint[2].quat_xyzw"``;
            used in the error or warning message.
        warn_tol : a :class:`NonUnitQuaternionWarning` is issued (once per call) when any
            | |q| − 1 | exceeds this (dimensionless).
        """
        if order not in ("xyzw", "wxyz"):
            raise InputError(f"{where}: order {order!r} is not valid: expected 'xyzw' or 'wxyz'")
        arr, nrm = quat_array(values, where)
        off = np.abs(nrm - 1.0)
        if np.any(off > warn_tol):
            index = int(np.argmax(off))
            row = arr if arr.ndim == 1 else arr[index]
            at = "" if arr.ndim == 1 else f" (row {index})"
            warnings.warn(
                f"{where}: quaternion {fmt(row)}{at} has norm {float(np.ravel(nrm)[index]):.6g}, "
                f"not 1 (order {order}); it was normalised. Check for a typo or the wrong "
                "component order.",
                NonUnitQuaternionWarning,
                stacklevel=2,
            )
        if order == "wxyz":
            arr = np.roll(arr, -1, axis=-1)
        obj = object.__new__(cls)
        obj._set(np.array(arr), nrm, True)
        return obj

    @classmethod
    def identity(cls, n: int | None = None) -> Quaternion:
        """The identity (0, 0, 0, 1), or a stack of ``n`` of them."""
        if n is None:
            return cls._wrap(np.array([0.0, 0.0, 0.0, 1.0]))
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 0:
            raise InputError(f"Quaternion.identity: n = {n!r}: expected a count >= 0 or None")
        arr = np.zeros((int(n), 4))
        arr[:, 3] = 1.0
        return cls._wrap(arr)

    @classmethod
    def from_matrix(cls, m: ArrayLike, *, atol: float = 1e-6) -> Quaternion:
        """From rotation matrices (3, 3) or (N, 3, 3) (Shepperd's method).

        Raises InputError unless max|MᵀM − I| <= ``atol`` (dimensionless) and det(M) > 0.
        """
        arr = matrix_array(m, "Quaternion.from_matrix", atol)
        return cls._wrap(qk.from_matrix(arr))

    @classmethod
    def from_euler(cls, seq: str, angles: ArrayLike, degrees: bool = False) -> Quaternion:
        """From Euler angles (3,) or (N, 3) in sequence ``seq`` (rad, or deg if ``degrees``).

        ``seq`` is SciPy's: ``"ZYX"`` intrinsic (R = Rz(a0)·Ry(a1)·Rx(a2)), ``"xyz"`` extrinsic.
        """
        parsed = parse_seq(seq)
        arr = stack_array(angles, f"Quaternion.from_euler({seq!r})", 3, "Euler angles")
        if arr.ndim == 1:  # one orientation: in floats, the same numbers (no array set-up)
            return cls._wrap(np.array(euler_to_quat_one(parsed, arr.tolist(), degrees)))
        return cls._wrap(qk.euler_to_quat(parsed, arr, degrees=degrees))

    @classmethod
    def from_axis_angle(
        cls, axis: ArrayLike, angle: ArrayLike, *, degrees: bool = False
    ) -> Quaternion:
        """Rotation by ``angle`` (rad, or deg) about ``axis`` (3,) or (N, 3), axes normalised."""
        ax = stack_array(axis, "Quaternion.from_axis_angle: axis", 3, "an axis")
        nrm = safe_norm(ax)
        if np.any(nrm == 0.0):
            raise InputError(
                f"Quaternion.from_axis_angle: axis {fmt(ax)} has zero length: expected a "
                "non-zero axis vector"
            )
        ang = np.asarray(angle, dtype=np.float64) if _is_numeric(angle) else None
        if ang is None or ang.ndim > 1 or not np.all(np.isfinite(ang)):
            raise InputError(
                f"Quaternion.from_axis_angle: angle {fmt(angle)}: expected a finite number or a "
                "1-D array of them"
            )
        if ax.ndim == 2 and ang.ndim == 1 and len(ang) != len(ax):
            raise InputError(
                f"Quaternion.from_axis_angle: {len(ax)} axes but {len(ang)} angles: expected "
                "equal counts"
            )
        if degrees:
            ang = np.deg2rad(ang)
        q = qk.from_axis_angle(unit_rows(ax), ang)
        return cls._wrap(q)

    @classmethod
    def from_rotvec(cls, rotvec: ArrayLike) -> Quaternion:
        """From rotation vectors (3,) or (N, 3): axis · angle, rad."""
        arr = stack_array(rotvec, "Quaternion.from_rotvec", 3, "a rotation vector")
        return cls._wrap(qk.from_rotvec(arr))

    # --- outputs --------------------------------------------------------------------------

    def _u(self) -> FloatArray:
        """The unit quaternion array (normalised on the fly if built with normalize=False)."""
        return self._q if self._unit else qk.normalize(self._q)

    def as_xyzw(self) -> FloatArray:
        """Components (4,) or (N, 4) in the order x, y, z, w (a copy)."""
        return self._q.copy()

    def as_wxyz(self) -> FloatArray:
        """Components (4,) or (N, 4) in the order w, x, y, z (a copy)."""
        return np.roll(self._q, 1, axis=-1)

    def as_matrix(self) -> FloatArray:
        """Rotation matrix (3, 3) or (N, 3, 3)."""
        return qk.to_matrix(self._u())

    @overload
    def as_euler(
        self,
        seq: str,
        degrees: bool = ...,
        *,
        return_degenerate: Literal[False] = ...,
        lock_tol: float = ...,
        warn: bool = ...,
    ) -> FloatArray: ...
    @overload
    def as_euler(
        self,
        seq: str,
        degrees: bool = ...,
        *,
        return_degenerate: Literal[True],
        lock_tol: float = ...,
        warn: bool = ...,
    ) -> tuple[FloatArray, bool | NDArray[np.bool_]]: ...

    def as_euler(
        self,
        seq: str,
        degrees: bool = False,
        *,
        return_degenerate: bool = False,
        lock_tol: float = DEGENERATE_EULER_TOL,
        warn: bool = False,
    ) -> FloatArray | tuple[FloatArray, bool | NDArray[np.bool_]]:
        """Euler angles (3,) or (N, 3) in sequence ``seq`` (rad, or deg if ``degrees``).

        The angles always rebuild this rotation to ~1e-15 rad, also at and near gimbal lock.

        Parameters
        ----------
        seq : SciPy-style sequence, e.g. ``"ZYX"`` for (yaw, pitch, roll).
        degrees : return degrees.
        return_degenerate : also return a bool (or (N,) bool array), True where the middle
            angle is within ``lock_tol`` rad of gimbal lock (the first/third split is then
            ill-conditioned; at the lock itself the third angle is 0).
        lock_tol : the lock window (rad), default 1e-7.
        warn : issue one :class:`DegenerateEulerWarning` if any sample is degenerate (for
            edges such as the CLI; hot paths should use ``return_degenerate``).
        """
        parsed = parse_seq(seq)
        need = return_degenerate or warn
        if not need:
            return qk.quat_to_euler(self._u(), parsed, degrees)
        angles, degenerate = qk.quat_to_euler(self._u(), parsed, degrees, lock_tol=lock_tol)
        if warn and np.any(degenerate):
            count = int(np.count_nonzero(degenerate))
            warnings.warn(
                f"as_euler({seq!r}): {count} orientation(s) within {lock_tol:g} rad of gimbal "
                "lock; the split between the first and third angle is a policy (third = 0 "
                "at the lock)",
                DegenerateEulerWarning,
                stacklevel=2,
            )
        if return_degenerate:
            return angles, (bool(degenerate) if degenerate.ndim == 0 else degenerate)
        return angles

    def as_axis_angle(self) -> tuple[FloatArray, float | FloatArray]:
        """(unit axis (3,) or (N, 3), angle in [0, π] rad); axis (1, 0, 0) for the identity."""
        axis, angle = qk.to_axis_angle(self._u())
        return axis, (float(angle) if angle.ndim == 0 else angle)

    def as_rotvec(self) -> FloatArray:
        """Rotation vectors (3,) or (N, 3): axis · angle, angle in [0, π] rad."""
        return qk.to_rotvec(self._u())

    # --- algebra --------------------------------------------------------------------------

    def _pair(self, other: object, op: str) -> tuple[FloatArray, FloatArray]:
        if not isinstance(other, Quaternion):
            raise InputError(f"Quaternion.{op}: expected a Quaternion, got {type(other).__name__}")
        a, b = self._q, other._q
        if a.ndim == 2 and b.ndim == 2 and len(a) != len(b):
            raise InputError(
                f"Quaternion.{op}: stacks of {len(a)} and {len(b)} quaternions: expected equal "
                "lengths, or one single quaternion"
            )
        return a, b

    def __mul__(self, other: object) -> Quaternion:
        """Hamilton product ``self * other``: apply ``other`` first, then ``self``."""
        if not isinstance(other, Quaternion):
            return NotImplemented
        a, b = self._pair(other, "__mul__")
        return Quaternion._wrap(qk.multiply(a, b), self._unit and other._unit)

    def __neg__(self) -> Quaternion:
        """−q: the same rotation, opposite sign."""
        return Quaternion._wrap(-self._q, self._unit)

    def conjugate(self) -> Quaternion:
        """(−x, −y, −z, w)."""
        return Quaternion._wrap(qk.conjugate(self._q), self._unit)

    def inverse(self) -> Quaternion:
        """q⁻¹ = q* / |q|² (the conjugate for unit quaternions)."""
        if self._unit:
            return self.conjugate()
        n2 = np.einsum("...i,...i->...", self._q, self._q)
        return Quaternion._wrap(qk.conjugate(self._q) / n2[..., None], False)

    def norm(self) -> float | FloatArray:
        """|q| (float or (N,) array); 1 to rounding unless built with ``normalize=False``."""
        n = qk.norm(self._q)
        return float(n) if n.ndim == 0 else n

    def normalized(self) -> Quaternion:
        """q / |q|."""
        return Quaternion._wrap(qk.normalize(self._q))

    def canonical(self) -> Quaternion:
        """±q with w >= 0 (same rotation)."""
        return Quaternion._wrap(np.where(self._q[..., 3:4] < 0.0, -self._q, self._q), self._unit)

    def dot(self, other: Quaternion) -> float | FloatArray:
        """4-D dot product (signed; float or (N,) array)."""
        a, b = self._pair(other, "dot")
        d = np.einsum("...i,...i->...", a, b)
        return float(d) if d.ndim == 0 else d

    def rotate(self, v: ArrayLike) -> FloatArray:
        """Rotate vectors: v (3,) or (M, 3) by one quaternion, or (3,) / (N, 3) by N (pairwise)."""
        arr = stack_array(v, "Quaternion.rotate: v", 3, "a vector")
        q = self._u()
        if q.ndim == 2 and arr.ndim == 2 and len(q) != len(arr):
            raise InputError(
                f"Quaternion.rotate: {len(q)} quaternions but {len(arr)} vectors: expected equal "
                "counts, or one of either"
            )
        return qk.rotate(q, arr)

    def apply(self, vectors: ArrayLike, inverse: bool = False) -> FloatArray:
        """Rotate ``vectors`` as SciPy's ``Rotation.apply``: (3,) or (M, 3) by one rotation,
        by N rotations pairwise or one vector by each; ``inverse`` applies the inverse
        rotation(s). Shapes as SciPy returns them: (3,) only for one vector by one rotation."""
        return (self.conjugate() if inverse else self).rotate(vectors)

    def angle_to(self, other: Quaternion) -> float | FloatArray:
        """Rotation angle (rad, [0, π]) between the two orientations, the same for ±q."""
        self._pair(other, "angle_to")
        a = qk.angle_between(self._u(), other._u())
        return float(a) if a.ndim == 0 else a

    def isclose(self, other: Quaternion, atol: float = 1e-12) -> bool | NDArray[np.bool_]:
        """True where the two rotations differ by at most ``atol`` rad (q and −q alike)."""
        a = np.asarray(self.angle_to(other))
        res = a <= atol
        return bool(res) if res.ndim == 0 else res

    # --- container ------------------------------------------------------------------------

    @property
    def single(self) -> bool:
        """True for one quaternion, False for a stack."""
        return self._q.ndim == 1

    def __len__(self) -> int:
        if self._q.ndim == 1:
            raise TypeError("a single Quaternion has no len(); it is not a stack")
        return self._q.shape[0]

    def __getitem__(self, index: Any) -> Quaternion:
        if self._q.ndim == 1:
            raise TypeError("a single Quaternion cannot be indexed; it is not a stack")
        try:
            arr = self._q[index]
        except IndexError as exc:
            raise IndexError(f"Quaternion stack of {len(self._q)}: {exc}") from None
        if arr.ndim != 1 and not (arr.ndim == 2 and arr.shape[-1] == 4):
            raise InputError(f"Quaternion[{index!r}]: the index must select whole quaternions")
        return Quaternion._wrap(arr.copy(), self._unit)

    def __iter__(self) -> Iterator[Quaternion]:
        for i in range(len(self)):
            yield self[i]

    def __repr__(self) -> str:
        q = self._q
        if q.ndim == 1:
            x, y, z, w = (float(c) for c in q)
            return f"Quaternion(x={x!r}, y={y!r}, z={z!r}, w={w!r})"
        body = np.array2string(q, separator=", ", threshold=24, edgeitems=3, precision=17)
        return f"Quaternion.from_xyzw({body})  # {len(q)} quaternions"

    def __reduce__(self) -> tuple[Any, ...]:
        return (Quaternion._wrap, (self._q.copy(), self._unit))


Quaternion.IDENTITY = Quaternion.identity()


def _is_numeric(value: Any) -> bool:
    try:
        np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return True


def wrap_trusted(arr: FloatArray, unit: bool = True) -> Quaternion:
    """A Quaternion holding ``arr`` as it is: no checks, no copy (for the package's kernels).

    Parameters
    ----------
    arr : (4,) or (N, 4) float64 array
        Unit quaternions (x, y, z, w) from a kernel; held as a read-only view, so the caller
        must not modify it later.
    unit : bool
        Whether the rows are unit (False: normalised on use, as ``normalize=False`` does).
    """
    return Quaternion._wrap(arr, unit)


def unit_array(q: Quaternion) -> FloatArray:
    """The (4,) or (N, 4) unit array behind ``q`` (read-only; normalised on the fly if ``q``
    was built with ``normalize=False``), for kernels."""
    return q._u()
