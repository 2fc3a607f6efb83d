"""Limit-aware path choice: shortest arc, long arc, via-orientations, joint-space line.

Independent truth: SciPy's Rotation (forward kinematics, rotation vectors) as the oracle for
orientations and great arcs, the joint ranges and limits read from config/gimbal.toml with
tomllib (not through the geometry), and textbook rest-to-rest durations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl import GimbalGeometry, Quaternion, Waypoint
from gimbalctl.errors import LimitError
from gimbalctl.planning.pathchoice import PATH_KINDS, long_arc_bound, long_joint_bound
from gimbalctl.planning.planner import LIMIT_SCALE, plan

from .conftest import DEG, angle_between, rest_to_rest, ypr

RATE = 100.0


def limits_from_toml(tables: dict) -> tuple[np.ndarray, ...]:
    """(lower, upper, speed, accel) in rad, rad/s, rad/s², straight from the TOML tables."""
    joints = tables["joint"]
    col = [np.radians([j[k] for j in joints]) for k in ("min_deg", "max_deg")]
    col += [np.radians([j[k] for j in joints]) for k in ("max_speed_deg_s", "max_accel_deg_s2")]
    return tuple(col)


def independent_check(traj, tables: dict) -> None:
    """The sampled joints against the TOML limits and the quaternions against SciPy's FK."""
    lower, upper, speed, accel = limits_from_toml(tables)
    j = traj.joints
    assert np.all(j >= lower - 1e-9) and np.all(j <= upper + 1e-9)
    dt = np.diff(traj.t)[:, None]
    v = np.diff(j, axis=0) / dt
    assert np.all(np.abs(v) <= speed * (1 + 1e-9))
    a = np.diff(v, axis=0) / dt[1:]
    assert np.all(np.abs(a) <= accel * (1 + 1e-9))
    scipy_q = Rotation.from_euler("ZYX", j).as_quat()
    assert angle_between(scipy_q, traj.quaternions).max() < 1e-9


def off_great_circle(quats: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> float:
    """Largest distance (rad) of the rotations R R0⁻¹ from the axis of R1 R0⁻¹ (SciPy)."""
    r0 = Rotation.from_quat(q0)
    axis = (Rotation.from_quat(q1) * r0.inv()).as_rotvec()
    axis /= np.linalg.norm(axis)
    rel = (Rotation.from_quat(quats) * r0.inv()).as_rotvec()
    return float(np.linalg.norm(np.cross(rel, axis), axis=1).max())


def jerk_from_toml(tables: dict) -> float | None:
    """The yaw's jerk limit (rad/s³, at LIMIT_SCALE as planned) from the TOML, or None."""
    yaw = tables["joint"][0]
    if "max_jerk_deg_s3" not in yaw:
        return None
    return math.radians(yaw["max_jerk_deg_s3"]) * LIMIT_SCALE


def random_pairs(n: int, seed: int = 11) -> list[tuple[np.ndarray, np.ndarray]]:
    """(start, target) joint angles, rad, inside the default ranges, pitch within ±80°."""
    rng = np.random.default_rng(seed)
    lo, hi = np.radians([-170.0, -80.0, -150.0]), np.radians([170.0, 80.0, 150.0])
    return [(rng.uniform(lo, hi), rng.uniform(lo, hi)) for _ in range(n)]


def test_sixty_random_reachable_pairs_are_all_planned(geom, config_tables) -> None:
    kinds = []
    for start, target_joints in random_pairs(60):
        target = Rotation.from_euler("ZYX", target_joints).as_quat()
        traj = plan(geom, start, [Quaternion.from_xyzw(target)], rate_hz=RATE)
        traj.check()
        independent_check(traj, config_tables)
        assert float(angle_between(traj.quaternions[-1], target)) < 1e-9
        assert np.allclose(traj.joints[0], start, atol=1e-12)
        (kind,) = traj.paths
        assert kind in PATH_KINDS
        if kind in ("shortest", "long"):
            q0 = Rotation.from_euler("ZYX", start).as_quat()
            assert off_great_circle(traj.quaternions[1:-1], q0, target) < 1e-7
        kinds.append(kind)
    # the old planner (shortest arc only) refused about 3 in 10: the others must show up
    assert kinds.count("shortest") < 55 and "long" in kinds


def test_the_yaw_swings_through_zero_on_the_long_arc(geom, config_tables) -> None:
    traj = plan(geom, np.radians([-160.0, 0.0, 0.0]), [ypr(160.0, 0.0, 0.0)], rate_hz=RATE)
    traj.check()
    independent_check(traj, config_tables)
    assert traj.paths == ("long",)
    yaw = np.degrees(traj.joints[:, 0])
    assert np.all(np.diff(yaw) >= -1e-9) and yaw[-1] == pytest.approx(160.0, abs=1e-9)
    assert np.allclose(traj.joints[:, 1:], 0.0, atol=1e-9)  # a pure yaw swing
    _, _, speed, accel = limits_from_toml(config_tables)
    jerk = jerk_from_toml(config_tables)
    expect = rest_to_rest(320.0 * DEG, speed[0] * LIMIT_SCALE, accel[0] * LIMIT_SCALE, jerk)
    assert expect <= traj.duration <= expect * 1.005 + 1.0 / RATE


def test_the_camera_speed_cap_holds_on_the_long_arc(geom, config_tables) -> None:
    cap = 120.0 * DEG
    traj = plan(
        geom, np.radians([-160.0, 0.0, 0.0]), [ypr(160.0, 0.0, 0.0)], RATE, max_camera_speed=cap
    )
    traj.check()
    jerk = jerk_from_toml(config_tables)
    expect = rest_to_rest(320.0 * DEG, cap * LIMIT_SCALE, 720.0 * DEG * LIMIT_SCALE, jerk)
    assert expect <= traj.duration <= expect * 1.005 + 1.0 / RATE


def test_a_slip_ring_yaw_keeps_unwrapping_on_the_shortest_arc() -> None:
    g = GimbalGeometry.from_values(
        "ZYX",
        max_speeds=[math.pi] * 3,
        max_accels=[4 * math.pi] * 3,
        min_angles=[-math.pi, -100 * DEG, -150 * DEG],
        max_angles=[math.pi, 100 * DEG, 150 * DEG],
        continuous=[True, False, False],
        names=["yaw", "pitch", "roll"],
    )
    traj = plan(g, np.radians([-160.0, 0.0, 0.0]), [ypr(160.0, 0.0, 0.0)], rate_hz=RATE)
    traj.check()
    assert traj.paths == ("shortest",)
    assert math.degrees(traj.joints[-1, 0]) == pytest.approx(-200.0, abs=1e-9)


def test_the_long_arc_bound_is_below_every_planned_long_arc(geom) -> None:
    # choose_segment skips the long arc when the shortest is faster than these bounds: they
    # must be true lower bounds (the planned long arcs here are all admissible ones)
    checked = 0
    for start, target_joints in random_pairs(40, seed=5):
        target = Rotation.from_euler("ZYX", target_joints).as_quat()
        traj = plan(geom, start, [Quaternion.from_xyzw(target)], rate_hz=RATE)
        if traj.paths != ("long",):
            continue
        q0 = Rotation.from_euler("ZYX", start).as_quat()
        long_angle = 2 * math.pi - float(angle_between(q0, target))
        assert long_arc_bound(geom, long_angle, None) <= traj.duration
        assert long_joint_bound(geom, q0, target, start) <= traj.duration
        checked += 1
    assert checked >= 3


# a pair whose two arcs are both blocked (found with the random pairs above)
BLOCKED_START = np.radians([157.0, 36.0, 12.4])
BLOCKED_TARGET = Rotation.from_euler("ZYX", np.radians([-75.9, -54.3, 141.0])).as_quat()


def test_when_both_arcs_are_blocked_the_joint_line_goes_round(geom, config_tables) -> None:
    traj = plan(geom, BLOCKED_START, [Quaternion.from_xyzw(BLOCKED_TARGET)], rate_hz=RATE)
    traj.check()
    independent_check(traj, config_tables)
    assert traj.paths == ("joint",)
    # a straight line in joint space (the camera leaves the great circle)
    j = traj.joints
    direction = (j[-1] - j[0]) / np.linalg.norm(j[-1] - j[0])
    off = (j - j[0]) - ((j - j[0]) @ direction)[:, None] * direction
    assert np.abs(off).max() < 1e-9
    q0 = Rotation.from_euler("ZYX", BLOCKED_START).as_quat()
    assert off_great_circle(traj.quaternions[1:-1], q0, BLOCKED_TARGET) > 1e-3


def test_with_a_duration_the_camera_stays_on_great_arcs_through_a_via(geom, config_tables):
    wp = Waypoint(Quaternion.from_xyzw(BLOCKED_TARGET), duration=4.0)
    traj = plan(geom, BLOCKED_START, [wp], rate_hz=RATE)
    traj.check()
    independent_check(traj, config_tables)
    assert traj.paths == ("via",)
    assert traj.duration == pytest.approx(4.0, abs=1.0 / RATE)
    # the via: the orientation at the middle of the joint line (SciPy), where the camera stops
    via = Rotation.from_euler("ZYX", 0.5 * (traj.joints[0] + traj.joints[-1])).as_quat()
    q0 = Rotation.from_euler("ZYX", BLOCKED_START).as_quat()
    to_via = angle_between(traj.quaternions, via)
    k = int(np.argmin(to_via))
    assert to_via[k] < 1e-3 and np.abs(traj.velocities[k]).max() < 0.01
    assert off_great_circle(traj.quaternions[1:k], q0, via) < 1e-7
    assert off_great_circle(traj.quaternions[k + 1 : -1], via, BLOCKED_TARGET) < 1e-7


def test_a_duration_too_short_for_every_path_names_the_shortest(geom) -> None:
    wp = Waypoint(Quaternion.from_xyzw(BLOCKED_TARGET), duration=0.2)
    with pytest.raises(LimitError, match=r"waypoint 0.*shortest feasible duration is \d"):
        plan(geom, BLOCKED_START, [wp], rate_hz=RATE)


# --- refusals ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("target", "joint", "asked", "span", "nearest"),
    [
        (ypr(0.0, 120.0, 0.0), "pitch", "120.000", "[-100.000, 100.000]", (0.0, 100.0, 0.0)),
        (ypr(180.0, 0.0, 0.0), "yaw", "180.000", "[-170.000, 170.000]", (170.0, 0.0, 0.0)),
        (ypr(0.0, 0.0, 170.0), "roll", "170.000", "[-150.000, 150.000]", (0.0, 0.0, 150.0)),
    ],
)
def test_an_unreachable_target_is_named_in_the_users_terms(
    geom, target, joint, asked, span, nearest
) -> None:
    label = "--ypr as typed"
    with pytest.raises(LimitError, match="out of reach") as info:
        plan(geom, np.zeros(3), [ypr(10.0, 0.0, 0.0), Waypoint(target, label=label)])
    err = info.value
    text = str(err)
    assert err.joint == joint and err.waypoint == 1
    assert f"{label} is out of reach: {joint} would need {asked} deg" in text
    assert f"outside its range {span} deg" in text
    names = ("yaw", "pitch", "roll")
    near = ", ".join(f"{n} {a:.3f}" for n, a in zip(names, nearest, strict=True))
    assert f"nearest reachable orientation is {near} deg" in text
    # the nearest reachable orientation is reachable, and as far as the text says (SciPy)
    away = float(
        angle_between(Rotation.from_euler("ZYX", nearest, degrees=True).as_quat(), target.as_xyzw())
    )
    assert f"({math.degrees(away):.3f} deg away)" in text
    plan(geom, np.zeros(3), [ypr(*nearest)])
    assert "\n" not in text and "sample" not in text and "path" not in text


def test_without_a_label_the_refusal_shows_the_quaternion_and_its_angles(geom) -> None:
    target = ypr(0.0, 120.0, 0.0)
    with pytest.raises(LimitError, match=r"orientation xyzw=\[0\. +0\.866025 0\. +0\.5 *\]"):
        plan(geom, np.zeros(3), [target])
    with pytest.raises(LimitError, match=r"\(yaw 0\.000, pitch 120\.000, roll 0\.000 deg\)"):
        plan(geom, np.zeros(3), [target], smooth=True)
