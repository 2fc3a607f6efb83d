"""The same plans, before and after a planner change: a fixed set of 40 plans (four gimbals:
the default simulated one, one without jerk limits, a free one with jerk limits and a ZXZ one;
random tours, waypoints at and near gimbal lock, holds, durations, speeds, the camera speed
cap, smooth mode; refusals count by their message), saved or compared array by array.

Run from the repository root: ``python tests/bench/plan_compare.py --save FILE.npz`` on the
tree before a change, ``python tests/bench/plan_compare.py --check FILE.npz`` after it: it
prints how many plans differ and, for each, the largest difference (times, quaternions,
joints in rad, velocities, waypoint indices), or "shape" when a plan has another number of
samples. Not a test: a tool for changes meant to give the same plans bit for bit.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import gimbalctl
from gimbalctl import GimbalGeometry, Quaternion, Waypoint
from gimbalctl.errors import PlanError
from gimbalctl.planning.planner import plan

D = math.radians
base = gimbalctl.open("sim", connect=False).geometry
geoms = {
    "sim": base,
    "nojerk": GimbalGeometry.from_values(
        "ZYX",
        max_speeds=[3, 2, 4],
        max_accels=[10, 8, 12],
        min_angles=[-D(170), -D(100), -D(150)],
        max_angles=[D(170), D(100), D(150)],
    ),
    "free_jerk": GimbalGeometry.from_values(
        "ZYX",
        max_speeds=[1, 2, 3],
        max_accels=[4, 4, 4],
        continuous=[True] * 3,
        max_jerks=[40, 40, 40],
    ),
    "zxz": GimbalGeometry.from_values(
        "ZXZ",
        max_speeds=[2, 2, 2],
        max_accels=[6, 6, 6],
        min_angles=[-D(170), D(-5), -D(170)],
        max_angles=[D(170), D(175), D(170)],
        max_jerks=[60, 60, 60],
    ),
}


def cases():
    for gname, geom in geoms.items():
        for seed in range(4):
            rng = np.random.default_rng(seed)
            n = 12
            ypr = np.column_stack(
                [rng.uniform(-160, 160, n), rng.uniform(-60, 60, n), rng.uniform(-100, 100, n)]
            )
            if gname == "zxz":
                ypr = np.column_stack(
                    [rng.uniform(-160, 160, n), rng.uniform(5, 170, n), rng.uniform(-160, 160, n)]
                )
                qs = [Quaternion.from_euler("ZXZ", a, degrees=True) for a in ypr]
            else:
                qs = [Quaternion.from_euler("ZYX", a, degrees=True) for a in ypr]
            if seed == 1:  # waypoints at and near gimbal lock
                qs[3] = (
                    Quaternion.from_euler("ZYX", [30, 90, 10], degrees=True)
                    if gname != "zxz"
                    else Quaternion.from_euler("ZXZ", [30, 0, 10], degrees=True)
                )
                qs[4] = (
                    Quaternion.from_euler("ZYX", [-40, 60, 50], degrees=True)
                    if gname != "zxz"
                    else qs[4]
                )
            wps = [Waypoint(q) for q in qs]
            if seed == 2:
                wps = [
                    Waypoint(
                        q,
                        hold=0.3,
                        duration=(6.0 if i % 3 == 0 else None),
                        speed=(0.5 if i % 4 == 1 and i % 3 else None),
                    )
                    for i, q in enumerate(qs)
                ]
            for cap in (None, 1.0):
                for smooth in (False, True) if seed == 0 else (False,):
                    yield f"{gname}-s{seed}-cap{cap}-sm{smooth}", geom, wps, cap, smooth


out = {}
for name, geom, wps, cap, smooth in cases():
    try:
        tr = plan(geom, np.asarray(geom.home), wps, max_camera_speed=cap, smooth=smooth)
        out[name] = np.concatenate(
            [
                tr.t.ravel(),
                tr.quaternions.ravel(),
                tr.joints.ravel(),
                tr.velocities.ravel(),
                tr.waypoint.ravel().astype(float),
            ]
        )
    except PlanError as e:
        out[name] = np.frombuffer(str(e).encode(), dtype=np.uint8).astype(float)
mode, path = sys.argv[1], sys.argv[2]
if mode == "--save":
    np.savez(path, **out)
    print(len(out), "plans saved")
else:
    ref = np.load(path)
    bad = [
        k
        for k in out
        if k not in ref
        or ref[k].shape != out[k].shape
        or not np.array_equal(ref[k], out[k], equal_nan=True)
    ]
    worst = {
        k: (float(np.max(np.abs(ref[k] - out[k]))) if ref[k].shape == out[k].shape else "shape")
        for k in bad
    }
    print(f"{len(out)} plans, {len(bad)} differ", worst if bad else "")
    if bad:
        print(
            "max",
            max((v for v in worst.values() if v != "shape"), default=None),
            "shape diffs",
            sum(v == "shape" for v in worst.values()),
        )
