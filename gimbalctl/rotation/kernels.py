"""Array-level quaternion kernels: plain numpy in, plain numpy out, no per-sample Python.

These are the hot-path functions under :class:`gimbalctl.Quaternion`; the planner and the
kinematics call them directly on whole trajectories. They **trust their input**: float arrays of
unit quaternions, finite, right shapes (validation happens once, in the ``Quaternion`` layer or
the public :mod:`.slerp` functions). Every function accepts any leading shape ``...``
and broadcasts like numpy.

Conventions (docs/conventions.md)
-----------------------
====================  =============================================================================
array order           ``(x, y, z, w)``, scalar last, as in the lecture, SciPy and ROS
product               Hamilton, i² = j² = k² = ijk = −1; ``multiply(p, q)`` applies q first, then p
rotating a vector     active: v' = q v q*; ``to_matrix(q) @ v == rotate(q, v)``
sign                  q and −q are one rotation; slerp flips one end so it takes the shortest arc;
                      ``to_rotvec``/``to_axis_angle`` report angles in [0, π]
Euler angles          SciPy's sequence strings, see :mod:`gimbalctl.rotation.euler`
units                 radians
====================  =============================================================================

Kernels
-------
``multiply(p, q)``             Hamilton product (..., 4)
``conjugate(q)``               (−x, −y, −z, w)
``norm(q)``, ``normalize(q)``  Euclidean norm (...,) and q / |q|
``rotate(q, v)``               rotate vectors (..., 3) by unit quaternions
``to_matrix(q)``               (..., 3, 3) rotation matrices (the lecture's formula)
``from_matrix(m)``             unit quaternions from rotation matrices, Shepperd's method
``angle_between(p, q)``        rotation angle (rad, in [0, π]) from p to q, sign-blind
``exp(v)``, ``log(q)``         pure-quaternion exponential (..., 3) -> (..., 4) and its inverse
``from_rotvec(r)``, ``to_rotvec(q)``          rotation vectors (axis · angle, rad)
``from_axis_angle(axis, angle)``, ``to_axis_angle(q)``
``euler_to_quat(seq, angles)``, ``quat_to_euler(q, seq)``  see :mod:`gimbalctl.rotation.euler`
``slerp(q0, q1, t)``           shortest-arc slerp, q0, q1 (..., 4) broadcast against t (...)
``slerp_chain(waypoints, t, times)``   piecewise slerp through waypoints (M, 4) at knots (M,)
``unflip(q)``                  sign-continuous copy of a sequence (M, 4): dot(qᵢ, qᵢ₊₁) >= 0

The one check a kernel makes: ``slerp_chain`` raises InputError for t outside the knots (it
never clamps). Speed: long arrays are processed in blocks of ``CHUNK`` rows so temporaries stay
in cache, and sin/cos pairs come from one SIMD ``tan`` of the half angle (exact to ~2 ulp);
figures against SciPy and numpy-quaternion: ``python tests/bench/rotation.py``.

Owns the array kernels. Imports only numpy, the error tree, :mod:`.arrays` and :mod:`.euler`;
must not import :mod:`.quaternion`, :mod:`.slerp` (they import this one), ``planning/`` or
anything above the rotation maths (no buses, files or CLI).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from gimbalctl.errors import InputError
from gimbalctl.rotation.arrays import FloatArray
from gimbalctl.rotation.euler import CHUNK, euler_to_quat, quat_to_euler

__all__ = [
    "NLERP_ANGLE",
    "angle_between",
    "conjugate",
    "euler_to_quat",
    "exp",
    "from_axis_angle",
    "from_matrix",
    "from_matrix_one",
    "from_rotvec",
    "log",
    "multiply",
    "norm",
    "normalize",
    "quat_to_euler",
    "rotate",
    "slerp",
    "slerp_chain",
    "to_axis_angle",
    "to_matrix",
    "to_rotvec",
    "unflip",
]

#: Arc half-angle (rad, on the unit 3-sphere) below which slerp uses normalised lerp; the two
#: differ there by < 1e-19 rad.
NLERP_ANGLE = 1e-6

_CONJ = np.array([-1.0, -1.0, -1.0, 1.0])


def _f(a: ArrayLike) -> FloatArray:
    return np.asarray(a, dtype=np.float64)


def _rowwise(
    block: Callable[..., None],
    out_tail: tuple[int, ...],
    *args: tuple[ArrayLike, tuple[int, ...]],
) -> FloatArray:
    """Broadcast inputs over their leading shape and run ``block(out, *inputs)`` on row blocks.

    ``args`` are (array, trailing shape) pairs, e.g. (q, (4,)). Blocks of :data:`CHUNK` rows
    keep the temporaries in cache, which is about 2x faster than whole-array numpy at 10⁶.
    """
    arrs = [_f(a) for a, _ in args]
    if all(a.shape == t for a, (_, t) in zip(arrs, args, strict=True)):
        # one row each (one quaternion): the same block, without the broadcasting set-up
        one = np.empty((1, *out_tail))
        block(one, *(a[None] for a in arrs))
        return one.reshape(out_tail)
    tails = [tail for _, tail in args]
    pairs = list(zip(arrs, tails, strict=True))
    lead = np.broadcast_shapes(*(a.shape[: a.ndim - len(t)] for a, t in pairs))
    n = int(np.prod(lead, dtype=np.int64))
    flats = [np.broadcast_to(a, lead + t).reshape((n, *t)) for a, t in pairs]
    out = np.empty((n, *out_tail))
    for start in range(0, n, CHUNK):
        stop = start + CHUNK
        block(out[start:stop], *(f[start:stop] for f in flats))
    return out.reshape(lead + out_tail)


def multiply(p: ArrayLike, q: ArrayLike) -> FloatArray:
    """Hamilton product p q (apply q first, then p): (pw·qv + qw·pv + pv × qv, pw·qw − pv·qv)."""
    return _rowwise(_multiply_block, (4,), (p, (4,)), (q, (4,)))


def _multiply_block(out: FloatArray, p: FloatArray, q: FloatArray) -> None:
    px, py, pz, pw = p.T
    qx, qy, qz, qw = q.T
    out[:, 0] = pw * qx + px * qw + py * qz - pz * qy
    out[:, 1] = pw * qy + py * qw + pz * qx - px * qz
    out[:, 2] = pw * qz + pz * qw + px * qy - py * qx
    out[:, 3] = pw * qw - px * qx - py * qy - pz * qz


def conjugate(q: ArrayLike) -> FloatArray:
    """Conjugate (−x, −y, −z, w); the inverse of a unit quaternion."""
    return _f(q) * _CONJ


def norm(q: ArrayLike) -> FloatArray:
    """Euclidean norm over the last axis, shape (...)."""
    q = _f(q)
    return np.sqrt(np.einsum("...i,...i->...", q, q))


def normalize(q: ArrayLike) -> FloatArray:
    """q / |q| (q must be non-zero)."""
    q = _f(q)
    return q / norm(q)[..., None]


def rotate(q: ArrayLike, v: ArrayLike) -> FloatArray:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4): v' = q v q*.

    Uses v' = v + w·t + u × t with u the vector part and t = 2 u × v (15 multiplies).
    """
    return _rowwise(_rotate_block, (3,), (q, (4,)), (v, (3,)))


def _rotate_block(out: FloatArray, q: FloatArray, v: FloatArray) -> None:
    ux, uy, uz, w = q.T
    vx, vy, vz = v.T
    tx = uy * vz - uz * vy
    ty = uz * vx - ux * vz
    tz = ux * vy - uy * vx
    tx += tx
    ty += ty
    tz += tz
    out[:, 0] = vx + w * tx + (uy * tz - uz * ty)
    out[:, 1] = vy + w * ty + (uz * tx - ux * tz)
    out[:, 2] = vz + w * tz + (ux * ty - uy * tx)


def to_matrix(q: ArrayLike) -> FloatArray:
    """Rotation matrices (..., 3, 3) of unit quaternions (the lecture's formula)."""
    return _rowwise(_matrix_block, (3, 3), (q, (4,)))


def _matrix_block(m: FloatArray, q: FloatArray) -> None:
    x, y, z, w = q.T
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m[:, 0, 0] = 1.0 - 2.0 * (yy + zz)
    m[:, 0, 1] = 2.0 * (xy - wz)
    m[:, 0, 2] = 2.0 * (xz + wy)
    m[:, 1, 0] = 2.0 * (xy + wz)
    m[:, 1, 1] = 1.0 - 2.0 * (xx + zz)
    m[:, 1, 2] = 2.0 * (yz - wx)
    m[:, 2, 0] = 2.0 * (xz - wy)
    m[:, 2, 1] = 2.0 * (yz + wx)
    m[:, 2, 2] = 1.0 - 2.0 * (xx + yy)


def from_matrix(m: ArrayLike) -> FloatArray:
    """Unit quaternions (..., 4) from rotation matrices (..., 3, 3), Shepperd's method.

    For each matrix the largest of 4w², 4x², 4y², 4z² (from the trace and the diagonal) is
    found first and the other components come from off-diagonal sums divided by it, so nothing
    divides by ~0 near 180°. The result has that largest component positive.
    """
    return _rowwise(_from_matrix_block, (4,), (m, (3, 3)))


def _from_matrix_block(out: FloatArray, m: FloatArray) -> None:
    d0, d1, d2 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    tr = d0 + d1 + d2
    # which of 4x², 4y², 4z², 4w² (∝ d0, d1, d2, tr) is largest; ties go to the earlier one
    is_y = d1 > d0
    best = np.maximum(d0, d1)
    is_z = d2 > best
    is_w = tr > np.maximum(best, d2)
    s_xy = m[:, 0, 1] + m[:, 1, 0]
    s_xz = m[:, 0, 2] + m[:, 2, 0]
    s_yz = m[:, 1, 2] + m[:, 2, 1]
    d_x = m[:, 2, 1] - m[:, 1, 2]
    d_y = m[:, 0, 2] - m[:, 2, 0]
    d_z = m[:, 1, 0] - m[:, 0, 1]
    one_m_tr = 1.0 - tr
    # cand[c] is 4·(component c)·q when component c (x, y, z, w) is the largest
    cand = (
        (one_m_tr + 2.0 * d0, s_xy, s_xz, d_x),
        (s_xy, one_m_tr + 2.0 * d1, s_yz, d_y),
        (s_xz, s_yz, one_m_tr + 2.0 * d2, d_z),
        (d_x, d_y, d_z, 1.0 + tr),
    )
    for comp in range(4):
        v = np.where(is_y, cand[1][comp], cand[0][comp])
        v = np.where(is_z, cand[2][comp], v)
        out[:, comp] = np.where(is_w, cand[3][comp], v)
    out /= np.sqrt(np.einsum("ij,ij->i", out, out))[:, None]


def from_matrix_one(m: tuple[tuple[float, float, float], ...]) -> list[float]:
    """:func:`from_matrix` of one rotation matrix (rows of floats) in Python floats: the same
    operations (to an ulp: the norm's summation order is einsum's own; pinned by a test),
    without the array set-up."""
    (d0, m01, m02), (m10, d1, m12), (m20, m21, d2) = m
    tr = d0 + d1 + d2
    is_y = d1 > d0
    best = max(d0, d1)
    is_z = d2 > best
    is_w = tr > max(best, d2)
    s_xy, s_xz, s_yz = m01 + m10, m02 + m20, m12 + m21
    d_x, d_y, d_z = m21 - m12, m02 - m20, m10 - m01
    one_m_tr = 1.0 - tr
    if is_w:
        out = [d_x, d_y, d_z, 1.0 + tr]
    elif is_z:
        out = [s_xz, s_yz, one_m_tr + 2.0 * d2, d_z]
    elif is_y:
        out = [s_xy, one_m_tr + 2.0 * d1, s_yz, d_y]
    else:
        out = [one_m_tr + 2.0 * d0, s_xy, s_xz, d_x]
    a, b, c, d = out
    n = math.sqrt((a * a + c * c) + (b * b + d * d))  # the order numpy's einsum sums in here
    return [a / n, b / n, c / n, d / n]


def angle_between(p: ArrayLike, q: ArrayLike) -> FloatArray:
    """Rotation angle (rad, [0, π]) taking unit p to unit q, the same for ±p and ±q.

    4·atan2(min(|p−q|, |p+q|), max(...)): accurate near 0 and near π, unlike 2·acos|p·q|.
    """
    return _rowwise(_angle_block, (), (p, (4,)), (q, (4,)))


def _angle_block(out: FloatArray, p: FloatArray, q: FloatArray) -> None:
    dm = p - q
    dp = p + q
    a = np.sqrt(np.einsum("ij,ij->i", dm, dm))
    b = np.sqrt(np.einsum("ij,ij->i", dp, dp))
    np.arctan2(np.minimum(a, b), np.maximum(a, b), out=out)
    out *= 4.0


def exp(v: ArrayLike) -> FloatArray:
    """exp of pure quaternions (v, 0), v (..., 3): (sin|v| · v/|v|, cos|v|), a unit quaternion."""
    return _rowwise(_exp_block, (4,), (v, (3,)))


def _exp_block(out: FloatArray, v: FloatArray) -> None:
    theta = np.sqrt(np.einsum("ij,ij->i", v, v))
    cs = np.empty((v.shape[0], 2))
    _cos_sin(theta, cs)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(theta > 0.0, cs[:, 1] / theta, 1.0)
    out[:, :3] = v * scale[:, None]
    out[:, 3] = cs[:, 0]


def log(q: ArrayLike) -> FloatArray:
    """Vector part (..., 3) of log q for unit q: (atan2(|v|, w) · v/|v|); |result| in [0, π].

    For q = −1 exactly (any axis) the result is (π, 0, 0).
    """
    return _rowwise(_log_block, (3,), (q, (4,)))


def _log_block(out: FloatArray, q: FloatArray, canonical: bool = False) -> None:
    v = q[:, :3]
    w = q[:, 3]
    if canonical:  # log of ±q with w >= 0
        sign = np.where(w < 0.0, -1.0, 1.0)
        w = np.abs(w)
    s = np.sqrt(np.einsum("ij,ij->i", v, v))
    half = np.arctan2(s, w)
    # np.where evaluates both branches: 1/w overflows for a subnormal w on rows where s > 0,
    # whose result it then discards
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        scale = np.where(s > 0.0, half / s, 1.0 / w)
    if canonical:
        scale *= sign
    np.multiply(v, scale[:, None], out=out)
    minus_one = (s == 0.0) & (w < 0.0)
    if minus_one.any():
        out[minus_one] = (np.pi, 0.0, 0.0)


def from_rotvec(r: ArrayLike) -> FloatArray:
    """Unit quaternions from rotation vectors r = angle · axis (rad), (..., 3)."""
    return exp(0.5 * _f(r))


def to_rotvec(q: ArrayLike) -> FloatArray:
    """Rotation vectors (..., 3) of unit quaternions, angle in [0, π] (w >= 0 taken)."""
    return 2.0 * _rowwise(lambda o, x: _log_block(o, x, canonical=True), (3,), (q, (4,)))


def _canonical(q: FloatArray) -> FloatArray:
    """±q with w >= 0."""
    return np.where(q[..., 3:4] < 0.0, -q, q)


def from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> FloatArray:
    """Unit quaternions from unit axes (..., 3) and angles (...) in rad: (sin(θ/2)·u, cos(θ/2))."""
    axis, angle = _f(axis), _f(angle)
    half = 0.5 * angle
    shape = (*np.broadcast_shapes(axis.shape[:-1], angle.shape), 4)
    out = np.empty(shape)
    out[..., :3] = axis * np.sin(half)[..., None]
    out[..., 3] = np.cos(half)
    return out


def to_axis_angle(q: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(unit axes (..., 3), angles (...) in [0, π] rad); the axis is (1, 0, 0) for angle 0."""
    q = _canonical(_f(q))
    v = q[..., :3]
    s = np.sqrt(np.einsum("...i,...i->...", v, v))
    angle = 2.0 * np.arctan2(s, q[..., 3])
    with np.errstate(divide="ignore", invalid="ignore"):
        axis = v / s[..., None]
    zero = s == 0.0
    if np.any(zero):
        axis[zero] = (1.0, 0.0, 0.0)
    return axis, angle


# --- slerp ---------------------------------------------------------------------------------


def _arc(q0: FloatArray, q1: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Shortest-arc set-up: (q1 with its sign flipped where q0·q1 < 0, unit q⊥, half-angle φ).

    q⊥ is the unit quaternion orthogonal to q0 in the q0-q1 plane, so that
    slerp(t) = cos(tφ)·q0 + sin(tφ)·q⊥. φ = atan2(|q1 − (q0·q1)q0|, q0·q1) is accurate for
    small arcs. q⊥ is 0 where φ = 0.
    """
    dot = np.einsum("...i,...i->...", q0, q1)
    flip = dot < 0.0
    q1 = np.where(flip[..., None], -q1, q1)
    dot = np.abs(dot)
    perp = q1 - dot[..., None] * q0
    s = np.sqrt(np.einsum("...i,...i->...", perp, perp))
    phi = np.arctan2(s, dot)
    with np.errstate(divide="ignore", invalid="ignore"):
        perp = np.where((s > 0.0)[..., None], perp / s[..., None], 0.0)
    return q1, perp, phi


def _cos_sin(angle: FloatArray, out: FloatArray) -> None:
    """out[..., 0] = cos(angle), out[..., 1] = sin(angle), via tan(angle/2) (SIMD tan, ~2 ulp)."""
    if np.ndim(angle) == 0:  # keep every intermediate an array (0-d ops return scalars)
        angle, out = np.reshape(angle, (1,)), out.reshape(1, 2)
    h = np.multiply(angle, 0.5)
    np.tan(h, out=h)
    h2 = h * h
    r = h2 + 1.0
    np.reciprocal(r, out=r)
    np.subtract(1.0, h2, out=h2)
    np.multiply(h2, r, out=out[..., 0])
    h *= 2.0
    np.multiply(h, r, out=out[..., 1])


def _nlerp(q0: FloatArray, q1: FloatArray, t: FloatArray) -> FloatArray:
    t = t[..., None]
    return normalize((1.0 - t) * q0 + t * q1)


def slerp(q0: ArrayLike, q1: ArrayLike, t: ArrayLike) -> FloatArray:
    """Shortest-arc spherical linear interpolation of unit quaternions.

    Parameters
    ----------
    q0, q1 : (..., 4) unit quaternions, xyzw; q1 is negated where q0·q1 < 0.
    t : (...) interpolation parameter (dimensionless); 0 gives q0, 1 gives ±q1. Values outside
        [0, 1] extrapolate along the same great circle.

    Returns
    -------
    (broadcast(q0, q1, t), 4) unit quaternions. For one pair and t of shape (N,) the result is
    (N, 4). Arcs with half-angle below :data:`NLERP_ANGLE` use normalised lerp.
    """
    q0, q1, t = _f(q0), _f(q1), _f(t)
    if q0.ndim == 1 and q1.ndim == 1:
        return _slerp_pair(q0, q1, t)
    return _rowwise(_slerp_block, (4,), (q0, (4,)), (q1, (4,)), (t, ()))


def _slerp_block(out: FloatArray, q0: FloatArray, q1: FloatArray, t: FloatArray) -> None:
    q1, perp, phi = _arc(q0, q1)
    cs = np.empty((t.shape[0], 2))
    _cos_sin(t * phi, cs)
    np.multiply(cs[:, :1], q0, out=out)
    out += cs[:, 1:] * perp
    tiny = phi < NLERP_ANGLE
    if tiny.any():
        out[tiny] = _nlerp(q0[tiny], q1[tiny], t[tiny])


def _slerp_pair(q0: FloatArray, q1: FloatArray, t: FloatArray) -> FloatArray:
    """One arc, many t."""
    q1, perp, phi = _arc(q0, q1)
    if float(phi) < NLERP_ANGLE:
        return _nlerp(q0, q1, t)
    out = np.empty((*t.shape, 4))
    _arc_samples(out.reshape(-1, 4), t.reshape(-1), float(phi), np.stack([q0, perp]))
    return out


def _arc_samples(out: FloatArray, u: FloatArray, phi: float, basis: FloatArray) -> None:
    """out[i] = cos(u[i]·φ)·basis[0] + sin(u[i]·φ)·basis[1] for u (n,), out (n, 4).

    Per block, a (CHUNK, 2) @ (2, 4) matmul: small enough that BLAS stays on one thread (one
    big call is multi-threaded and stalls badly on a loaded machine).
    """
    cs = np.empty((min(CHUNK, u.shape[0]), 2))
    for start in range(0, u.shape[0], CHUNK):
        ub = u[start : start + CHUNK]
        c = cs[: ub.shape[0]]
        _cos_sin(ub * phi, c)
        np.matmul(c, basis, out=out[start : start + CHUNK])


def unflip(q: ArrayLike) -> FloatArray:
    """Copy of a sequence (M, 4) with signs chosen so that dot(qᵢ, qᵢ₊₁) >= 0 (same rotations)."""
    q = np.array(q, dtype=np.float64)
    if q.shape[0] < 2:
        return q
    dots = np.einsum("ij,ij->i", q[:-1], q[1:])
    signs = np.concatenate([[1.0], np.cumprod(np.where(dots < 0.0, -1.0, 1.0))])
    return q * signs[:, None]


def slerp_chain(waypoints: ArrayLike, t: ArrayLike, times: ArrayLike) -> FloatArray:
    """Piecewise shortest-arc slerp through waypoints, sampled at times t.

    Parameters
    ----------
    waypoints : (M, 4) unit quaternions, M >= 2.
    t : (N,) or scalar sample times within [times[0], times[-1]]; raises InputError outside.
    times : (M,) strictly increasing knot times (s, or any unit shared with t); not checked.

    Returns
    -------
    (N, 4) (or (4,) for scalar t). The chain is first made sign-continuous with :func:`unflip`,
    so the output is continuous in sign too; at a knot it equals ±waypoint. Sorted t is
    evaluated segment by segment on contiguous slices, unsorted t by a per-sample gather.
    """
    wp = unflip(waypoints)
    knots = _f(times)
    ts = _f(t)
    scalar = ts.ndim == 0
    ts = np.atleast_1d(ts)
    if ts.size and (ts.min() < knots[0] or ts.max() > knots[-1]):
        bad = ts[(ts < knots[0]) | (ts > knots[-1])][0]
        raise InputError(
            f"slerp_chain: sample time t = {bad!r} is outside the knots "
            f"[{knots[0]!r}, {knots[-1]!r}]"
        )
    q0, q1 = wp[:-1], wp[1:]
    _, perp, phi = _arc(q0, q1)
    inv_dt = 1.0 / np.diff(knots)
    segs = len(knots) - 1
    out = np.empty((*ts.shape, 4))
    if ts.size and ts.size >= 32 * segs and bool(np.all(ts[1:] >= ts[:-1])):
        bounds = np.searchsorted(ts, knots[1:-1], side="right")
        starts = np.concatenate([[0], bounds])
        stops = np.concatenate([bounds, [ts.size]])
        for i in range(segs):
            a, b = int(starts[i]), int(stops[i])
            if a == b:
                continue
            u = (ts[a:b] - knots[i]) * inv_dt[i]
            if phi[i] < NLERP_ANGLE:
                out[a:b] = _nlerp(q0[i], q1[i], u)
            else:
                _arc_samples(out[a:b], u, float(phi[i]), np.stack([q0[i], perp[i]]))
    else:
        seg = np.clip(np.searchsorted(knots, ts, side="right") - 1, 0, segs - 1)
        u = (ts - knots[seg]) * inv_dt[seg]
        cs = np.empty((*ts.shape, 2))
        _cos_sin(u * phi[seg], cs)
        out = cs[:, :1] * q0[seg] + cs[:, 1:] * perp[seg]
        tiny = phi[seg] < NLERP_ANGLE
        if tiny.any():
            out[tiny] = _nlerp(q0[seg[tiny]], q1[seg[tiny]], u[tiny])
    return out[0] if scalar else out
