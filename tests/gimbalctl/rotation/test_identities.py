"""Algebraic identities and conversions, checked against SciPy and hand-written formulas."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl import InputError, Quaternion
from gimbalctl.rotation import kernels as qk


def _general(rng: np.random.Generator, n: int) -> np.ndarray:
    """Non-unit quaternions with norms spread over 0.1 .. 10."""
    q = rng.standard_normal((n, 4))
    return q * (10.0 ** rng.uniform(-1, 1, (n, 1)))


def test_product_by_hand(rng) -> None:
    p, q = _general(rng, 200), _general(rng, 200)
    pv, pw, qv, qw = p[:, :3], p[:, 3], q[:, :3], q[:, 3]
    vec = pw[:, None] * qv + qw[:, None] * pv + np.cross(pv, qv)
    sca = pw * qw - np.einsum("ij,ij->i", pv, qv)
    np.testing.assert_allclose(qk.multiply(p, q), np.column_stack([vec, sca]), rtol=0, atol=1e-12)


def test_conjugate_of_product(rng) -> None:
    p = Quaternion.from_xyzw(_general(rng, 200), normalize=False)
    q = Quaternion.from_xyzw(_general(rng, 200), normalize=False)
    lhs = (p * q).conjugate().as_xyzw()
    rhs = (q.conjugate() * p.conjugate()).as_xyzw()
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-12)


def test_norm_of_product(rng) -> None:
    p = Quaternion.from_xyzw(_general(rng, 200), normalize=False)
    q = Quaternion.from_xyzw(_general(rng, 200), normalize=False)
    np.testing.assert_allclose((p * q).norm(), p.norm() * q.norm(), rtol=1e-14)


def test_q_and_minus_q_same_matrix(rng, random_unit) -> None:
    q = Quaternion.from_xyzw(random_unit(rng, 200))
    np.testing.assert_allclose(q.as_matrix(), (-q).as_matrix(), rtol=0, atol=0)
    assert q.isclose(-q, atol=0.0).all()
    np.testing.assert_array_equal(q.angle_to(-q), 0.0)


def test_matrix_matches_scipy_and_is_rotation(rng, random_unit) -> None:
    q = random_unit(rng, 200)
    m = Quaternion.from_xyzw(q).as_matrix()
    np.testing.assert_allclose(m, Rotation.from_quat(q).as_matrix(), rtol=0, atol=2e-15)
    np.testing.assert_allclose(
        m @ np.swapaxes(m, 1, 2), np.broadcast_to(np.eye(3), m.shape), atol=2e-15
    )
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-14)


def test_product_is_matrix_product(rng, random_unit) -> None:
    p = Quaternion.from_xyzw(random_unit(rng, 100))
    q = Quaternion.from_xyzw(random_unit(rng, 100))
    np.testing.assert_allclose((p * q).as_matrix(), p.as_matrix() @ q.as_matrix(), atol=2e-15)


def test_rotate_agrees_with_matrix(rng, random_unit) -> None:
    q = Quaternion.from_xyzw(random_unit(rng, 100))
    v = rng.standard_normal((100, 3))
    np.testing.assert_allclose(q.rotate(v), np.einsum("nij,nj->ni", q.as_matrix(), v), atol=1e-14)
    # one quaternion, many vectors; many quaternions, one vector
    np.testing.assert_allclose(q[3].rotate(v), v @ q[3].as_matrix().T, atol=1e-14)
    np.testing.assert_allclose(q.rotate(v[0]), q.as_matrix() @ v[0], atol=1e-14)
    np.testing.assert_allclose(q.rotate(v), Rotation.from_quat(q.as_xyzw()).apply(v), atol=1e-14)


def test_rotate_is_q_v_qstar(rng, random_unit) -> None:
    q = random_unit(rng, 50)
    v = rng.standard_normal((50, 3))
    pure = np.column_stack([v, np.zeros(50)])
    full = qk.multiply(qk.multiply(q, pure), qk.conjugate(q))
    np.testing.assert_allclose(full[:, 3], 0.0, atol=1e-15)
    np.testing.assert_allclose(qk.rotate(q, v), full[:, :3], atol=1e-14)


def test_inverse_composition_is_identity(rng) -> None:
    q = Quaternion.from_xyzw(_general(rng, 100), normalize=False)
    ident = np.broadcast_to([0.0, 0.0, 0.0, 1.0], (100, 4))
    np.testing.assert_allclose((q * q.inverse()).as_xyzw(), ident, atol=1e-14)
    np.testing.assert_allclose((q.inverse() * q).as_xyzw(), ident, atol=1e-14)
    u = q.normalized()
    np.testing.assert_allclose((u * u.inverse()).as_xyzw(), ident, atol=1e-15)


def test_dot_and_angle_to(rng, random_unit, rot_angle) -> None:
    a, b = random_unit(rng, 100), random_unit(rng, 100)
    p, q = Quaternion.from_xyzw(a), Quaternion.from_xyzw(b)
    np.testing.assert_allclose(p.dot(q), np.einsum("ij,ij->i", a, b), atol=1e-15)
    np.testing.assert_allclose(p.angle_to(q), rot_angle(a, b), atol=2e-15)
    ref = (Rotation.from_quat(a).inv() * Rotation.from_quat(b)).magnitude()
    np.testing.assert_allclose(p.angle_to(q), ref, atol=2e-15)


def test_angle_to_is_accurate_for_tiny_and_half_turn_angles() -> None:
    base = Quaternion.from_euler("ZYX", [0.4, -0.3, 1.1])
    for angle in (1e-12, 1e-8, 1e-4, np.pi - 1e-6, np.pi - 1e-9, np.pi):
        other = base * Quaternion.from_axis_angle([1.0, 2.0, -0.5], angle)
        assert other.angle_to(base) == pytest.approx(angle, rel=1e-9, abs=1e-15)


def test_isclose_threshold() -> None:
    base = Quaternion.from_euler("ZYX", [0.1, 0.2, 0.3])
    moved = base * Quaternion.from_rotvec([0.0, 1e-6, 0.0])
    assert not base.isclose(moved)
    assert base.isclose(moved, atol=1.01e-6)
    assert not base.isclose(moved, atol=0.99e-6)


def test_axis_angle_and_rotvec_vs_scipy(rng, random_unit) -> None:
    q = random_unit(rng, 200)
    quat = Quaternion.from_xyzw(q)
    rv = quat.as_rotvec()
    np.testing.assert_allclose(rv, Rotation.from_quat(q).as_rotvec(), atol=2e-15)
    axis, angle = quat.as_axis_angle()
    np.testing.assert_allclose(axis * angle[:, None], rv, atol=2e-15)
    np.testing.assert_allclose(np.linalg.norm(axis, axis=1), 1.0, atol=1e-15)
    assert np.all((angle >= 0) & (angle <= np.pi))
    assert Quaternion.from_rotvec(rv).isclose(quat, atol=2e-15).all()
    assert Quaternion.from_axis_angle(axis, angle).isclose(quat, atol=2e-15).all()
    vecs = rng.standard_normal((100, 3)) * 2.0
    ours = Quaternion.from_rotvec(vecs).as_xyzw()
    assert (
        Quaternion.from_xyzw(ours)
        .isclose(Quaternion.from_xyzw(Rotation.from_rotvec(vecs).as_quat()), atol=2e-15)
        .all()
    )


def test_small_and_zero_rotations() -> None:
    for angle in (0.0, 1e-300, 1e-20, 1e-9):
        q = Quaternion.from_rotvec([angle, 0.0, 0.0])
        np.testing.assert_allclose(q.as_rotvec(), [angle, 0.0, 0.0], rtol=1e-15, atol=0)
    axis, angle = Quaternion.identity().as_axis_angle()
    assert angle == 0.0 and axis.tolist() == [1.0, 0.0, 0.0]
    # a half turn with w = −0.0 or w < 0 picks the w >= 0 representative
    axis, angle = Quaternion(x=0.0, y=-1.0, z=0.0, w=-1e-300).as_axis_angle()
    assert angle == pytest.approx(np.pi) and axis.tolist() == [0.0, 1.0, 0.0]


def test_exp_log_inverse(rng) -> None:
    v = rng.uniform(-1.5, 1.5, (200, 3))
    v = v[np.linalg.norm(v, axis=1) < np.pi]
    np.testing.assert_allclose(qk.log(qk.exp(v)), v, atol=2e-15)
    np.testing.assert_allclose(qk.norm(qk.exp(v)), 1.0, atol=1e-15)
    np.testing.assert_allclose(qk.log([0.0, 0.0, 0.0, -1.0]), [np.pi, 0.0, 0.0])


# --- matrices ---------------------------------------------------------------------------------


def test_from_matrix_vs_scipy(rng, random_unit) -> None:
    q = random_unit(rng, 500)
    m = Rotation.from_quat(q).as_matrix()
    assert Quaternion.from_matrix(m).isclose(Quaternion.from_xyzw(q), atol=3e-15).all()


@pytest.mark.parametrize("delta", [0.0, 1e-15, 1e-12, 1e-9])
def test_from_matrix_near_half_turn(delta: float, rng) -> None:
    """Rotations within 1e-9 rad of 180° about random axes come back exactly."""
    axes = rng.standard_normal((200, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angle = np.pi - delta
    truth = Quaternion.from_axis_angle(axes, np.full(200, angle))
    # the matrix by hand (Rodrigues), not from our quaternion code
    k = np.zeros((200, 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
    k -= np.swapaxes(k, 1, 2)
    m = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)
    back = Quaternion.from_matrix(m)
    assert np.max(back.angle_to(truth)) < 2e-15
    np.testing.assert_allclose(back.as_axis_angle()[1], angle, atol=2e-15)


def test_from_matrix_accepts_tolerance_and_rejects_non_rotations() -> None:
    m = Quaternion.from_euler("ZYX", [0.1, 0.2, 0.3]).as_matrix()
    Quaternion.from_matrix(m * (1 + 4e-7))
    with pytest.raises(InputError, match=r"not a rotation.*tolerance 1e-06"):
        Quaternion.from_matrix(m * 1.01)
    with pytest.raises(InputError, match=r"det = -1"):
        Quaternion.from_matrix(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InputError, match=r"matrix 1 is not a rotation"):
        Quaternion.from_matrix(np.stack([np.eye(3), np.diag([1.0, 2.0, 1.0])]))
    with pytest.raises(InputError, match=r"shape \(4, 4\)"):
        Quaternion.from_matrix(np.eye(4))
    with pytest.raises(InputError, match="not finite"):
        Quaternion.from_matrix(np.full((3, 3), np.nan))
    # a looser tolerance for a user who states it
    Quaternion.from_matrix(m * 1.01, atol=0.03)


def test_kernels_broadcast_leading_shapes(rng, random_unit) -> None:
    q = random_unit(rng, 24).reshape(2, 3, 4, 4)
    v = rng.standard_normal((3, 4, 3))
    assert qk.multiply(q, q[0, 0, 0]).shape == (2, 3, 4, 4)
    assert qk.rotate(q, v).shape == (2, 3, 4, 3)
    assert qk.to_matrix(q).shape == (2, 3, 4, 3, 3)
    assert qk.from_matrix(qk.to_matrix(q)).shape == (2, 3, 4, 4)
    assert qk.angle_between(q, q).shape == (2, 3, 4)
    assert qk.to_rotvec(q).shape == (2, 3, 4, 3)
    assert qk.multiply([0, 0, 0, 1.0], [0, 0, 1.0, 0]).shape == (4,)
    assert qk.multiply(np.zeros((0, 4)), [0, 0, 0, 1.0]).shape == (0, 4)
    np.testing.assert_allclose(
        qk.rotate(q, v),
        np.einsum("...ij,...j->...i", qk.to_matrix(q), np.broadcast_to(v, (2, 3, 4, 3))),
        atol=1e-14,
    )


def test_kernels_cross_block_boundaries(rng, random_unit) -> None:
    """Arrays longer than one block (CHUNK rows) give the same answer as row by row."""
    from gimbalctl.rotation.euler import CHUNK

    n = CHUNK + 17
    q = random_unit(rng, n)
    idx = np.array([0, CHUNK - 1, CHUNK, n - 1])
    np.testing.assert_array_equal(qk.multiply(q, q[::-1])[idx], qk.multiply(q[idx], q[::-1][idx]))
    np.testing.assert_array_equal(qk.quat_to_euler(q, "zxz")[idx], qk.quat_to_euler(q[idx], "zxz"))
    ang = qk.quat_to_euler(q, "XYZ")
    np.testing.assert_array_equal(
        qk.euler_to_quat("XYZ", ang)[idx], qk.euler_to_quat("XYZ", ang[idx])
    )
