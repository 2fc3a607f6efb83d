"""Euler angles <-> quaternions, all 12 axis sequences, intrinsic and extrinsic (array kernels).

Conventions
-----------
- Sequences are SciPy's strings: three letters from ``xyz``, no letter twice in a row. Upper case
  (``"ZYX"``) is intrinsic (each rotation about the axis of the already rotated frame), lower
  case (``"zyx"``) extrinsic (about the fixed axes). Intrinsic ``"ZYX"`` with angles
  (yaw, pitch, roll) is R = Rz(yaw) · Ry(pitch) · Rx(roll), the gimbal's default and the
  lecture's worked example; extrinsic ``"xyz"`` with angles (roll, pitch, yaw) is the same
  rotation.
- Quaternions are (x, y, z, w), scalar last, unit norm (the kernels do not normalise).
- Angles are radians (``degrees=True`` at the edges only), returned in [−π, π] for the first and
  third angle, the second in [0, π] (proper Euler, e.g. ``"ZXZ"``) or [−π/2, π/2] (Tait–Bryan).

Gimbal lock
-----------
:func:`quat_to_euler` uses the direct quaternion method of Bernardes & Viollet (2022) in complex
form: with z₊ = a + ib and z₋ = c + id built from the quaternion, the middle angle is
2·atan2(|z₋|, |z₊|) and the outer ones are arg(z₊·z̄₋) and arg(z₊·z₋). No angle is ever forced
to zero near the lock, so the angles always rebuild the input rotation to machine precision
(about 1e-15 rad, also 1e-9 rad from the lock). Only where the split is undefined (|z₋| or |z₊|
below 4·2⁻⁵³ of the other, i.e. at the lock to rounding) is the third angle set to 0 and its
share moved into the first, as SciPy does; that choice moves the rotation by < 3e-15 rad.

``degenerate`` (returned on request) marks samples whose middle angle is within ``lock_tol``
(default 1e-7 rad, SciPy's window) of the lock (±π/2 Tait–Bryan, 0 or π proper): there the
split between the first and third angle is ill-conditioned (it moves by ~δ⁻¹ per unit of
rotation), so a caller that needs continuity (the kinematics) must choose it itself. The
kernels never warn; :meth:`gimbalctl.Quaternion.as_euler` can raise one
:class:`~gimbalctl.errors.DegenerateEulerWarning` per call when asked (``warn=True``).

Kernels (plain numpy, any leading shape)
----------------------------------------
``parse_seq(seq) -> EulerSeq``
``euler_to_quat(seq, angles, degrees=False) -> (..., 4)`` from angles (..., 3)
``quat_to_euler(q, seq, degrees=False, lock_tol=None) -> (..., 3)`` or
``(angles, degenerate)`` when ``lock_tol`` is a number.
``euler_to_quat_one(seq, angles, degrees=False) -> (x, y, z, w)``: one orientation in floats,
the same numbers as :func:`euler_to_quat`.
``quat_to_euler_one(q, seq, lock_tol) -> (a1, a2, a3) or None``: one quaternion in Python
floats, the same numbers as :func:`quat_to_euler` (None within ``lock_tol`` of the lock).

Owns the Euler kernels, :data:`SEQUENCES` (the one list of accepted sequence strings) and
:data:`DEGENERATE_EULER_TOL`. Imports only numpy, the error tree and :mod:`.arrays`; must not
import the other rotation modules (they import this one), ``planning/`` or anything above.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import overload

import numpy as np
from numpy.typing import ArrayLike

from gimbalctl.errors import InputError
from gimbalctl.rotation.arrays import BoolArray, FloatArray

__all__ = [
    "DEGENERATE_EULER_TOL",
    "SEQUENCES",
    "EulerSeq",
    "euler_to_quat",
    "euler_to_quat_one",
    "parse_seq",
    "quat_to_euler",
    "quat_to_euler_lock_one",
    "quat_to_euler_one",
]

#: Default window (rad) of the middle angle around gimbal lock inside which an Euler
#: decomposition is reported ``degenerate`` (and :meth:`Quaternion.as_euler` may warn): it bounds
#: where the first/third split is ill-conditioned (SciPy's window). Not the kinematics' window,
#: :data:`gimbalctl.planning.kinematics.IK_LOCK_TOL`.
DEGENERATE_EULER_TOL = 1e-7

#: SciPy's 24 Euler sequence strings: the 12 upper case (intrinsic) ones, ``"XYX"`` ... ``"ZYZ"``,
#: then the same 12 in lower case (extrinsic). The one list of the accepted sequences (gimbal
#: geometry, config files).
SEQUENCES: tuple[str, ...] = tuple(
    a + b + c for a in "XYZ" for b in "XYZ" for c in "XYZ" if a != b and b != c
) + tuple(a + b + c for a in "xyz" for b in "xyz" for c in "xyz" if a != b and b != c)

#: Samples per block: the kernels work through long arrays in blocks of this many so that
#: their temporaries stay in cache (about 2x faster than whole-array numpy at N = 10⁶).
CHUNK = 8192

_UNDEFINED = 4.0 * 2.0**-53  # |z| ratio below which the first/third split is undefined
_AXIS = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class EulerSeq:
    """A parsed Euler sequence.

    Attributes
    ----------
    text : the sequence as given, e.g. ``"ZYX"``.
    axes : axis indices (0 = x, 1 = y, 2 = z) in the order written.
    intrinsic : True for upper case (rotating axes).
    """

    text: str
    axes: tuple[int, int, int]
    intrinsic: bool


@lru_cache(maxsize=64)
def parse_seq(seq: str) -> EulerSeq:
    """Parse a SciPy-style sequence string, or raise InputError naming it."""
    expected = (
        "3 letters from x, y, z, all upper case (intrinsic, e.g. 'ZYX') or all lower case "
        "(extrinsic, e.g. 'xyz'), with no axis twice in a row"
    )
    if not isinstance(seq, str):
        raise InputError(f"Euler sequence {seq!r}: expected a string of {expected}")
    lower = seq.lower()
    if (
        len(seq) != 3
        or any(ch not in _AXIS for ch in lower)
        or not (seq.isupper() or seq.islower())
        or lower[0] == lower[1]
        or lower[1] == lower[2]
    ):
        raise InputError(f"Euler sequence {seq!r} is not valid: expected {expected}")
    axes = (_AXIS[lower[0]], _AXIS[lower[1]], _AXIS[lower[2]])
    return EulerSeq(seq, axes, seq.isupper())


def _seq(seq: str | EulerSeq) -> EulerSeq:
    return seq if isinstance(seq, EulerSeq) else parse_seq(seq)


# --- Euler -> quaternion -------------------------------------------------------------------


def _basis_mul(a: tuple[int, int], b: tuple[int, int]) -> tuple[int, int]:
    """Multiply signed basis elements (sign, index); index 0..2 = i, j, k and 3 = 1."""
    sa, ia = a
    sb, ib = b
    if ia == 3:
        return sa * sb, ib
    if ib == 3:
        return sa * sb, ia
    if ia == ib:
        return -sa * sb, 3
    third = 3 - ia - ib
    cyclic = (ib - ia) % 3 == 1
    return (sa * sb if cyclic else -sa * sb), third


@lru_cache(maxsize=64)
def _compose_plan(axes: tuple[int, int, int]) -> tuple[tuple[tuple[int, int, int, int], ...], ...]:
    """For q = e(axes[0]) ⊗ e(axes[1]) ⊗ e(axes[2]), the terms of each output component.

    Each elementary factor is cᵢ + sᵢ·E(axisᵢ). The result is, for components x, y, z, w, a tuple
    of terms (sign, b1, b2, b3) meaning sign · f1[b1] · f2[b2] · f3[b3] with f[0] = c, f[1] = s.
    """
    terms: list[list[tuple[int, int, int, int]]] = [[], [], [], []]
    for b1 in (0, 1):
        for b2 in (0, 1):
            for b3 in (0, 1):
                elem = (1, 3)
                for bit, axis in zip((b1, b2, b3), axes, strict=True):
                    if bit:
                        elem = _basis_mul(elem, (1, axis))
                sign, comp = elem
                terms[comp].append((sign, b1, b2, b3))
    return tuple(tuple(t) for t in terms)


def euler_to_quat(seq: str | EulerSeq, angles: ArrayLike, degrees: bool = False) -> FloatArray:
    """Quaternions (..., 4) xyzw from Euler angles (..., 3) in sequence ``seq``.

    Parameters
    ----------
    seq : SciPy-style sequence, e.g. ``"ZYX"`` (intrinsic) or ``"xyz"`` (extrinsic).
    angles : (..., 3) angles in the order written in ``seq``; rad (deg if ``degrees``).
    degrees : angles are in degrees.
    """
    parsed = _seq(seq)
    ang = np.asarray(angles, dtype=np.float64)
    lead = ang.shape[:-1]
    flat = ang.reshape(-1, 3)
    out = np.empty((flat.shape[0], 4))
    # intrinsic: q = e(a1) ⊗ e(a2) ⊗ e(a3); extrinsic: q = e(a3) ⊗ e(a2) ⊗ e(a1)
    order = (0, 1, 2) if parsed.intrinsic else (2, 1, 0)
    plan = _compose_plan(tuple(parsed.axes[i] for i in order))
    scale = (np.pi / 720.0) if degrees else 0.25
    for start in range(0, flat.shape[0], CHUNK):
        stop = start + CHUNK
        _e2q_block(flat[start:stop], out[start:stop], order, plan, scale)
    return out.reshape((*lead, 4))


def _e2q_block(
    ang: FloatArray,
    out: FloatArray,
    order: tuple[int, int, int],
    plan: tuple[tuple[tuple[int, int, int, int], ...], ...],
    scale: float,
) -> None:
    """One cache-sized block of :func:`euler_to_quat`, written into ``out``."""
    # Half-angle sine and cosine from tan(θ/4): numpy's tan is SIMD-vectorised and several
    # times faster than sin + cos here; the double-angle identities are exact to ~2 ulp.
    h = np.multiply(ang, scale)
    np.tan(h, out=h)
    h2 = h * h
    r = h2 + 1.0
    np.reciprocal(r, out=r)
    cos = np.subtract(1.0, h2, out=h2)
    cos *= r
    sin = np.multiply(h, 2.0, out=h)
    sin *= r
    f = [(cos[:, i], sin[:, i]) for i in order]
    pair: dict[tuple[int, int], FloatArray] = {}
    for comp, terms in enumerate(plan):
        col = out[:, comp]
        (s1, a1, a2, a3), (s2, c1, c2, c3) = terms
        for key in ((a1, a2), (c1, c2)):
            if key not in pair:
                pair[key] = f[0][key[0]] * f[1][key[1]]
        np.multiply(pair[(a1, a2)], f[2][a3], out=col)
        second = pair[(c1, c2)] * f[2][c3]
        if s1 < 0:
            np.negative(col, out=col)
        if s2 > 0:
            col += second
        else:
            col -= second


@lru_cache(maxsize=64)
def _one_plan(
    seq: str | EulerSeq,
) -> tuple[tuple[int, int, int], tuple[tuple[tuple[int, int, int, int], ...], ...]]:
    """(factor order, :func:`_compose_plan`) of ``seq`` for :func:`euler_to_quat_one`."""
    parsed = _seq(seq)
    order = (0, 1, 2) if parsed.intrinsic else (2, 1, 0)
    return order, _compose_plan(tuple(parsed.axes[i] for i in order))


def euler_to_quat_one(
    seq: str | EulerSeq, angles: Sequence[float], degrees: bool = False
) -> tuple[float, float, float, float]:
    """:func:`euler_to_quat` of one set of 3 finite angles (rad, deg if ``degrees``) in Python
    floats: the same operations in the same order (the same numbers, bit for bit), without
    the array set-up. No validation."""
    order, plan = _one_plan(seq)
    scale = (np.pi / 720.0) if degrees else 0.25
    # numpy's tan (as the array kernel: its SIMD loop may differ from libm's last bit) of the
    # angles times scale (a float product is the same in Python as in np.multiply)
    a0, a1, a2 = angles
    half = np.tan((a0 * scale, a1 * scale, a2 * scale)).tolist()
    f = []
    for i in order:
        h = half[i]
        h2 = h * h
        r = 1.0 / (h2 + 1.0)
        f.append(((1.0 - h2) * r, (h * 2.0) * r))
    out = []
    for (s1, a1, a2, a3), (s2, c1, c2, c3) in plan:
        col = f[0][a1] * f[1][a2] * f[2][a3]
        second = f[0][c1] * f[1][c2] * f[2][c3]
        if s1 < 0:
            col = -col
        out.append(col + second if s2 > 0 else col - second)
    return out[0], out[1], out[2], out[3]


# --- quaternion -> Euler -------------------------------------------------------------------


@lru_cache(maxsize=64)
def _extract_plan(parsed: EulerSeq) -> tuple[int, int, int, int, bool]:
    """(i, j, k, sign, proper) of Bernardes & Viollet for the equivalent extrinsic sequence."""
    i, j, k = parsed.axes[::-1] if parsed.intrinsic else parsed.axes
    proper = i == k
    if proper:
        k = 3 - i - j
    sign = (i - j) * (j - k) * (k - i) // 2
    return i, j, k, sign, proper


def _wrap(a: FloatArray) -> FloatArray:
    """Wrap angles into (−π, π] (inputs within (−3π, 3π])."""
    a = np.where(a > np.pi, a - 2.0 * np.pi, a)
    return np.where(a <= -np.pi, a + 2.0 * np.pi, a)


@overload
def quat_to_euler(
    q: ArrayLike, seq: str | EulerSeq, degrees: bool = ..., lock_tol: None = ...
) -> FloatArray: ...
@overload
def quat_to_euler(
    q: ArrayLike, seq: str | EulerSeq, degrees: bool = ..., *, lock_tol: float
) -> tuple[FloatArray, BoolArray]: ...


def quat_to_euler(
    q: ArrayLike, seq: str | EulerSeq, degrees: bool = False, lock_tol: float | None = None
) -> FloatArray | tuple[FloatArray, BoolArray]:
    """Euler angles (..., 3) of unit quaternions (..., 4) xyzw, in the order written in ``seq``.

    Parameters
    ----------
    q : (..., 4) unit quaternions, xyzw.
    seq : SciPy-style sequence, e.g. ``"ZYX"``.
    degrees : return degrees instead of radians.
    lock_tol : if given (rad), also return a bool mask (...,) of samples whose middle angle is
        within ``lock_tol`` of gimbal lock.

    Returns
    -------
    angles, or (angles, degenerate) when ``lock_tol`` is not None.
    """
    parsed = _seq(seq)
    qa = np.asarray(q, dtype=np.float64)
    lead = qa.shape[:-1]
    flat = qa.reshape(-1, 4)
    n = flat.shape[0]
    out = np.empty((n, 3))
    degenerate = None if lock_tol is None else np.empty(n, dtype=bool)
    tau2 = 0.0 if lock_tol is None else float(np.tan(0.5 * lock_tol)) ** 2  # used with the mask
    plan = _extract_plan(parsed)
    for start in range(0, n, CHUNK):
        stop = start + CHUNK
        deg = None if degenerate is None else degenerate[start:stop]
        _q2e_block(flat[start:stop], out[start:stop], parsed, plan, tau2, deg)
    if degrees:
        np.rad2deg(out, out=out)
    out = out.reshape((*lead, 3))
    if degenerate is None:
        return out
    return out, degenerate.reshape(lead)


def _q2e_block(
    qa: FloatArray,
    out: FloatArray,
    parsed: EulerSeq,
    plan: tuple[int, int, int, int, bool],
    tau2: float,
    degenerate: BoolArray | None,
) -> None:
    """One cache-sized block of :func:`quat_to_euler`, written into ``out`` (and the mask)."""
    i, j, k, sign, proper = plan
    w = qa[:, 3]
    if proper:
        a, b, c = w, qa[:, i], qa[:, j]
        d = qa[:, k] if sign > 0 else -qa[:, k]
    else:
        qi, qj, qk = qa[:, i], qa[:, j], qa[:, k]
        a = w - qj
        c = qj + w
        if sign > 0:
            b = qi + qk
            d = qk - qi
        else:
            b = qi - qk
            d = np.negative(qk) - qi
    # columns of `out` in algorithm order (θ1, θ2, θ3) about (i, j, k) extrinsic
    first, third = (2, 0) if parsed.intrinsic else (0, 2)
    np_sq = a * a
    np_sq += b * b  # |z+|²
    nm_sq = c * c
    nm_sq += d * d  # |z-|²
    mid = out[:, 1]
    np.arctan2(np.sqrt(nm_sq), np.sqrt(np_sq), out=mid)
    mid *= 2.0
    if not proper:
        mid -= np.pi / 2.0
    ac = a * c
    bd = b * d
    bc = b * c
    ad = a * d
    # θ1 = arg(z+ · conj(z-)), θ3 = arg(z+ · z-)
    np.arctan2(bc - ad, ac + bd, out=out[:, first])
    bc += ad
    ac -= bd
    np.arctan2(bc, ac, out=out[:, third])
    if not proper and sign < 0:
        np.negative(out[:, third], out=out[:, third])
    u2 = _UNDEFINED * _UNDEFINED
    undef = (nm_sq <= u2 * np_sq) | (np_sq <= u2 * nm_sq)
    if undef.any():
        flip = not proper and sign < 0
        _fix_undefined(out, undef, (a, b, c, d), nm_sq, np_sq, parsed.intrinsic, flip)
    if degenerate is not None:
        np.less_equal(nm_sq, tau2 * np_sq, out=degenerate)
        degenerate |= np_sq <= tau2 * nm_sq


def _fix_undefined(
    out: FloatArray,
    undef: BoolArray,
    abcd: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    nm_sq: FloatArray,
    np_sq: FloatArray,
    intrinsic: bool,
    flip_third: bool,
) -> None:
    """At the lock itself: third angle (as written) = 0, the first takes the defined combination.

    Where |z₋| ~ 0 only θ₊ = arg z₊ is defined (θ1 + θ3 = 2θ₊); where |z₊| ~ 0 only θ₋
    (θ3 − θ1 = 2θ₋), in the algorithm's extrinsic order.
    """
    a, b, c, d = (x[undef] for x in abcd)
    lock_zero = nm_sq[undef] <= np_sq[undef]
    half_sum = np.arctan2(b, a)
    half_diff = np.arctan2(d, c)
    rows = out[undef]
    if intrinsic:
        # written order is (θ3, θ2, θ1): θ1 (written third) = 0, θ3 takes everything
        val = np.where(lock_zero, 2.0 * half_sum, 2.0 * half_diff)
        rows[:, 0] = _wrap(-val if flip_third else val)
    else:
        rows[:, 0] = _wrap(np.where(lock_zero, 2.0 * half_sum, -2.0 * half_diff))
    rows[:, 2] = 0.0
    out[undef] = rows


def quat_to_euler_one(
    q: Sequence[float], seq: str | EulerSeq, lock_tol: float
) -> tuple[float, float, float] | None:
    """:func:`quat_to_euler` of one unit quaternion (x, y, z, w) in Python floats, rad: the
    same operations in the same order (so the same numbers, bit for bit), without the array
    set-up. None when its middle angle is within ``lock_tol`` (rad) of gimbal lock or the
    split is undefined (see :func:`quat_to_euler_lock_one` for those)."""
    ang, locked, undefined = _q2e_one(q, seq, lock_tol)
    return None if locked or undefined else ang


def quat_to_euler_lock_one(
    q: Sequence[float], seq: str | EulerSeq, lock_tol: float
) -> tuple[tuple[float, float, float], bool]:
    """:func:`quat_to_euler` with ``lock_tol`` of one unit quaternion in Python floats: the
    angles (rad, bit for bit the array kernel's, at the lock too) and whether the middle angle
    is within ``lock_tol`` of gimbal lock."""
    ang, locked, _ = _q2e_one(q, seq, lock_tol)
    return ang, locked


def _q2e_one(
    q: Sequence[float], seq: str | EulerSeq, lock_tol: float
) -> tuple[tuple[float, float, float], bool, bool]:
    """The angles, the lock flag and whether the first/third split is undefined."""
    i, j, k, sign, proper, intrinsic = _one_extract(seq)
    w = q[3]
    if proper:
        a, b, c = w, q[i], q[j]
        d = q[k] if sign > 0 else -q[k]
    else:
        qi, qj, qk = q[i], q[j], q[k]
        a = w - qj
        c = qj + w
        if sign > 0:
            b = qi + qk
            d = qk - qi
        else:
            b = qi - qk
            d = -qk - qi
    np_sq = a * a + b * b
    nm_sq = c * c + d * d
    u2 = _UNDEFINED * _UNDEFINED
    tau2 = _tan_half_sq(lock_tol)
    locked = nm_sq <= tau2 * np_sq or np_sq <= tau2 * nm_sq
    ac, bd, bc, ad = a * c, b * d, b * c, a * d
    # numpy's arctan2 (as the array kernel: its SIMD loops may differ from libm's last bit),
    # element-wise, so the three angles in one call
    mid, first, third = np.arctan2(
        (math.sqrt(nm_sq), bc - ad, bc + ad), (math.sqrt(np_sq), ac + bd, ac - bd)
    ).tolist()
    mid *= 2.0
    if not proper:
        mid -= np.pi / 2.0
    flip = not proper and sign < 0
    if flip:
        third = -third
    # written order: (θ3, θ2, θ1) intrinsic, (θ1, θ2, θ3) extrinsic
    out = [third, mid, first] if intrinsic else [first, mid, third]
    undefined = nm_sq <= u2 * np_sq or np_sq <= u2 * nm_sq
    if undefined:  # as _fix_undefined
        lock_zero = nm_sq <= np_sq
        half_sum, half_diff = np.arctan2((b, d), (a, c)).tolist()
        if intrinsic:
            val = 2.0 * half_sum if lock_zero else 2.0 * half_diff
            out[0] = _wrap_one(-val if flip else val)
        else:
            out[0] = _wrap_one(2.0 * half_sum if lock_zero else -2.0 * half_diff)
        out[2] = 0.0
    return (out[0], out[1], out[2]), locked, undefined


def _wrap_one(a: float) -> float:
    """:func:`_wrap` of one angle."""
    if a > np.pi:
        a = a - 2.0 * np.pi
    if a <= -np.pi:
        a = a + 2.0 * np.pi
    return a


@lru_cache(maxsize=64)
def _one_extract(seq: str | EulerSeq) -> tuple[int, int, int, int, bool, bool]:
    """:func:`_extract_plan` of ``seq`` and whether it is intrinsic."""
    parsed = _seq(seq)
    return (*_extract_plan(parsed), parsed.intrinsic)


@lru_cache(maxsize=16)
def _tan_half_sq(lock_tol: float) -> float:
    """tan(lock_tol / 2)² as :func:`quat_to_euler` computes it (numpy's tan)."""
    return float(np.tan(0.5 * lock_tol)) ** 2
