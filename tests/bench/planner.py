"""Planner benchmark: planning time against the tour's own duration, and planned durations
against TOPP-RA (toppra, the bench-only dependency) on the same paths and limits.

Run from the repository root: ``python tests/bench/planner.py``. Not a test (no assertions):
it prints the figures and the goals they are read against.

1. A 10-waypoint tour of the default gimbal (config/gimbal.toml), sampled at 200 Hz: the
   median wall time of ``plan`` over several rounds, as a fraction of the tour's duration
   (goal <= 1 %).
2. For every segment of that tour and for paths passing 1° ... 1e-6° from gimbal lock (pitch
   limited to ±90°, so the yaw and roll must swing round there; at 0° the camera stops at the
   lock while they turn in place), and from pointing straight down, the time-optimal duration of
   the same geometric path under the same joint limits from TOPP-RA, against
   - ours: :func:`gimbalctl.planning.timing.time_optimal` on our grid at the full limits, and
   - planned: ``plan(...).duration`` (limits at LIMIT_SCALE, rounded up to whole periods).
   TOPP-RA gets the path as an exact evaluator (our IK of the great arc and the analytic IK
   Jacobian) on our grid ("same grid"), and on a uniform grid of 1000 points ("uniform").
   Goal: planned <= 1.02 x TOPP-RA.
"""

from __future__ import annotations

import gc
import math
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import gimbalctl as g  # noqa: E402
from gimbalctl.gimbal import geometry_from_config  # noqa: E402
from gimbalctl.planning.arcpath import GridPath, slerp_paths  # noqa: E402
from gimbalctl.planning.jacobian import path_derivatives  # noqa: E402
from gimbalctl.planning.kinematics import ik_nearest  # noqa: E402
from gimbalctl.planning.timing import grid_times, time_optimal  # noqa: E402
from gimbalctl.rotation import kernels as qk  # noqa: E402

RATE = 200.0


def ypr(y: float, p: float, r: float) -> g.Quaternion:
    return g.Quaternion.from_euler("ZYX", [y, p, r], degrees=True)


TOUR = [
    ypr(90, 20, 0),
    ypr(150, -30, 10),
    ypr(20, 45, -20),
    ypr(-30, 85, 0),
    ypr(-100, 60, 30),
    ypr(0, -60, -45),
    ypr(-150, 10, 60),
    ypr(-60, 88, 0),
    ypr(30, -20, -40),
    ypr(0, 0, 0),
]


def default_geometry() -> g.GimbalGeometry:
    return geometry_from_config(g.load_config(ROOT / "config" / "gimbal.toml", env={}))


def lock_geometry() -> g.GimbalGeometry:
    return g.GimbalGeometry.from_values(
        "ZYX",
        max_speeds=[math.pi] * 3,
        max_accels=[4 * math.pi] * 3,
        min_angles=[-math.pi, -math.pi / 2, -math.pi],
        max_angles=[math.pi, math.pi / 2, math.pi],
        continuous=[True, False, True],
        names=["yaw", "pitch", "roll"],
    )


class ExactPath:
    """Our geometric path (great arc + continuous IK) as a toppra path: exact values and
    analytic derivatives at any s."""

    def __init__(self, geom: g.GimbalGeometry, path: GridPath) -> None:
        self.geom, self.p = geom, path

    def __call__(self, ss, order: int = 0):
        ss = np.atleast_1d(np.asarray(ss, dtype=float))
        p = self.p
        i = np.clip(np.searchsorted(p.s, ss, side="right") - 1, 0, len(p.s) - 2)
        delta = ss - p.s[i]
        frac = (delta / (p.s[i + 1] - p.s[i]))[:, None]
        if p.omega is None:  # a turn in place at gimbal lock: a straight joint line
            return [p.joints[i] + frac * (p.joints[i + 1] - p.joints[i]), p.dq[i], p.ddq[i]][order]
        quats = qk.multiply(qk.from_rotvec(delta[:, None] * p.omega), p.quats[i])
        guess = p.joints[i] + frac * (p.joints[i + 1] - p.joints[i])
        joints, _ = ik_nearest(self.geom, quats, guess)
        if order == 0:
            return joints
        dq, ddq, regular = path_derivatives(self.geom, joints, p.omega)
        fill = p.dq if order == 1 else p.ddq
        out = dq if order == 1 else ddq
        out[~regular] = (fill[i] + frac * (fill[i + 1] - fill[i]))[~regular]
        return out

    @property
    def dof(self) -> int:
        return 3

    @property
    def path_interval(self):
        return np.array([self.p.s[0], self.p.s[-1]])

    @property
    def waypoints(self):
        return None

    def eval(self, ss):
        return self(ss, 0)

    def evald(self, ss):
        return self(ss, 1)

    def evaldd(self, ss):
        return self(ss, 2)


def toppra_duration(geom: g.GimbalGeometry, path: GridPath, gridpoints: np.ndarray) -> float:
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("ERROR")
    vlim = np.stack([-geom.max_speeds, geom.max_speeds], axis=1)
    alim = np.stack([-geom.max_accels, geom.max_accels], axis=1)
    cons = [
        constraint.JointVelocityConstraint(vlim),
        constraint.JointAccelerationConstraint(
            alim, discretization_scheme=constraint.DiscretizationType.Interpolation
        ),
    ]
    inst = algo.TOPPRA(
        cons, ExactPath(geom, path), gridpoints=gridpoints, parametrizer="ParametrizeConstAccel"
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sd = inst.compute_parameterization(0, 0)[1]
    if sd is None:
        return math.nan
    return float(grid_times(gridpoints, np.maximum(sd, 0.0) ** 2)[-1])


def planning_time() -> None:
    geom = default_geometry()
    start = np.zeros(3)
    traj = g.plan(geom, start, TOUR, rate_hz=RATE)
    times = []
    gc.disable()
    try:
        for _ in range(9):
            t0 = time.perf_counter()
            g.plan(geom, start, TOUR, rate_hz=RATE)
            times.append(time.perf_counter() - t0)
    finally:
        gc.enable()
    med = statistics.median(times)
    print("1. planning time, 10-waypoint tour at 200 Hz (default gimbal)")
    print(
        f"   tour duration {traj.duration:.3f} s, {len(traj)} samples; plan() median "
        f"{med * 1e3:.1f} ms [{min(times) * 1e3:.1f}-{max(times) * 1e3:.1f}] over 9 rounds"
    )
    print(f"   ratio plan time / tour duration = {med / traj.duration * 100:.2f} %  (goal <= 1 %)")


def compare(name: str, geom: g.GimbalGeometry, start: np.ndarray, q1: g.Quaternion) -> float:
    q0 = g.fk(geom, start).as_xyzw()
    paths = slerp_paths(geom, q0, q1.as_xyzw(), start)
    ours = same = uniform = 0.0
    for path in paths:  # arcs, and turns in place where the path touches the lock
        x = time_optimal(path.s, path.dq, path.ddq, geom.max_speeds, geom.max_accels)
        ours += float(grid_times(path.s, x)[-1])
        same += toppra_duration(geom, path, path.s)
        uniform += toppra_duration(geom, path, np.linspace(path.s[0], path.s[-1], 1000))
    planned = g.plan(geom, start, [q1], rate_hz=RATE).duration
    print(
        f"   {name:<30} {sum(len(p.s) for p in paths):>6} {same:8.4f} {uniform:8.4f}"
        f" {ours:8.4f} {planned:8.3f}"
        f"   {ours / same:6.4f} {planned / same:6.4f} {planned / uniform:6.4f}"
    )
    return planned / same


def topp_comparison() -> None:
    print("\n2. planned duration against TOPP-RA (same path, same joint limits, no camera cap)")
    print(
        f"   {'path':<30} {'grid':>6} {'TOPPRA':>8} {'uniform':>8} {'ours':>8} {'planned':>8}"
        f"   {'ours/T':>6} {'plan/T':>6} {'plan/U':>6}"
    )
    geom = default_geometry()
    ratios = []
    joints = np.zeros(3)
    for i, q in enumerate(TOUR):
        ratios.append(compare(f"tour segment {i}", geom, joints, q))
        joints = g.ik(geom, q, joints)
    lock = lock_geometry()
    for d in (1.0, 0.1, 0.01, 1e-3, 1e-6, 0.0):
        base = ypr(0.0, 90.0 - d, 0.0)
        qa = g.Quaternion.from_rotvec([math.radians(-30.0), 0.0, 0.0]) * base
        qb = g.Quaternion.from_rotvec([math.radians(30.0), 0.0, 0.0]) * base
        start = g.ik(lock, qa, np.radians([-90.0, 60.0, -90.0]))
        ratios.append(compare(f"60 deg arc {d:g} deg from lock", lock, start, qb))
    start = np.radians([30.0, 80.0, 10.0])
    ratios.append(compare("pitch 80->100 through lock", geom, start, ypr(30.0, 100.0, 10.0)))
    start = np.radians([0.0, 90.0, 0.0])
    ratios.append(compare("from straight down to 90,60,0", geom, start, ypr(90.0, 60.0, 0.0)))
    done = [r for r in ratios if math.isfinite(r)]
    print(f"   worst planned / TOPP-RA (same grid) = {max(done):.4f}  (goal <= 1.02); TOPP-RA "
          f"failed (nan: 'not controllable, or badly conditioned') on {len(ratios) - len(done)}")


if __name__ == "__main__":
    planning_time()
    topp_comparison()
