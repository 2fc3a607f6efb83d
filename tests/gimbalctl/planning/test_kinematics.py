"""FK/IK: SciPy as oracle for FK, round trips to 1e-12 rad (also 1e-9 rad from the lock),
branch and turn choice, the singularity policy, continuity through pitch = 90 deg, errors."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gimbalctl import GimbalGeometry, InputError, LimitError, Quaternion, fk, ik, slerp
from gimbalctl.planning.jacobian import axes, path_derivatives
from gimbalctl.planning.kinematics import IK_LOCK_TOL, ik_path

from .conftest import (
    DEG,
    SEQUENCES,
    angle_between,
    free_geometry,
    scipy_admissible,
    scipy_branches,
    ypr,
)

RNG = np.random.default_rng(20261214)


@pytest.mark.parametrize("seq", SEQUENCES)
def test_fk_matches_scipy(seq: str) -> None:
    g = free_geometry(seq)
    joints = RNG.uniform(-4.0, 4.0, (200, 3))
    ours = fk(g, joints).as_xyzw()
    assert np.all(angle_between(ours, Rotation.from_euler(seq, joints).as_quat()) < 1e-14)
    single = fk(g, joints[0]).as_xyzw()
    assert single.shape == (4,)


@pytest.mark.parametrize("seq", SEQUENCES)
def test_ik_round_trip_random_and_near_lock(seq: str) -> None:
    g = free_geometry(seq)
    q = Rotation.random(500, random_state=7).as_quat()
    prev = RNG.uniform(-6.0, 6.0, (500, 3))
    j = ik(g, q, prev)
    assert np.all(np.isfinite(j))
    assert angle_between(fk(g, j).as_xyzw(), q).max() < 1e-12
    # within 1e-9 rad of the lock, on both sides, and exactly at it
    locks = (0.0, math.pi) if seq[0].lower() == seq[2].lower() else (-math.pi / 2, math.pi / 2)
    ang = RNG.uniform(-3.0, 3.0, (500, 3))
    offsets = RNG.choice([-1, 1], 500) * 10 ** RNG.uniform(-16, -9, 500)
    offsets[:4] = 0.0
    ang[:, 1] = np.where(np.arange(500) % 2 == 0, locks[0], locks[1]) + offsets
    q = Rotation.from_euler(seq, ang).as_quat()
    j = ik(g, q, prev)
    assert np.all(np.isfinite(j))
    assert angle_between(fk(g, j).as_xyzw(), q).max() < 1e-12


@settings(max_examples=150, deadline=None)
@given(
    # yaw, pitch, roll (deg) in a box: the joint ranges (every example admissible) or a box
    # wider by 20 deg (about 1 in 4 refused); each outcome checked against SciPy's two branches
    st.sampled_from([0.0, 20.0]).flatmap(
        lambda m: st.tuples(*(st.floats(-lim - m, lim + m) for lim in (170.0, 100.0, 150.0)))
    ),
    st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
)
def test_ik_default_gimbal_is_admissible_or_refused(ypr_deg: tuple, prev: list) -> None:
    from .conftest import CONFIG  # noqa: F401 - the geometry below mirrors config/gimbal.toml

    g = GimbalGeometry.from_values(
        "ZYX",
        max_speeds=[math.pi] * 3,
        max_accels=[4 * math.pi] * 3,
        min_angles=[-170 * DEG, -100 * DEG, -150 * DEG],
        max_angles=[170 * DEG, 100 * DEG, 150 * DEG],
    )
    q = Rotation.from_euler("ZYX", ypr_deg, degrees=True).as_quat()
    admissible = scipy_admissible(g, q)
    try:
        j = ik(g, q, np.asarray(prev))
    except LimitError as exc:
        event("refused")
        assert exc.joint in g.names
        assert not admissible, f"refused, yet SciPy has a branch inside the limits: {ypr_deg}"
        return
    event("admissible")
    assert admissible, f"accepted, yet neither SciPy branch is inside the limits: {ypr_deg}"
    assert any(
        np.allclose(np.angle(np.exp(1j * (j - b))), 0.0, atol=1e-9)
        for b in scipy_branches("ZYX", q)
    ) or abs(abs(ypr_deg[1]) - 90.0) < 1e-6  # at the lock any split of yaw/roll is one pose
    assert np.all(j >= g.lower - 1e-10) and np.all(j <= g.upper + 1e-10)
    assert float(angle_between(fk(g, j).as_xyzw(), q)) < 1e-12


def test_second_branch_is_chosen_when_the_first_is_out_of_range(geom: GimbalGeometry) -> None:
    # pitch 95 deg: the principal decomposition (180, 85, 180) breaks yaw and roll limits
    j = ik(geom, ypr(0.0, 95.0, 0.0), np.zeros(3))
    assert np.allclose(np.degrees(j), [0.0, 95.0, 0.0], atol=1e-9)
    # with free joints and the previous joints near (180, 85, 180) that branch is nearer
    j = ik(free_geometry(), ypr(0.0, 95.0, 0.0), np.radians([170.0, 80.0, 175.0]))
    assert np.allclose(np.degrees(j), [180.0, 85.0, 180.0], atol=1e-9)


def test_turns_of_a_continuous_joint_follow_the_previous_joints() -> None:
    g = free_geometry()
    j = ik(g, ypr(30.0, 10.0, -20.0), np.array([13.0, 0.2, -6.5]))
    assert j[0] == pytest.approx(math.radians(30.0) + 4 * math.pi, abs=1e-12)
    assert j[2] == pytest.approx(math.radians(-20.0) - 2 * math.pi, abs=1e-12)


def test_branch_choice_is_weighted_by_speed_limits() -> None:
    q = ypr(0.0, 60.0, 0.0)  # solutions (0, 60, 0) and (180, 120, 180)
    prev = np.radians([100.0, 80.0, 80.0])
    even = GimbalGeometry.from_values(
        "ZYX", max_speeds=[1, 1, 1], max_accels=[1, 1, 1], continuous=[True] * 3
    )
    slow_yaw = GimbalGeometry.from_values(
        "ZYX", max_speeds=[0.5, 1, 2], max_accels=[1, 1, 1], continuous=[True] * 3
    )
    assert np.allclose(np.degrees(ik(even, q, prev)), [0.0, 60.0, 0.0], atol=1e-9)
    # yaw is the slow joint: the solution that moves yaw 80 deg instead of 100 wins
    assert np.allclose(np.degrees(ik(slow_yaw, q, prev)), [180.0, 120.0, 180.0], atol=1e-9)


def test_lock_policy_holds_the_outer_joint() -> None:
    g = free_geometry()
    prev = np.radians([40.0, 89.0, -10.0])
    q = ypr(70.0, 90.0, 20.0)  # at the lock only yaw − roll = 50 deg is defined
    j = ik(g, q, prev)
    assert j[0] == pytest.approx(prev[0], abs=1e-15)
    assert math.degrees(j[0] - j[2]) == pytest.approx(50.0, abs=1e-9)
    assert float(angle_between(fk(g, j).as_xyzw(), q.as_xyzw())) < 1e-12


def test_lock_policy_moves_the_outer_joint_when_the_inner_is_blocked() -> None:
    g = GimbalGeometry.from_values(
        "ZYX",
        max_speeds=[1, 1, 1],
        max_accels=[1, 1, 1],
        min_angles=[-math.pi, -math.pi, -20 * DEG],
        max_angles=[math.pi, math.pi, 20 * DEG],
    )
    prev = np.radians([0.0, 89.0, 0.0])
    q = ypr(60.0, 90.0, 0.0)  # yaw − roll = 60 deg, roll within ±20 deg
    j = np.degrees(ik(g, q, prev))
    assert j[2] == pytest.approx(-20.0, abs=1e-9)
    assert j[0] == pytest.approx(40.0, abs=1e-9)


def test_unreachable_orientation_names_joint_and_orientation() -> None:
    g = GimbalGeometry.from_values(
        "ZYX",
        max_speeds=[1, 1, 1],
        max_accels=[1, 1, 1],
        min_angles=[-math.pi, -30 * DEG, -math.pi],
        max_angles=[math.pi, 30 * DEG, math.pi],
    )
    with pytest.raises(
        LimitError, match=r"joint 'joint1': .*60\.000 deg .*outside \[-30\.000, 30\.000\]"
    ) as info:
        ik(g, ypr(10.0, 60.0, 0.0), np.zeros(3))
    assert info.value.joint == "joint1"
    assert "xyzw=" in str(info.value) and "60.0" in str(info.value)


def test_continuity_along_a_slerp_through_pitch_90_exactly(geom: GimbalGeometry) -> None:
    a, b = ypr(30.0, 80.0, 10.0), ypr(30.0, 100.0, 10.0)
    s = np.linspace(0.0, 1.0, 201)  # s = 0.5 is pitch 90 deg
    path = slerp(a, b, s).as_xyzw()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SciPy warns at the lock, which is the point here
        mid = Rotation.from_quat(path[100]).as_euler("ZYX", degrees=False)
    assert abs(abs(mid[1]) - math.pi / 2) < 100 * IK_LOCK_TOL
    joints = []
    prev = np.radians([30.0, 80.0, 10.0])
    for q in path:
        prev = ik(geom, q, prev)
        joints.append(prev)
    joints = np.array(joints)
    assert np.all(np.isfinite(joints))
    # sampled at 100 Hz, the 20 deg move would take 2 s: no joint may step more than
    # its speed limit allows in 10 ms
    step = np.abs(np.diff(joints, axis=0)).max(axis=0)
    assert np.all(step <= geom.max_speeds * 0.01)
    assert np.allclose(np.degrees(joints[-1]), [30.0, 100.0, 10.0], atol=1e-9)
    # the path kernel gives the same joints
    assert np.allclose(ik_path(geom, path, np.radians([30.0, 80.0, 10.0])), joints, atol=1e-12)


@pytest.mark.parametrize("seq", ["ZYX", "xyz", "ZXZ", "yzy"])
def test_axes_give_the_angular_velocity(seq: str) -> None:
    g = free_geometry(seq)
    for _ in range(5):
        j = RNG.uniform(-2.0, 2.0, 3)
        qd = RNG.normal(size=3)
        h = 1e-6
        r1, r2 = Rotation.from_euler(seq, j - h * qd), Rotation.from_euler(seq, j + h * qd)
        omega = (r2 * r1.inv()).as_rotvec() / (2 * h)
        assert np.allclose(axes(g, j) @ qd, omega, atol=1e-8)


def test_path_derivatives_match_finite_differences() -> None:
    g = free_geometry("ZYX")
    a, b = ypr(-40.0, 20.0, 10.0), ypr(60.0, 70.0, -30.0)
    s = np.linspace(0.0, 1.0, 2001)
    path = slerp(a, b, s).as_xyzw()
    joints = ik_path(g, path, np.radians([-40.0, 20.0, 10.0]))
    omega = (Rotation.from_quat(b.as_xyzw()) * Rotation.from_quat(a.as_xyzw()).inv()).as_rotvec()
    dq, ddq, regular = path_derivatives(g, joints, omega)
    assert regular.all()
    fd1 = np.gradient(joints, s, axis=0)
    fd2 = np.gradient(fd1, s, axis=0)
    assert np.allclose(dq[2:-2], fd1[2:-2], atol=1e-5)
    assert np.allclose(ddq[5:-5], fd2[5:-5], atol=1e-3 * np.abs(ddq).max())


def test_bad_input_is_refused(geom: GimbalGeometry) -> None:
    with pytest.raises(InputError, match=r"quaternion: .* is not finite"):
        ik(geom, [0.0, 0.0, math.nan, 1.0], np.zeros(3))
    with pytest.raises(InputError, match=r"quaternion: zero quaternion .* \(norm 0\)"):
        ik(geom, [0.0, 0.0, 0.0, 0.0], np.zeros(3))
    with pytest.raises(InputError, match="previous_joints"):
        ik(geom, Quaternion.identity(), np.zeros(2))
    with pytest.raises(InputError, match="joints"):
        fk(geom, [0.0, math.inf, 0.0])
