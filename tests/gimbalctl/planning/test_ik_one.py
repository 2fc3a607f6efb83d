"""The one-orientation float paths against the array kernels they stand in for: ik_one and
ik of one orientation vs the array kernel (``array_ik``: what ik ran for one orientation before
its float path),
quat_to_euler_one vs quat_to_euler, euler_to_quat_one vs euler_to_quat (the input boundary's
as_quaternion vs Quaternion.from_euler is in tests/gimbalctl/rotation/test_inputs.py): the same
numbers, bit for bit, on random orientations, near and at gimbal lock, in every sequence, with
and without angle limits; the same LimitError where there is no solution."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl import GimbalGeometry, LimitError, Quaternion
from gimbalctl.planning import kinematics
from gimbalctl.planning.kinematics import fk, ik, ik_one
from gimbalctl.rotation.euler import (
    euler_to_quat,
    euler_to_quat_one,
    quat_to_euler,
    quat_to_euler_lock_one,
    quat_to_euler_one,
)

from .conftest import DEG, SEQUENCES, free_geometry

N = 120


def limited_geometry(seq: str) -> GimbalGeometry:
    """Limited ranges (so both branches and refusals occur), one continuous joint."""
    proper = seq[0].lower() == seq[2].lower()
    mid = (-10 * DEG, 170 * DEG) if proper else (-80 * DEG, 80 * DEG)
    return GimbalGeometry.from_values(
        seq,
        max_speeds=[math.pi, 2.0, 3.0],
        max_accels=[4 * math.pi] * 3,
        min_angles=[-120 * DEG, mid[0], -150 * DEG],
        max_angles=[120 * DEG, mid[1], 150 * DEG],
        continuous=[False, False, seq.isupper()],
    )


def orientations(seq: str, rng: np.random.Generator) -> np.ndarray:
    """Random unit quaternions (xyzw): uniform, and near / exactly at the sequence's lock."""
    uniform = Rotation.random(N, random_state=int(rng.integers(1 << 30))).as_quat()
    locks = (0.0, math.pi) if seq[0].lower() == seq[2].lower() else (-math.pi / 2, math.pi / 2)
    ang = rng.uniform(-3.0, 3.0, (N, 3))
    offsets = rng.choice([-1, 1], N) * 10 ** rng.uniform(-16, -6, N)
    offsets[:20] = 0.0
    ang[:, 1] = np.where(np.arange(N) % 2 == 0, locks[0], locks[1]) + offsets
    return np.concatenate([uniform, Rotation.from_euler(seq, ang).as_quat()])


def outcome(call):  # the joints, or the LimitError's text and joint
    try:
        return list(call())
    except LimitError as exc:
        return (str(exc), exc.joint)


def array_ik(g: GimbalGeometry, xyzw: np.ndarray, prev: np.ndarray) -> np.ndarray:
    """IK of one orientation by the array kernel (ik_nearest, its lock policy and refusal)."""
    return kinematics._ik_rows(g, xyzw[None, :], prev[None, :], True)


@pytest.mark.parametrize("seq", SEQUENCES)
def test_quat_to_euler_one_is_the_array_kernel(seq: str) -> None:
    rng = np.random.default_rng(sum(map(ord, seq)))
    q = orientations(seq, rng)
    tol = 1e-13
    ang, locked = quat_to_euler(q, seq, lock_tol=tol)
    for row, want, lock in zip(q.tolist(), ang.tolist(), locked.tolist(), strict=True):
        got = quat_to_euler_one(row, seq, tol)
        assert got is None if lock else got == tuple(want), (row, got, want)
    assert locked.any() and not locked.all()


@pytest.mark.parametrize("seq", SEQUENCES)
@pytest.mark.parametrize("limits", ["free", "limited"])
def test_ik_one_gives_the_numbers_of_ik(seq: str, limits: str) -> None:
    g = free_geometry(seq) if limits == "free" else limited_geometry(seq)
    rng = np.random.default_rng(sum(map(ord, seq)) + len(limits))
    q = orientations(seq, rng)
    prev = rng.uniform(-3.0, 3.0, (len(q), 3))
    refused = 0
    for row, p in zip(q, prev, strict=True):
        quat = Quaternion.from_xyzw(row)  # as set_target hands it over (ik then uses it as is)
        xyzw = quat.as_xyzw().tolist()
        want = outcome(lambda: array_ik(g, quat.as_xyzw(), p).tolist())  # noqa: B023
        got = outcome(lambda: ik_one(g, xyzw, p.tolist()))  # noqa: B023
        assert got == want, (xyzw, p.tolist())
        assert outcome(lambda: ik(g, quat, p).tolist()) == want  # noqa: B023
        refused += isinstance(want, tuple)
    assert (refused > 0) == (limits == "limited")


def test_ik_one_hands_back_floats() -> None:
    g = free_geometry("ZYX")
    got = ik_one(g, [0.1, 0.2, 0.3, math.sqrt(1 - 0.14)], [0.0, 0.0, 0.0])
    assert all(type(v) is float for v in got)


@pytest.mark.parametrize("seq", SEQUENCES)
@pytest.mark.parametrize("degrees", [False, True])
def test_euler_to_quat_one_is_the_array_kernel(seq: str, degrees: bool) -> None:
    rng = np.random.default_rng(sum(map(ord, seq)) + degrees)
    span = 400.0 if degrees else 7.0
    ang = rng.uniform(-span, span, (N, 3))
    ang[:10] = rng.choice([0.0, 90.0, -90.0, 180.0] if degrees else [0.0, math.pi / 2], (10, 3))
    want = euler_to_quat(seq, ang, degrees=degrees).tolist()
    got = [list(euler_to_quat_one(seq, row, degrees)) for row in ang.tolist()]
    assert got == want


def edge_orientations(g: GimbalGeometry, rng: np.random.Generator, n: int) -> np.ndarray:
    """Orientations whose joints sit on a range end (within ±1e-9 rad, inside and outside),
    at pitch exactly ±90 deg (the lock) and next to it, and uniform ones."""
    lower = np.where(np.isfinite(g.lower), g.lower, -math.pi)
    upper = np.where(np.isfinite(g.upper), g.upper, math.pi)
    joints = rng.uniform(lower, upper, (n, 3))
    j = rng.integers(0, 3, n)
    side = np.where(rng.random(n) < 0.5, lower[j], upper[j])
    joints[np.arange(n), j] = side + rng.choice([-1e-9, 0.0, 1e-9, -1e-12, 1e-12], n)
    lock = rng.choice([-math.pi / 2, math.pi / 2], n) + rng.choice([0.0, 0.0, 1e-15, 1e-9], n)
    joints[: n // 3, 1] = lock[: n // 3]
    uniform = Rotation.random(n // 3, random_state=int(rng.integers(1 << 30))).as_quat()
    return np.concatenate([Rotation.from_euler(g.sequence, joints).as_quat(), uniform])


def uneven_gimbal(seq: str) -> GimbalGeometry:
    """A gimbal like the default one (pitch ±100 deg) with three different speeds."""
    return GimbalGeometry.from_values(
        seq,
        max_speeds=[3.1, 2.0, 4.5],
        max_accels=[12.0] * 3,
        min_angles=[-170 * DEG, -100 * DEG, -160 * DEG],
        max_angles=[170 * DEG, 100 * DEG, 160 * DEG],
    )


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("which", ["default", "uneven"])
def test_ik_of_one_orientation_is_the_array_kernel_and_scipy(geom, which: str, seed: int) -> None:  # type: ignore[no-untyped-def]
    """The live API's conversion (ik of one Quaternion, the float path) on the default
    gimbal and one with uneven speeds: bit for bit the array kernel's joints or its
    LimitError, and SciPy's orientation back from those joints; at and beside pitch ±90 deg
    and on every joint-range edge."""
    geom = geom if which == "default" else uneven_gimbal("ZYX")
    rng = np.random.default_rng(seed)
    q = edge_orientations(geom, rng, 300)
    prev = rng.uniform(-1.5, 1.5, (len(q), 3))
    prev[::4] = 0.0
    solved = refused = 0
    for row, p in zip(q, prev, strict=True):
        quat = Quaternion.from_xyzw(row)
        want = outcome(lambda: array_ik(geom, quat.as_xyzw(), p).tolist())  # noqa: B023
        got = outcome(lambda: ik(geom, quat, p).tolist())  # noqa: B023
        assert got == want, (row.tolist(), p.tolist())
        assert outcome(lambda: ik_one(geom, quat.as_xyzw().tolist(), p.tolist())) == want  # noqa: B023
        if isinstance(got, tuple):
            refused += 1
            continue
        solved += 1
        back = Rotation.from_euler(geom.sequence, got)
        assert (back.inv() * Rotation.from_quat(row)).magnitude() < 1e-9
        assert np.all(geom.lower - 1e-9 <= got) and np.all(got <= geom.upper + 1e-9)
        assert float(fk(geom, got).angle_to(quat)) < 1e-9
    assert solved > 100 and refused > 0


@pytest.mark.parametrize("seq", SEQUENCES)
def test_quat_to_euler_lock_one_is_the_array_kernel_at_the_lock(seq: str) -> None:
    """The float Euler kernel's angles and lock flag, at and beside the lock too (the split the
    array kernel fixes there included): bit for bit the array kernel's."""
    rng = np.random.default_rng(sum(map(ord, seq)) + 7)
    q = orientations(seq, rng)
    tol = 1e-13
    ang, locked = quat_to_euler(q, seq, lock_tol=tol)
    for row, want, lock in zip(q.tolist(), ang.tolist(), locked.tolist(), strict=True):
        got, got_lock = quat_to_euler_lock_one(row, seq, tol)
        assert (list(got), got_lock) == (want, lock), row
    assert locked.sum() >= 20
