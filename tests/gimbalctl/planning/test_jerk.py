"""Jerk-limited planned moves (``max_jerk_deg_s3`` on every joint).

Independent truth: Ruckig's own durations for the same rest-to-rest moves (the jerk-limited
optimum for one joint; its joint-space duration for three), finite differences of the sampled
joints against the limits written in the TOML file, SciPy for the great arc, and the closed
form of the minimum-jerk profile's peak jerk (60 D / T³).
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl import Quaternion, Waypoint, load_config
from gimbalctl.errors import LimitError
from gimbalctl.gimbal import geometry_from_config
from gimbalctl.planning.jerk import scurve
from gimbalctl.planning.planner import LIMIT_SCALE, plan

from .conftest import CONFIG, ypr
from .test_pathchoice import off_great_circle, random_pairs

ruckig = pytest.importorskip("ruckig")

RATE = 200.0
JERK_DEG = 3600.0


def jerk_config(tmp_path: Path, jerk_deg: float = JERK_DEG) -> Path:
    """config/gimbal.toml with ``max_jerk_deg_s3 = jerk_deg`` on every joint."""
    text = re.sub(r"\nmax_jerk_deg_s3 = [^\n]*", "", CONFIG.read_text())
    text = text.replace(
        "max_accel_deg_s2 = 720.0", f"max_accel_deg_s2 = 720.0\nmax_jerk_deg_s3 = {jerk_deg}"
    )
    path = tmp_path / "jerk.toml"
    path.write_text(text)
    return path


@pytest.fixture
def jerk_setup(tmp_path):
    path = jerk_config(tmp_path)
    with path.open("rb") as f:
        tables = tomllib.load(f)
    geom = geometry_from_config(load_config(path, env={}))
    assert geom.jerk_configured
    return geom, tables


def toml_limits(tables: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    joints = tables["joint"]
    return tuple(
        np.radians([j[k] for j in joints])
        for k in ("max_speed_deg_s", "max_accel_deg_s2", "max_jerk_deg_s3")
    )


def finite_differences(traj) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    dt = 1.0 / RATE
    return (
        np.diff(traj.joints, 1, axis=0) / dt,
        np.diff(traj.joints, 2, axis=0) / dt**2,
        np.diff(traj.joints, 3, axis=0) / dt**3,
    )


def ruckig_duration(start, target, v, a, j) -> float:
    n = len(start)
    inp = ruckig.InputParameter(n)
    inp.current_position, inp.target_position = list(start), list(target)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(v), list(a), list(j)
    out = ruckig.Trajectory(n)
    ruckig.Ruckig(n).calculate(inp, out)
    return float(out.duration)


def test_the_s_curve_is_ruckigs_optimum_and_keeps_its_bounds() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        d, v, a, j = (
            rng.uniform(0.001, 5),
            rng.uniform(0.1, 5),
            rng.uniform(0.1, 20),
            rng.uniform(0.5, 200),
        )
        curve = scurve(d, v, a, j)
        assert curve.duration == pytest.approx(ruckig_duration([0], [d], [v], [a], [j]), rel=1e-9)
        t = np.linspace(0.0, curve.duration, 4001)
        pos, vel, acc = curve.sample(t)
        assert pos[0] == 0.0 and pos[-1] == pytest.approx(d, abs=1e-12)
        assert vel[0] == vel[-1] == 0.0 and acc[0] == 0.0 and abs(acc[-1]) < 1e-12
        assert vel.max() <= v * (1 + 1e-12) and np.abs(acc).max() <= a * (1 + 1e-12)
        assert (np.abs(np.diff(acc)) / np.diff(t)).max() <= j * (1 + 1e-6)
        mid = 0.5 * (vel[1:] + vel[:-1])  # the position integrates the speed
        assert np.abs(np.diff(pos) - mid * np.diff(t)).max() < 1e-6 * d


@pytest.mark.parametrize("joint", [0, 1, 2])
@pytest.mark.parametrize("distance_deg", [2.0, 30.0, 95.0])
def test_single_joint_moves_are_within_2_percent_of_ruckig(jerk_setup, joint, distance_deg) -> None:
    geom, tables = jerk_setup
    v, a, j = toml_limits(tables)
    start = np.zeros(3)
    target = np.zeros(3)
    target[joint] = math.radians(distance_deg)
    q = Rotation.from_euler("ZYX", target).as_quat()
    traj = plan(geom, start, [Quaternion.from_xyzw(q)], rate_hz=RATE)
    traj.check()
    best = ruckig_duration([0.0], [target[joint]], [v[joint]], [a[joint]], [j[joint]])
    assert best <= traj.duration <= 1.02 * best


def test_random_jerk_limited_moves_keep_every_limit_and_start_and_stop_smoothly(jerk_setup):
    geom, tables = jerk_setup
    v, a, j = toml_limits(tables)
    worst = 0.0
    for start, target_joints in random_pairs(30, seed=21):
        target = Rotation.from_euler("ZYX", target_joints).as_quat()
        traj = plan(geom, start, [Quaternion.from_xyzw(target)], rate_hz=RATE)
        traj.check()  # includes the finite-difference jerk (traj.jerk_limited)
        assert traj.jerk_limited
        fv, fa, fj = finite_differences(traj)
        assert np.all(np.abs(fv) <= v * (1 + 1e-9)) and np.all(np.abs(fa) <= a * (1 + 1e-9))
        worst = max(worst, float((np.abs(fj) / j).max()))
        # zero acceleration at the start and at the stop: it builds up at most at the jerk
        # limit (the second difference at sample k covers t <= (k + 1) dt)
        dt = 1.0 / RATE
        assert np.all(np.abs(fa[0]) <= j * 2 * dt) and np.all(np.abs(fa[-1]) <= j * 2 * dt)
        if traj.paths[0] in ("shortest", "long"):
            q0 = Rotation.from_euler("ZYX", start).as_quat()
            assert off_great_circle(traj.quaternions[1:-1], q0, target) < 1e-7
        # never faster than Ruckig's joint-space optimum between the same joints
        assert traj.duration >= ruckig_duration(start, traj.joints[-1], v, a, j) * 0.999
    assert worst <= 1.0 + 1e-9


def test_every_waypoint_stop_is_smooth(jerk_setup) -> None:
    geom, tables = jerk_setup
    _, _, j = toml_limits(tables)
    wps = [ypr(40, 10, 0), ypr(-20, 30, 20), ypr(0, 0, 0)]
    traj = plan(geom, np.zeros(3), wps, rate_hz=RATE)
    traj.check()
    _, fa, _ = finite_differences(traj)
    dt = 1.0 / RATE
    for k in range(len(wps) - 1):
        last = int(np.flatnonzero(traj.waypoint == k)[-1])  # the arrival at waypoint k
        assert np.all(np.abs(traj.velocities[last]) <= j * dt * dt)
        assert np.all(np.abs(fa[last - 1]) <= j * 2 * dt)


def test_smooth_mode_is_jerk_limited_too(jerk_setup) -> None:
    geom, tables = jerk_setup
    _, _, j = toml_limits(tables)
    wps = [ypr(40, 10, 0), ypr(-20, 30, 20), ypr(0, 0, 0)]
    traj = plan(geom, np.zeros(3), wps, rate_hz=RATE, smooth=True)
    traj.check()
    assert traj.paths == ("spline",) * 3
    assert (np.abs(finite_differences(traj)[2]) / j).max() <= 1.0 + 1e-9


def test_a_duration_too_short_for_the_jerk_limit_says_so(tmp_path) -> None:
    # one joint, 0.1 rad in a minimum-jerk profile: its peak jerk is 60 D / T³, so with a
    # jerk limit of 1 rad/s³ (57.3 deg/s³) the shortest duration is ∛(60 · 0.1 / 1) s
    geom = geometry_from_config(load_config(jerk_config(tmp_path, math.degrees(1.0)), env={}))
    shortest = (60 * 0.1 / (1.0 * LIMIT_SCALE)) ** (1 / 3)
    with pytest.raises(LimitError, match=r"breaks the jerk limit 57\.296 deg/s³") as info:
        plan(geom, np.zeros(3), [Waypoint(ypr(math.degrees(0.1), 0, 0), duration=1.0)])
    reported = float(re.search(r"shortest feasible duration is ([\d.]+) s", str(info.value))[1])
    assert reported == pytest.approx(shortest, rel=0.01)
    traj = plan(geom, np.zeros(3), [Waypoint(ypr(math.degrees(0.1), 0, 0), duration=reported)])
    traj.check()


def test_without_the_key_planned_moves_are_not_jerk_limited(tmp_path) -> None:
    path = tmp_path / "nojerk.toml"
    path.write_text(re.sub(r"\nmax_jerk_deg_s3 = [^\n]*", "", CONFIG.read_text()))
    geom = geometry_from_config(load_config(path, env={}))
    traj = plan(geom, np.zeros(3), [ypr(60, 0, 0)], rate_hz=RATE)
    assert not traj.jerk_limited and not geom.jerk_configured
    # today's time-optimal trapezoid: 60 deg at 180 deg/s and 720 deg/s², at LIMIT_SCALE
    v, a = math.radians(180.0) * LIMIT_SCALE, math.radians(720.0) * LIMIT_SCALE
    expect = math.radians(60.0) / v + v / a
    assert expect <= traj.duration <= expect + 1.0 / RATE
