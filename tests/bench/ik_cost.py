"""One-orientation conversion cost: microseconds per call of what the live API and MAVLink
run per setpoint (IK of one orientation, with and without the joint ranges, ``ik_one``, and
the one-quaternion maths around it), this tree against a baseline tree in the same run.

Run from the repository root: ``nice python tests/bench/ik_cost.py [--baseline REV]
[--rounds 5]``. The baseline (default ``056bb3f``, main before the fast paths) is exported
with ``git archive``; each round runs both trees in fresh subprocesses, alternating, and each
figure is the best of 5 repeats of 2,000 calls on 64 random orientations per case (in range;
at pitch +90° exactly, gimbal lock; or mostly out of range) in that process. Printed: the
median over the rounds with the spread (lowest to highest), the same-run speed-up and the
load average. Not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from plan_cost import _export

ROOT = Path(__file__).resolve().parents[2]

CHILD = r"""
import json, timeit
import numpy as np
import gimbalctl
from gimbalctl.planning.kinematics import ik, ik_one
from gimbalctl.planning.lookat import look_at
from gimbalctl.rotation import kernels as qk
rng = np.random.default_rng(23)
geom = gimbalctl.open("sim", connect=False).geometry
def pool(pitch, yaw=2.8, roll=1.6):
    ypr = np.column_stack([rng.uniform(-yaw, yaw, 64), pitch, rng.uniform(-roll, roll, 64)])
    return [gimbalctl.Quaternion.from_euler("ZYX", a) for a in ypr], ypr
inside, ypr = pool(rng.uniform(-1.4, 1.4, 64))       # in range, off the lock
locked, _ = pool(np.full(64, np.pi / 2))               # pitch exactly +90 deg
refused, _ = pool(rng.uniform(-1.4, 1.4, 64), 3.1, 3.1)  # yaw/roll mostly past their ranges
lists = [q.as_xyzw().tolist() for q in inside]
prev = np.zeros(3)
state = {"i": 0}
def pick():
    state["i"] = (state["i"] + 1) % 64
    return state["i"]
def safe(f):
    def g():
        try:
            f()
        except gimbalctl.LimitError:
            pass
    return g
cases = {
    "ik, in range": lambda: ik(geom, inside[pick()], prev),
    "ik, at pitch +90 deg": lambda: ik(geom, locked[pick()], prev),
    "ik, refused (mostly)": safe(lambda: ik(geom, refused[pick()], prev)),
    "ik, free geometry": lambda: ik(geom.without_angle_limits(), inside[pick()], prev),
    "ik_one, in range": lambda: ik_one(geom, lists[pick()], [0.0, 0.0, 0.0]),
    "Quaternion.from_euler": lambda: gimbalctl.Quaternion.from_euler("ZYX", ypr[pick()]),
    "Quaternion * Quaternion": lambda: inside[pick()] * inside[0],
    "angle_between (4,)": lambda: qk.angle_between(lists[pick()], lists[0]),
    "look_at (one point)": lambda: look_at((1.0, 0.5, 0.2)),
}
out = {}
for name, fn in cases.items():
    fn()
    out[name] = min(timeit.repeat(fn, number=2000, repeat=5)) / 2000 * 1e6
print(json.dumps(out))
"""


def _measure(tree: Path) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-c", CHILD], cwd=tree, env=env,
                         capture_output=True, text=True, check=True, timeout=600)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", default="056bb3f", help="git revision of the baseline")
    parser.add_argument("--rounds", type=int, default=5, help="rounds (median)")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores shared)")
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"baseline": _export(args.baseline, Path(tmp)), "this tree": ROOT}
        runs: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
        for r in range(args.rounds):
            for name, tree in (trees.items() if r % 2 == 0 else reversed(trees.items())):
                runs[name].append(_measure(tree))
    print(f"{'call':<24}  {'baseline us (spread)':>22}  {'this tree us (spread)':>22}  speed-up")
    for case in runs["baseline"][0]:
        cells = []
        meds = []
        for name in trees:
            values = [run[case] for run in runs[name]]
            meds.append(statistics.median(values))
            cells.append(f"{meds[-1]:.1f} ({min(values):.1f}-{max(values):.1f})")
        print(f"{case:<24}  {cells[0]:>22}  {cells[1]:>22}  {meds[0] / meds[1]:>7.1f}x")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
