"""Euler angles: all 12 sequences x intrinsic/extrinsic against SciPy, and at gimbal lock."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl import DegenerateEulerWarning, InputError, Quaternion
from gimbalctl.rotation.kernels import euler_to_quat, quat_to_euler

BASE = ["".join(p) for p in itertools.product("xyz", repeat=3) if p[0] != p[1] and p[1] != p[2]]
SEQS = BASE + [s.upper() for s in BASE]


def _proper(seq: str) -> bool:
    return seq[0].lower() == seq[2].lower()


def _wrapped_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs((a - b + np.pi) % (2 * np.pi) - np.pi)


def test_there_are_24_sequences() -> None:
    assert len(set(SEQS)) == 24


@pytest.mark.parametrize("seq", SEQS)
def test_from_euler_matches_scipy(seq: str, rng: np.random.Generator, rot_angle) -> None:
    angles = rng.uniform(-np.pi, np.pi, (500, 3))
    angles[:50] *= 4.0  # angles beyond ±π are valid too
    ours = Quaternion.from_euler(seq, angles).as_xyzw()
    ref = Rotation.from_euler(seq, angles).as_quat()
    assert rot_angle(ours, ref).max() < 2e-15
    np.testing.assert_allclose(
        Quaternion.from_euler(seq, np.rad2deg(angles), degrees=True).as_xyzw(), ours, atol=1e-15
    )


@pytest.mark.parametrize("seq", SEQS)
def test_as_euler_matches_scipy_and_rebuilds(seq: str, rng, random_unit, rot_angle) -> None:
    q = random_unit(rng, 500)
    angles = Quaternion.from_xyzw(q).as_euler(seq)
    ref = Rotation.from_quat(q).as_euler(seq)
    assert _wrapped_diff(angles, ref).max() < 1e-12
    assert rot_angle(Rotation.from_euler(seq, angles).as_quat(), q).max() < 2e-15
    # ranges: first/third in (−π, π], middle in [0, π] or [−π/2, π/2]
    assert np.all(np.abs(angles[:, [0, 2]]) <= np.pi)
    lo, hi = (0.0, np.pi) if _proper(seq) else (-np.pi / 2, np.pi / 2)
    assert np.all((angles[:, 1] >= lo) & (angles[:, 1] <= hi))


@pytest.mark.parametrize("seq", SEQS)
def test_round_trip_near_gimbal_lock(seq: str, rng, rot_angle) -> None:
    n = 400
    delta = 10.0 ** rng.uniform(-9, -3, n) * rng.choice([-1.0, 1.0], n)
    locks = [0.0, np.pi] if _proper(seq) else [np.pi / 2, -np.pi / 2]
    mid = rng.choice(locks, n) + delta
    angles = np.column_stack([rng.uniform(-np.pi, np.pi, n), mid, rng.uniform(-np.pi, np.pi, n)])
    q_in = Rotation.from_euler(seq, angles).as_quat()  # SciPy builds the truth
    out, degenerate = Quaternion.from_xyzw(q_in).as_euler(seq, return_degenerate=True)
    rebuilt = Rotation.from_euler(seq, out).as_quat()
    assert rot_angle(rebuilt, q_in).max() < 1e-14
    # the flag is set exactly where the middle angle is within 1e-7 rad of the lock
    dist = np.min(np.abs(out[:, 1:2] - np.array(locks)[None, :]), axis=1)
    clear = np.abs(np.abs(delta) - 1e-7) > 1e-9
    np.testing.assert_array_equal(degenerate[clear], (np.abs(delta) <= 1e-7)[clear])
    assert np.all(dist[~degenerate] > 0.9e-7)


@pytest.mark.parametrize("seq", SEQS)
def test_exactly_at_gimbal_lock(seq: str, rng, rot_angle) -> None:
    n = 100
    locks = [0.0, np.pi] if _proper(seq) else [np.pi / 2, -np.pi / 2]
    angles = np.column_stack([rng.uniform(-3, 3, n), rng.choice(locks, n), rng.uniform(-3, 3, n)])
    q_in = Rotation.from_euler(seq, angles).as_quat()
    out, degenerate = Quaternion.from_xyzw(q_in).as_euler(seq, return_degenerate=True)
    assert degenerate.all()
    assert rot_angle(Rotation.from_euler(seq, out).as_quat(), q_in).max() < 1e-14
    assert np.all(np.abs(out) <= np.pi)


def test_gimbal_lock_policy_matches_scipy_at_exact_lock() -> None:
    """At pitch = ±90° exactly, roll (third) is 0 and yaw takes yaw ∓ roll, as in SciPy."""
    for pitch, yaw in ((np.pi / 2, 0.1), (-np.pi / 2, 0.5)):
        q = Quaternion.from_euler("ZYX", [0.3, pitch, 0.2])
        out = q.as_euler("ZYX")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref = Rotation.from_quat(q.as_xyzw()).as_euler("ZYX")
        np.testing.assert_allclose(out, ref, atol=1e-12)
        np.testing.assert_allclose(out, [yaw, pitch, 0.0], atol=1e-12)
    pure_pitch = Quaternion(y=np.sqrt(0.5), w=np.sqrt(0.5))
    np.testing.assert_allclose(pure_pitch.as_euler("ZYX"), [0.0, np.pi / 2, 0.0], atol=1e-15)


def test_flag_and_warning_interface() -> None:
    lock = Quaternion.from_euler("ZYX", [0.3, np.pi / 2 - 1e-9, 0.2])
    free = Quaternion.from_euler("ZYX", [0.3, 0.4, 0.2])
    angles, deg = lock.as_euler("ZYX", return_degenerate=True)
    assert deg is True and angles.shape == (3,)
    assert free.as_euler("ZYX", return_degenerate=True)[1] is False
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lock.as_euler("ZYX")  # never warns by default
        free.as_euler("ZYX", warn=True)
    with pytest.warns(DegenerateEulerWarning, match="1 orientation"):
        lock.as_euler("ZYX", warn=True)
    # a wider window
    near = Quaternion.from_euler("ZYX", [0.3, np.pi / 2 - 0.01, 0.2])
    assert near.as_euler("ZYX", return_degenerate=True)[1] is False
    assert near.as_euler("ZYX", return_degenerate=True, lock_tol=0.02)[1] is True


def test_degrees_output() -> None:
    q = Quaternion.from_euler("ZYX", [10.0, 20.0, 30.0], degrees=True)
    np.testing.assert_allclose(q.as_euler("ZYX", degrees=True), [10.0, 20.0, 30.0], atol=1e-12)


def test_intrinsic_is_reversed_extrinsic(rng) -> None:
    angles = rng.uniform(-np.pi, np.pi, (50, 3))
    a = Quaternion.from_euler("ZYX", angles)
    b = Quaternion.from_euler("xyz", angles[:, ::-1])
    assert a.isclose(b, atol=1e-15).all()


@pytest.mark.parametrize("seq", ["ZYZY", "ZY", "Zyx", "zzx", "XYY", "abc", "", 3])
def test_bad_sequences_raise(seq: object) -> None:
    with pytest.raises(InputError, match="Euler sequence"):
        Quaternion.from_euler(seq, [0.0, 0.0, 0.0])  # type: ignore[arg-type]
    with pytest.raises(InputError, match="Euler sequence"):
        Quaternion.identity().as_euler(seq)  # type: ignore[arg-type]


def test_bad_angles_raise() -> None:
    with pytest.raises(InputError, match=r"shape \(2,\)"):
        Quaternion.from_euler("ZYX", [0.1, 0.2])
    with pytest.raises(InputError, match="row 1 is not finite"):
        Quaternion.from_euler("ZYX", [[0.1, 0.2, 0.3], [0.0, np.nan, 0.0]])


def test_kernels_take_any_leading_shape(rng, random_unit) -> None:
    q = random_unit(rng, 24).reshape(2, 3, 4, 4)
    angles = quat_to_euler(q, "ZYX")
    assert angles.shape == (2, 3, 4, 3)
    back = euler_to_quat("ZYX", angles)
    flat = Quaternion.from_xyzw(back.reshape(-1, 4))
    assert flat.isclose(Quaternion.from_xyzw(q.reshape(-1, 4)), atol=1e-14).all()
