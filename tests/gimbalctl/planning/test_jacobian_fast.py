"""The Jacobian's row-wise cross product against numpy.cross (the same numbers, bit for bit,
on random vectors over 20 orders of magnitude and on strided columns of an axes stack)."""

from __future__ import annotations

import numpy as np

from gimbalctl.planning.jacobian import _cross, axes

from .conftest import free_geometry


def test_cross_is_numpy_cross() -> None:
    rng = np.random.default_rng(7)
    for _ in range(50):
        scale = 10 ** rng.uniform(-10, 10, (300, 1))
        u, v = rng.normal(size=(300, 3)) * scale, rng.normal(size=(300, 3)) * scale[::-1]
        assert _cross(u, v).tobytes() == np.cross(u, v).tobytes()
    a = axes(free_geometry("ZYX"), rng.uniform(-4, 4, (400, 3)))
    assert _cross(a[:, :, 0], a[:, :, 2]).tobytes() == np.cross(a[:, :, 0], a[:, :, 2]).tobytes()


def test_regular_rows_are_those_of_lu_det() -> None:
    """path_first's triple-product det against numpy's LU det, near and at gimbal lock: the
    same regular rows (|det| > 1e-13) wherever the two are not within rounding of the
    threshold, and such rows are well inside the near-lock band that is differenced."""
    from gimbalctl.planning.jacobian import lock_distance, path_first

    rng = np.random.default_rng(9)
    for seq in ("ZYX", "ZXZ", "xyz"):
        g = free_geometry(seq)
        joints = rng.uniform(-4, 4, (3000, 3))
        lock = np.pi / 2 if seq[0].lower() != seq[2].lower() else 0.0
        joints[:2000, 1] = lock + rng.choice([-1, 1], 2000) * 10 ** rng.uniform(-16, -10, 2000)
        a, _inverse, _dq, regular = path_first(g, joints, np.array([0.3, -0.2, 0.9]))
        lu = np.abs(np.linalg.det(a))
        clear = np.abs(lu - 1e-13) > 1e-15
        assert np.array_equal(regular[clear], (lu > 1e-13)[clear])
        assert regular.any() and not regular.all()
        assert np.all(lock_distance(g, joints)[~clear] < 1e-6)


def test_path_derivatives_are_those_of_lu_solve() -> None:
    """The adjugate inverse of the axes against LAPACK's LU solve (numpy.linalg.solve), q' and
    q'' on regular rows from far from the lock to 1e-6 of it: equal within rounding amplified
    by the condition number (~1 / distance to the lock)."""
    from gimbalctl.planning.jacobian import lock_distance, path_first, path_second

    rng = np.random.default_rng(11)
    omega = np.array([0.3, -0.2, 0.9])
    for seq in ("ZYX", "ZXZ", "xyz"):
        g = free_geometry(seq)
        joints = rng.uniform(-4, 4, (3000, 3))
        lock = np.pi / 2 if seq[0].lower() != seq[2].lower() else 0.0
        joints[:1000, 1] = lock + rng.choice([-1, 1], 1000) * 10 ** rng.uniform(-6, -1, 1000)
        a, a_inv, dq, regular = path_first(g, joints, omega)
        assert regular.all()
        dist = lock_distance(g, joints)
        lu_dq = np.linalg.solve(a, np.broadcast_to(omega, joints.shape)[..., None])[..., 0]
        assert np.all(np.abs(dq - lu_dq).max(axis=1) <= 1e-14 / dist**2)
        assert np.all(np.abs(a_inv @ a - np.eye(3)).max(axis=(1, 2)) <= 1e-14 / dist)
        ddq = path_second(g, a, a_inv, dq)
        da = np.zeros_like(a)
        order = (0, 1, 2) if g.intrinsic else (2, 1, 0)
        for pos, i in enumerate(order):
            for j in order[:pos]:
                da[:, :, i] += np.cross(a[:, :, j], a[:, :, i]) * dq[:, j : j + 1]
        lu_ddq = np.linalg.solve(a, -np.einsum("mij,mj->mi", da, dq)[..., None])[..., 0]
        scale = np.abs(lu_ddq).max(axis=1) + 1.0
        assert np.all(np.abs(ddq - lu_ddq).max(axis=1) <= 1e-13 * scale / dist**2)
