"""Planner benchmark: planning time against the tour's own duration, planned durations
against TOPP-RA and Ruckig (toppra, ruckig: the bench-only dependencies) on the same paths and
limits, and the path choice's refusal rate before and after.

Run from the repository root: ``python tests/bench/planner.py``. Not a test (no assertions):
it prints the figures and the goals they are read against. Every figure has its baseline
computed in the same run.

1. A 10-waypoint tour of the default gimbal (config/gimbal.toml), sampled at 200 Hz: the
   median wall time of ``plan`` over several rounds, as a fraction of the tour's duration
   (goal <= 1 %), with the shipped jerk limits and without them, and (``--baseline-tree
   DIR``) the planner of another source tree, e.g. main before this change, timed on the same
   tour in a subprocess, in blocks interleaved with ours.
2. For every segment of that tour and for paths passing 1° ... 1e-6° from gimbal lock (pitch
   limited to ±90°, so the yaw and roll must swing round there; at 0° the camera stops at the
   lock while they turn in place), and from pointing straight down, the time-optimal duration of
   the same geometric path under the same joint limits from TOPP-RA, against
   - ours: :func:`gimbalctl.planning.timing.time_optimal` on our grid at the full limits, and
   - planned: ``plan(...).duration`` (limits at LIMIT_SCALE, rounded up to whole periods).
   TOPP-RA gets the path as an exact evaluator (our IK of the great arc and the analytic IK
   Jacobian) on our grid ("same grid"), and on a uniform grid of 1000 points ("uniform").
   Goal: planned <= 1.02 x TOPP-RA. (Speed and acceleration only: the default gimbal
   without its jerk limits.)
3. Path choice over random reachable (start, target) pairs (joint angles inside the ranges,
   pitch within ±80°): refused by the shortest-arc-only planner (before: slerp_paths on the
   shortest arc, what plan() did) and by plan() now; the kinds taken; the durations now
   against before where both plan. No jerk limits (the old planner had none).
4. Jerk: with the shipped ``max_jerk_deg_s3``, the worst finite-difference jerk / limit of
   the sampled joints; single-joint moves against Ruckig's 1-DOF duration (goal <= 1.02);
   multi-joint moves against Ruckig's 3-DOF joint-space duration between the same joints (the
   great arc costs a little); and what jerk limiting costs us on the arc (jerk plan / speed and
   acceleration plan) next to what it costs Ruckig in joint space.
"""

from __future__ import annotations

import argparse
import gc
import math
import statistics
import subprocess
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import gimbalctl as g  # noqa: E402
from gimbalctl.gimbal import geometry_from_config  # noqa: E402
from gimbalctl.planning.arcpath import GridPath, slerp_paths  # noqa: E402
from gimbalctl.planning.jacobian import path_derivatives  # noqa: E402
from gimbalctl.planning.kinematics import ik_nearest  # noqa: E402
from gimbalctl.planning.planner import LIMIT_SCALE  # noqa: E402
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


def without_jerk(geom: g.GimbalGeometry) -> g.GimbalGeometry:
    """The same gimbal without jerk limits (planned moves as before max_jerk_deg_s3)."""
    joints = tuple(replace(j, max_jerk=None) for j in geom.joints)
    return g.GimbalGeometry(geom.sequence, joints, geom.home)  # type: ignore[arg-type]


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


#: Timed in a subprocess on another source tree (``--baseline-tree``): the tour, N rounds.
_TREE_TIMER = """
import gc, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
import gimbalctl as g
from gimbalctl.gimbal import geometry_from_config
geom = geometry_from_config(g.load_config(sys.argv[1] + "/config/gimbal.toml", env={}))
tour = [g.Quaternion.from_euler("ZYX", w, degrees=True) for w in %r]
g.plan(geom, np.zeros(3), tour, rate_hz=%r)
gc.disable()
for _ in range(int(sys.argv[2])):
    t0 = time.perf_counter()
    traj = g.plan(geom, np.zeros(3), tour, rate_hz=%r)
    print(time.perf_counter() - t0, traj.duration)
"""

TOUR_YPR = [
    [90, 20, 0], [150, -30, 10], [20, 45, -20], [-30, 85, 0], [-100, 60, 30],
    [0, -60, -45], [-150, 10, 60], [-60, 88, 0], [30, -20, -40], [0, 0, 0],
]  # fmt: skip


def _tree_rounds(tree: str, rounds: int) -> tuple[list[float], float]:
    code = _TREE_TIMER % (TOUR_YPR, RATE, RATE)
    out = subprocess.run(
        [sys.executable, "-c", code, tree, str(rounds)], capture_output=True, text=True, check=True
    ).stdout.split()
    return [float(x) for x in out[::2]], float(out[1])


def planning_time(baseline_tree: str | None = None) -> None:
    shipped = default_geometry()
    print("1. planning time, 10-waypoint tour at 200 Hz (default gimbal)")
    setups = [("no jerk limits", without_jerk(shipped))]
    if shipped.jerk_configured:
        setups.append(("shipped jerk limits", shipped))
    start = np.zeros(3)
    durations = {name: g.plan(geom, start, TOUR, rate_hz=RATE).duration for name, geom in setups}
    times: dict[str, list[float]] = {name: [] for name, _ in setups}
    trees = {}
    if baseline_tree:  # both trees through the same subprocess harness, as configured
        trees = {f"baseline tree {baseline_tree}": baseline_tree, "this tree (same harness)": ROOT}
    for name in trees:
        times[name] = []
    for _ in range(3):  # blocks of 3 rounds, interleaved, so that the load hits all alike
        for name, tree in trees.items():
            ts, durations[name] = _tree_rounds(str(tree), 3)
            times[name] += ts
        gc.disable()
        try:
            for _ in range(3):
                for name, geom in setups:
                    t0 = time.perf_counter()
                    g.plan(geom, start, TOUR, rate_hz=RATE)
                    times[name].append(time.perf_counter() - t0)
        finally:
            gc.enable()
    for name, ts in times.items():
        med = statistics.median(ts)
        print(
            f"   {name}: tour {durations[name]:.3f} s; plan() median {med * 1e3:.1f} ms "
            f"[{min(ts) * 1e3:.1f}-{max(ts) * 1e3:.1f}] over {len(ts)} rounds; "
            f"plan time / tour = {med / durations[name] * 100:.2f} %  (goal <= 1 %)"
        )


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
    geom = without_jerk(default_geometry())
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
    geom = without_jerk(default_geometry())
    start = np.radians([0.0, 90.0, 0.0])
    ratios.append(compare("from straight down to 90,60,0", geom, start, ypr(90.0, 60.0, 0.0)))
    done = [r for r in ratios if math.isfinite(r)]
    print(
        f"   worst planned / TOPP-RA (same grid) = {max(done):.4f}  (goal <= 1.02); TOPP-RA "
        f"failed (nan: 'not controllable, or badly conditioned') on {len(ratios) - len(done)}"
    )


def random_pairs(n: int, seed: int) -> list[tuple[np.ndarray, g.Quaternion]]:
    """(start joints, target) with both from joint angles inside the default ranges, pitch
    within ±80 deg."""
    rng = np.random.default_rng(seed)
    lo, hi = np.radians([-170.0, -80.0, -150.0]), np.radians([170.0, 80.0, 150.0])
    geom = default_geometry()
    return [(rng.uniform(lo, hi), g.fk(geom, rng.uniform(lo, hi))) for _ in range(n)]


def old_duration(geom: g.GimbalGeometry, start: np.ndarray, q1: g.Quaternion) -> float | None:
    """What the shortest-arc-only planner did: None when it refused, else its duration (the
    shortest arc timed at LIMIT_SCALE, rounded up to whole periods)."""
    q0 = g.fk(geom, start).as_xyzw()
    try:
        paths = slerp_paths(geom, q0, q1.as_xyzw(), start)
    except g.PlanError:
        return None
    total = 0.0
    for p in paths:
        v, a = geom.max_speeds * LIMIT_SCALE, geom.max_accels * LIMIT_SCALE
        total += float(grid_times(p.s, time_optimal(p.s, p.dq, p.ddq, v, a))[-1])
    return math.ceil(total * RATE - 1e-9) / RATE


def path_choice(n: int = 60, seed: int = 11) -> None:
    geom = without_jerk(default_geometry())
    before = after = 0
    kinds: dict[str, int] = {}
    ratios = []
    for start, q1 in random_pairs(n, seed):
        old = old_duration(geom, start, q1)
        before += old is None
        try:
            traj = g.plan(geom, start, [q1], rate_hz=RATE)
        except g.PlanError:
            after += 1
            continue
        kinds[traj.paths[0]] = kinds.get(traj.paths[0], 0) + 1
        if old is not None:
            ratios.append(traj.duration / old)
    print(f"\n3. path choice, {n} random reachable pairs (seed {seed}), no jerk limits")
    print(
        f"   refused: before (shortest arc only) {before}/{n} = {before / n:.0%}; now {after}/{n}"
    )
    print(f"   kinds now: {kinds}")
    r = np.array(ratios)
    print(
        f"   duration now / before where both plan ({len(r)}): median {np.median(r):.4f}, "
        f"min {r.min():.4f}, max {r.max():.4f} (below 1: the long arc was faster)"
    )


def ruckig_duration(start, target, v, a, j) -> float:
    import ruckig

    inp = ruckig.InputParameter(len(start))
    inp.current_position, inp.target_position = list(start), list(target)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(v), list(a), list(j)
    out = ruckig.Trajectory(len(start))
    ruckig.Ruckig(len(start)).calculate(inp, out)
    return float(out.duration)


def jerk_figures(n: int = 60, seed: int = 11) -> None:
    geom = default_geometry()
    print("\n4. jerk-limited planned moves (shipped max_jerk_deg_s3), 200 Hz")
    if not geom.jerk_configured:
        print("   config/gimbal.toml sets no max_jerk_deg_s3: skipped")
        return
    plain = without_jerk(geom)
    v, a, j = geom.max_speeds, geom.max_accels, geom.jerk_limits
    single = []
    for k in range(3):
        for deg in (1.0, 5.0, 20.0, 60.0, 95.0):
            target = np.zeros(3)
            target[k] = math.radians(deg)
            traj = g.plan(geom, np.zeros(3), [g.fk(geom, target)], rate_hz=RATE)
            single.append(
                traj.duration / ruckig_duration([0.0], [target[k]], [v[k]], [a[k]], [j[k]])
            )
    print(
        f"   single-joint moves (15: each joint, 1-95 deg) / Ruckig 1-DOF: worst "
        f"{max(single):.4f}, best {min(single):.4f}  (goal <= 1.02)"
    )
    worst_jerk = 0.0
    by_kind: dict[str, list[float]] = {}
    ours_cost, ruckig_cost = [], []
    huge = np.full(3, 1e9)
    for start, q1 in random_pairs(n, seed):
        traj = g.plan(geom, start, [q1], rate_hz=RATE)
        fj = np.diff(traj.joints, 3, axis=0) * RATE**3
        worst_jerk = max(worst_jerk, float((np.abs(fj) / j).max()))
        end = traj.joints[-1]
        rk = ruckig_duration(start, end, v, a, j)
        by_kind.setdefault(traj.paths[0], []).append(traj.duration / rk)
        if traj.paths[0] in ("shortest", "long"):
            base = g.plan(plain, start, [q1], rate_hz=RATE).duration
            ours_cost.append(traj.duration / base)
            ruckig_cost.append(rk / ruckig_duration(start, end, v, a, huge))
    print(f"   worst finite-difference jerk / limit over {n} random pairs: {worst_jerk:.4f}")
    for kind, r in sorted(by_kind.items()):
        print(
            f"   {kind:<8} ({len(r):2d}) duration / Ruckig 3-DOF joint space: median "
            f"{np.median(r):.3f}, max {max(r):.3f}"
        )
    print(
        f"   cost of jerk limiting on the great arcs: ours (jerk / speed+accel plan) median "
        f"{np.median(ours_cost):.3f}, max {max(ours_cost):.3f}; Ruckig in joint space (jerk / "
        f"no jerk) median {np.median(ruckig_cost):.3f}, max {max(ruckig_cost):.3f}"
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--baseline-tree",
        help="another source tree (e.g. `git archive main | tar -x -C /tmp/base`) whose "
        "planner is timed on the same tour, interleaved, in a subprocess",
    )
    parser.add_argument("--only-time", action="store_true", help="section 1 only")
    options = parser.parse_args()
    planning_time(options.baseline_tree)
    if options.only_time:
        sys.exit(0)
    topp_comparison()
    path_choice()
    jerk_figures()
