"""plan(): textbook durations, the great arc, randomised tours pass check(), user durations,
the camera cap, near-lock slow-down, smooth mode, bad input refused with the numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gimbalctl import (
    GimbalGeometry,
    InputError,
    LimitError,
    PlanError,
    Quaternion,
    Trajectory,
    Waypoint,
    fk,
    ik,
    plan,
)
from gimbalctl.planning.planner import LIMIT_SCALE

from .conftest import DEG, angle_between, rest_to_rest, scipy_branches, ypr

RATE = 200.0


def textbook(delta: float, v: float, a: float) -> float:
    return delta / v + v / a if delta >= v * v / a else 2.0 * math.sqrt(delta / a)


@pytest.mark.parametrize("deg", [10.0, 30.0, 45.0, 90.0, 150.0])
def test_pure_yaw_move_has_the_textbook_duration(geom: GimbalGeometry, deg: float) -> None:
    traj = plan(geom, np.zeros(3), [ypr(deg, 0.0, 0.0)], rate_hz=RATE)
    # the textbook trapezoid, or with the shipped jerk limit Ruckig's S-curve
    jerk = geom.joints[0].max_jerk
    best = rest_to_rest(math.radians(deg), geom.max_speeds[0], geom.max_accels[0], jerk)
    # planned at LIMIT_SCALE of the limits, then rounded up to a whole control period
    assert best <= traj.duration <= best / LIMIT_SCALE**0.5 * 1.003 + 1.0 / RATE
    assert np.allclose(traj.joints[:, 1:], 0.0, atol=1e-12)
    assert traj.joints[-1, 0] == pytest.approx(math.radians(deg), abs=1e-12)
    assert np.allclose(np.diff(traj.t), 1.0 / RATE)


def _arc_distance(q: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Angle (rad) from each sample to the great arc q0 -> q1 (SciPy)."""
    r0 = Rotation.from_quat(q0)
    omega = (Rotation.from_quat(q1) * r0.inv()).as_rotvec()
    rel = (Rotation.from_quat(q) * r0.inv()).as_rotvec()
    axis = omega / np.linalg.norm(omega)
    along = rel @ axis
    perp = np.linalg.norm(rel - along[:, None] * axis, axis=1)
    beyond = np.maximum(0, np.maximum(-along, along - np.linalg.norm(omega)))
    return perp + beyond


def test_camera_follows_the_great_arc_and_euler_interpolation_does_not(
    geom: GimbalGeometry,
) -> None:
    a, b = ypr(-60.0, 10.0, 20.0), ypr(80.0, 50.0, -40.0)
    start = np.radians([-60.0, 10.0, 20.0])
    traj = plan(geom, start, [b], rate_hz=RATE)
    assert _arc_distance(traj.quaternions, a.as_xyzw(), b.as_xyzw()).max() <= 1e-9
    # the lecture's point: linear interpolation of the Euler angles is another path
    s = np.linspace(0.0, 1.0, 101)[:, None]
    euler = (1 - s) * start + s * np.radians([80.0, 50.0, -40.0])
    off = _arc_distance(fk(geom, euler).as_xyzw(), a.as_xyzw(), b.as_xyzw())
    assert off.max() > 0.1


def _random_orientation(draw: st.DrawFn) -> Quaternion:
    # a box the great arcs between its corners mostly stay inside (yaw ±170°, pitch ±100°,
    # roll ±150°): about 9 in 10 tours are planned; the refusals are checked by hand below
    yaw = draw(st.floats(-120.0, 120.0))
    pitch = draw(st.floats(-80.0, 80.0))
    roll = draw(st.floats(-110.0, 110.0))
    return ypr(yaw, pitch, roll)


@st.composite
def tours(draw: st.DrawFn) -> list[Waypoint]:
    n = draw(st.integers(1, 4))
    out = []
    for _ in range(n):
        hold = draw(st.sampled_from([0.0, 0.0, 0.1]))
        speed = draw(st.sampled_from([None, None, math.radians(40.0)]))
        out.append(Waypoint(_random_orientation(draw), hold=hold, speed=speed))
    return out


def _arc_meets_a_limit(geom: GimbalGeometry, wps: list[Waypoint], k: int) -> bool:
    """Whether the shortest great arc into waypoint ``k`` (from the one before, or from the
    start pose, identity) passes an orientation where not both SciPy Euler branches are inside
    the limits: elsewhere either branch could be followed all along, so nothing is refused."""
    from scipy.spatial.transform import Slerp

    start = Rotation.identity() if k == 0 else Rotation.from_quat(wps[k - 1].orientation.as_xyzw())
    end = Rotation.from_quat(wps[k].orientation.as_xyzw())
    arc = Slerp([0.0, 1.0], Rotation.concatenate([start, end]))(np.linspace(0.0, 1.0, 721))
    for q in arc.as_quat():
        branches = scipy_branches("ZYX", q)
        inside = [
            all(
                lo - 1e-10 <= a <= hi + 1e-10
                for a, lo, hi in zip(b, geom.lower, geom.upper, strict=True)
            )
            for b in branches
        ]
        if not all(inside):
            return True
    return False


@settings(max_examples=50, deadline=None)
@given(tours(), st.booleans())
def test_random_tours_pass_check(geom: GimbalGeometry, wps: list[Waypoint], smooth: bool) -> None:
    if smooth:  # holds only at the end (smooth mode refuses others): most examples get planned
        wps = [*(Waypoint(w.orientation, speed=w.speed) for w in wps[:-1]), wps[-1]]
    try:
        traj = plan(
            geom,
            np.zeros(3),
            wps,
            rate_hz=100.0,
            smooth=smooth,
            max_camera_speed=math.radians(150.0),
        )
    except LimitError as exc:  # a flip the limits forbid: refused with the numbers
        event("refused: limits")
        assert exc.waypoint is not None and exc.joint in geom.names
        if not smooth:  # the great arc to that waypoint must meet a limit somewhere
            assert _arc_meets_a_limit(geom, wps, exc.waypoint), str(exc)
        return
    except PlanError as exc:
        event("refused: smooth rule")
        # the rules of smooth mode, by hand: no hold before the last waypoint, no waypoint
        # repeating the orientation before it (SciPy's angle; the first follows the start pose)
        holds = [i for i, w in enumerate(wps[:-1]) if w.hold > 0]
        quats = [Quaternion.identity().as_xyzw()] + [w.orientation.as_xyzw() for w in wps]
        repeats = [i for i in range(len(wps)) if angle_between(quats[i], quats[i + 1]) < 1e-9]
        assert smooth and (holds or repeats), str(exc)
        return
    event("planned")
    # independent of check(): every sample inside the ranges, quaternions = SciPy FK
    assert np.all(traj.joints >= geom.lower - 1e-10) and np.all(traj.joints <= geom.upper + 1e-10)
    assert (
        angle_between(Rotation.from_euler("ZYX", traj.joints).as_quat(), traj.quaternions).max()
        < 1e-9
    )
    traj.check()
    assert np.allclose(traj.joints[0], 0.0, atol=1e-12)
    assert float(angle_between(traj.quaternions[-1], wps[-1].orientation.as_xyzw())) < 1e-9
    assert np.allclose(traj.velocities[-1], 0.0)


def test_check_fails_on_hand_made_trajectories(geom: GimbalGeometry) -> None:
    good = plan(geom, np.zeros(3), [ypr(60.0, 20.0, 0.0)], rate_hz=100.0)
    good.check()
    n = len(good)

    def variant(
        joints: np.ndarray | None = None,
        t: np.ndarray | None = None,
        vel: np.ndarray | None = None,
        quats: np.ndarray | None = None,
        cap: float | None = None,
    ) -> Trajectory:
        j = good.joints.copy() if joints is None else joints
        return Trajectory(
            geom,
            good.t.copy() if t is None else t,
            fk(geom, j).as_xyzw() if quats is None else quats,
            j,
            good.velocities.copy() if vel is None else vel,
            good.waypoint.copy(),
            cap,
        )

    fast = good.joints.copy()
    fast[n // 2 :, 0] += math.radians(5.0)  # a 5 deg step in 10 ms: 500 deg/s
    with pytest.raises(LimitError, match="speed") as info:
        variant(fast).check()
    assert info.value.joint == "yaw" and info.value.waypoint == 0
    squeezed = good.t * 0.5  # the same path in half the time: 4x the acceleration
    with pytest.raises(LimitError, match=r"speed|acceleration"):
        variant(t=squeezed).check()
    far = good.joints.copy()
    far[:, 1] = np.linspace(0.0, math.radians(120.0), n)
    with pytest.raises(LimitError, match="outside") as info:
        variant(far).check()
    assert info.value.joint == "pitch"
    with pytest.raises(PlanError, match="quaternion differs"):
        variant(quats=np.roll(good.quaternions, 5, axis=0)).check()
    with pytest.raises(LimitError, match="camera speed"):
        variant(cap=math.radians(10.0)).check()
    with pytest.raises(LimitError, match="stored velocity"):
        variant(vel=good.velocities * 3.0).check()


def test_user_duration_min_jerk_and_the_shortest_feasible(geom: GimbalGeometry) -> None:
    target = Waypoint(ypr(90.0, 0.0, 0.0), duration=0.5)
    with pytest.raises(
        LimitError, match=r"waypoint 0, joint 'yaw': duration .* breaks the speed"
    ) as info:
        plan(geom, np.zeros(3), [target], rate_hz=RATE)
    text = str(info.value)
    assert info.value.waypoint == 0 and info.value.joint == "yaw"
    shortest = float(text.split("shortest feasible duration is ")[1].split(" s")[0])
    d = math.radians(90.0)
    expect = max(
        1.875 * d / geom.max_speeds[0], math.sqrt(10 / math.sqrt(3) * d / geom.max_accels[0])
    )
    assert expect / LIMIT_SCALE <= shortest <= expect / LIMIT_SCALE + 0.002
    traj = plan(geom, np.zeros(3), [Waypoint(ypr(90.0, 0.0, 0.0), duration=shortest)], rate_hz=RATE)
    assert traj.duration == pytest.approx(math.ceil(shortest * RATE - 1e-9) / RATE)
    # minimum jerk: the peak speed is 1.875 Δ / T, reached half way
    peak = np.abs(traj.velocities[:, 0]).max()
    assert peak == pytest.approx(1.875 * d / traj.duration, rel=1e-2)
    slow = plan(geom, np.zeros(3), [Waypoint(ypr(90.0, 0.0, 0.0), duration=3.0)], rate_hz=RATE)
    assert slow.duration == pytest.approx(3.0)


def test_camera_speed_cap(geom: GimbalGeometry) -> None:
    cap = math.radians(45.0)
    traj = plan(geom, np.zeros(3), [ypr(90.0, 0.0, 0.0)], rate_hz=RATE, max_camera_speed=cap)
    speed = angle_between(traj.quaternions[:-1], traj.quaternions[1:]) * RATE
    assert speed.max() <= cap * (1 + 1e-9)
    assert traj.duration >= textbook(math.radians(90.0), cap, geom.max_accels[0])
    per_wp = plan(geom, np.zeros(3), [Waypoint(ypr(90.0, 0.0, 0.0), speed=cap)], rate_hz=RATE)
    assert per_wp.duration == pytest.approx(traj.duration)


def test_near_gimbal_lock_the_path_slows_down_and_keeps_every_limit() -> None:
    g = GimbalGeometry.from_values(
        "ZYX",
        max_speeds=[math.pi] * 3,
        max_accels=[4 * math.pi] * 3,
        min_angles=[-math.pi, -90 * DEG, -math.pi],
        max_angles=[math.pi, 90 * DEG, math.pi],
        continuous=[True, False, True],
        names=["yaw", "pitch", "roll"],
    )
    base = ypr(0.0, 90.0 - 0.01, 0.0)  # the arc passes 0.01 deg from pointing straight down
    qa = Quaternion.from_rotvec([-30 * DEG, 0.0, 0.0]) * base
    qb = Quaternion.from_rotvec([30 * DEG, 0.0, 0.0]) * base
    start = ik(g, qa, np.radians([-90.0, 60.0, -90.0]))
    assert np.allclose(np.degrees(start), [-90.0, 60.0, -90.0], atol=0.02)
    traj = plan(g, start, [qb], rate_hz=RATE, max_camera_speed=math.radians(90.0))
    traj.check()
    speed = angle_between(traj.quaternions[:-1], traj.quaternions[1:]) * RATE
    assert speed.max() > math.radians(60.0)
    mid = len(speed) // 2
    assert speed[mid - 5 : mid + 5].min() < math.radians(1.0)  # nearly stopped at the lock
    # yaw and roll turn about 180 deg there, at their limits: about 1.25 s, not much more
    assert abs(traj.joints[-1, 0] - traj.joints[0, 0]) == pytest.approx(math.pi, abs=0.01)
    assert 1.25 < traj.duration < 3.0


def test_holds_zero_moves_and_at(geom: GimbalGeometry) -> None:
    wps = [
        Waypoint(ypr(30.0, 0.0, 0.0), hold=0.5),
        ypr(30.0, 0.0, 0.0),
        Waypoint(ypr(0.0, 0.0, 0.0)),
    ]
    traj = plan(geom, np.zeros(3), wps, rate_hz=100.0)
    back = plan(geom, np.zeros(3), [ypr(30.0, 0.0, 0.0)], rate_hz=100.0)
    assert traj.duration == pytest.approx(2 * back.duration + 0.5, abs=0.021)
    held = traj.joints[traj.waypoint == 0]
    assert np.allclose(held[-10:], held[-1])
    first = traj.at(0.0)
    assert np.allclose(first.joints, 0.0) and np.allclose(first.quaternion, [0, 0, 0, 1])
    end = traj.at(traj.duration + 5.0)
    assert np.allclose(end.joints, traj.joints[-1]) and np.allclose(end.velocity, 0.0)
    k = 37
    mid = traj.at(0.5 * (traj.t[k] + traj.t[k + 1]))
    assert np.allclose(mid.joints, 0.5 * (traj.joints[k] + traj.joints[k + 1]))
    with pytest.raises(
        InputError, match=r"Trajectory\.at: t must be a finite time >= 0 s, got -1\.0"
    ):
        traj.at(-1.0)
    still = plan(geom, np.zeros(3), [Quaternion.identity()], rate_hz=100.0)
    assert len(still) == 1 and still.duration == 0.0


def test_smooth_mode_passes_through_without_stopping(geom: GimbalGeometry) -> None:
    wps = [ypr(60.0, 20.0, 0.0), ypr(100.0, -20.0, 10.0), ypr(30.0, 10.0, -10.0)]
    stop = plan(geom, np.zeros(3), wps, rate_hz=RATE)
    smooth = plan(geom, np.zeros(3), wps, rate_hz=RATE, smooth=True)
    smooth.check()
    assert smooth.duration < stop.duration
    for k in range(2):  # near each intermediate waypoint the camera is still moving
        near = angle_between(smooth.quaternions, wps[k].as_xyzw())
        i = int(np.argmin(near))
        step = float(angle_between(smooth.quaternions[i], smooth.quaternions[i + 1]))
        assert near[i] <= step and step * RATE > math.radians(10.0)
    assert float(angle_between(smooth.quaternions[-1], wps[-1].as_xyzw())) < 1e-9
    # C2: the second difference of the joints has no jumps beyond the acceleration limit
    acc = np.diff(smooth.joints, 2, axis=0) * RATE**2
    assert np.all(np.abs(np.diff(acc, axis=0)) <= 2 * geom.max_accels)
    with pytest.raises(PlanError, match="waypoint 0: duration"):
        plan(geom, np.zeros(3), [Waypoint(wps[0], duration=2.0)], smooth=True)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rate_hz": 0.0}, "rate_hz"),
        ({"rate_hz": math.nan}, "rate_hz"),
        ({"max_camera_speed": -1.0}, "max_camera_speed"),
        ({"start_joints": [0.0, math.nan, 0.0]}, "start_joints"),
        ({"waypoints": []}, "at least one"),
        ({"waypoints": [Waypoint(Quaternion.identity(), hold=-1.0)]}, "waypoint 0: hold"),
        ({"waypoints": [ypr(10, 0, 0), Waypoint(ypr(20, 0, 0), duration=0.0)]}, "waypoint 1"),
        ({"waypoints": [Waypoint(ypr(20, 0, 0), duration=1.0, speed=1.0)]}, "not both"),
        ({"waypoints": ["up"]}, "waypoint 0: expected a Waypoint"),
    ],
)
def test_bad_input_is_refused_before_anything(
    geom: GimbalGeometry, kwargs: dict, match: str
) -> None:
    args = {"start_joints": np.zeros(3), "waypoints": [ypr(10.0, 0.0, 0.0)]}
    args.update(kwargs)
    with pytest.raises(PlanError, match=match):
        plan(geom, args.pop("start_joints"), args.pop("waypoints"), **args)


def test_limit_errors_name_waypoint_and_joint(geom: GimbalGeometry) -> None:
    with pytest.raises(
        LimitError, match=r"joint 'pitch': start angle 120\.000 deg is outside"
    ) as info:
        plan(geom, np.radians([0.0, 120.0, 0.0]), [ypr(10.0, 0.0, 0.0)])
    assert info.value.joint == "pitch" and "120.000 deg" in str(info.value)
    narrow = GimbalGeometry.from_values(
        "ZYX",
        max_speeds=[1, 1, 1],
        max_accels=[1, 1, 1],
        min_angles=[-math.pi, -30 * DEG, -math.pi],
        max_angles=[math.pi, 30 * DEG, math.pi],
        names=["yaw", "pitch", "roll"],
    )
    with pytest.raises(
        LimitError,
        match=r"waypoint 1, joint 'pitch': .* is out of reach: pitch would need 50\.000 deg, "
        r"outside its range \[-30\.000, 30\.000\]",
    ) as info:
        plan(narrow, np.zeros(3), [ypr(10.0, 0.0, 0.0), ypr(0.0, 50.0, 0.0)])
    assert info.value.waypoint == 1 and info.value.joint == "pitch"
    assert "30.000" in str(info.value)


def _lock_gimbal() -> GimbalGeometry:
    """Pitch limited to ±90 deg: at the lock no branch with pitch beyond 90 deg helps."""
    return GimbalGeometry.from_values(
        "ZYX",
        max_speeds=[math.pi] * 3,
        max_accels=[4 * math.pi] * 3,
        min_angles=[-math.pi, -90 * DEG, -math.pi],
        max_angles=[math.pi, 90 * DEG, math.pi],
        continuous=[True, False, True],
        names=["yaw", "pitch", "roll"],
    )


def test_leaving_the_lock_turns_the_aligned_joints_in_place_first(geom: GimbalGeometry) -> None:
    down = np.radians([0.0, 90.0, 0.0])  # straight down, yaw 0
    traj = plan(geom, down, [ypr(90.0, 60.0, 0.0)], rate_hz=RATE)
    traj.check()
    start_q = fk(geom, down).as_xyzw()
    still = angle_between(traj.quaternions, start_q) <= 1e-9
    first_move = int(np.argmin(still))  # the camera waits while yaw and roll turn together
    assert first_move > 10
    turned = np.degrees(traj.joints[first_move - 1])
    assert turned[0] == pytest.approx(45.0, abs=0.1) and turned[2] == pytest.approx(45.0, abs=0.1)
    assert np.allclose(np.degrees(traj.joints[-1]), [90.0, 60.0, 0.0], atol=1e-9)
    assert traj.paths == ("shortest",)
    # a duration cannot be kept through that stop on the arc, so the joint-space line (no stop)
    # is taken: exactly 3 s, inside every limit, ending at the target
    timed = plan(geom, down, [Waypoint(ypr(90.0, 60.0, 0.0), duration=3.0)], rate_hz=RATE)
    timed.check()
    assert timed.paths == ("joint",) and timed.duration == pytest.approx(3.0, abs=1 / RATE)
    assert float(angle_between(timed.quaternions[-1], ypr(90.0, 60.0, 0.0).as_xyzw())) < 1e-9


def test_crossing_the_lock_exactly_stops_there_and_turns_in_place() -> None:
    g = _lock_gimbal()
    lock = ypr(0.0, 90.0, 0.0)
    qa = Quaternion.from_rotvec([-30 * DEG, 0.0, 0.0]) * lock
    qb = Quaternion.from_rotvec([30 * DEG, 0.0, 0.0]) * lock
    start = ik(g, qa, np.zeros(3))
    traj = plan(g, start, [qb], rate_hz=RATE)
    traj.check()
    at_lock = angle_between(traj.quaternions, lock.as_xyzw()) <= 1e-9
    assert at_lock.sum() > 0.5 * RATE  # the 180 deg turn in place takes > 1 s
    yaw = np.degrees(traj.joints[at_lock, 0])
    assert yaw.max() - yaw.min() == pytest.approx(180.0, abs=0.01)
    assert _arc_distance(traj.quaternions, qa.as_xyzw(), qb.as_xyzw()).max() <= 1e-9
    # rest-to-rest: 30 deg of pitch each side, a 180 deg turn of yaw and roll in between
    v, a = math.pi, 4 * math.pi
    expect = 2 * textbook(math.radians(30.0), v, a) + textbook(math.pi, v, a)
    assert expect <= traj.duration <= expect * 1.01 + 1 / RATE


def test_spinning_about_the_optical_axis_at_the_lock(geom: GimbalGeometry) -> None:
    traj = plan(geom, np.radians([0.0, 90.0, 0.0]), [ypr(90.0, 90.0, 0.0)], rate_hz=RATE)
    traj.check()
    # the policy holds the outer joint (yaw) and the inner one (roll) takes the whole turn
    assert np.allclose(traj.joints[:, 0], 0.0, atol=1e-9)
    assert math.degrees(traj.joints[-1, 2]) == pytest.approx(-90.0, abs=1e-6)


def test_a_half_turn_follows_one_consistent_arc(geom: GimbalGeometry) -> None:
    # straight up to straight down: 180 deg, the shortest arc is ambiguous; the samples must
    # still follow one arc with the joints moving one way
    traj = plan(geom, np.radians([20.0, -90.0, 0.0]), [ypr(20.0, 90.0, 0.0)], rate_hz=RATE)
    traj.check()
    pitch = traj.joints[:, 1]
    assert np.all(np.diff(pitch) >= -1e-9) or np.all(np.diff(pitch) <= 1e-9)
    assert abs(pitch[-1] - pitch[0]) == pytest.approx(math.pi, abs=1e-9)


def test_ending_exactly_at_the_lock_keeps_the_joints_smooth(geom: GimbalGeometry) -> None:
    target = ypr(34.7, -90.0, 101.2)  # only yaw − roll is defined there
    traj = plan(geom, np.zeros(3), [target], rate_hz=RATE)
    traj.check()
    assert float(angle_between(traj.quaternions[-1], target.as_xyzw())) < 1e-9
    # the last step continues the approach (no kink from the free split at the lock)
    step = np.abs(np.diff(traj.joints[-4:], axis=0)).max(axis=0)
    assert np.all(step <= geom.max_speeds / RATE)
