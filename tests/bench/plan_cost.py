"""Planning cost: ms per waypoint and planning time as a share of the motion time, for 10 to
1,000 random waypoints on the default simulated gimbal, this tree against a baseline tree in
the same run.

Run from the repository root: ``nice python tests/bench/plan_cost.py [--baseline REV]
[--sizes 10,100,1000] [--rounds 3]``. The baseline (default ``43b238b``, the tree before issue
25) is exported with ``git archive`` into a temporary directory; each measurement runs in a
fresh subprocess (``python -c`` with that tree first on ``sys.path``), the two trees
alternating, and the median of the rounds is printed. Not a test: it prints figures and the
goal they are read against (planning <= 0.5 % of the motion time). The waypoints are the same
for both trees (seeded): yaw in ±160°, pitch in ±60°, roll in ±100° (inside the ranges).
State the machine's load when you quote a figure: it is printed with them.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

CHILD = r"""
import json, sys, time
import numpy as np
import gimbalctl
n, seed = int(sys.argv[1]), int(sys.argv[2])
rng = np.random.default_rng(seed)
ypr = np.column_stack([rng.uniform(-160, 160, n), rng.uniform(-60, 60, n),
                       rng.uniform(-100, 100, n)])
g = gimbalctl.open("sim", connect=False)
waypoints = [gimbalctl.Waypoint(gimbalctl.Quaternion.from_euler("ZYX", a, degrees=True))
             for a in ypr]
g.plan(waypoints[:2])  # warm up imports and caches
started = time.perf_counter()
traj = g.plan(waypoints)
took = time.perf_counter() - started
print(json.dumps({"seconds": took, "motion_s": float(traj.duration)}))
"""


def _measure(tree: Path, n: int, seed: int) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-c", CHILD, str(n), str(seed)], cwd=tree, env=env,
                         capture_output=True, text=True, check=True, timeout=3600)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _export(rev: str, into: Path) -> Path:
    archive = into / "baseline.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(archive), rev],
                   check=True)
    tree = into / "baseline"
    with tarfile.open(archive) as tar:
        tar.extractall(tree, filter="tar")
    return tree


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", default="43b238b", help="git revision of the baseline")
    parser.add_argument("--sizes", default="10,100,1000", help="waypoint counts")
    parser.add_argument("--rounds", type=int, default=3, help="rounds per size (median)")
    args = parser.parse_args()
    sizes = [int(x) for x in args.sizes.split(",")]
    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores shared)")
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"baseline": _export(args.baseline, Path(tmp)), "this tree": ROOT}
        print(f"{'waypoints':>9}  {'tree':<9}  {'ms/waypoint':>11}  {'plan/motion':>11}")
        for n in sizes:
            runs: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
            for r in range(args.rounds if n < 1000 else 1):
                for name, tree in (trees.items() if r % 2 == 0 else reversed(trees.items())):
                    runs[name].append(_measure(tree, n, seed=25 + r))
            for name, results in runs.items():
                ms = statistics.median(x["seconds"] * 1000 / n for x in results)
                share = statistics.median(100 * x["seconds"] / x["motion_s"] for x in results)
                print(f"{n:>9}  {name:<9}  {ms:>11.2f}  {share:>10.2f} %")
    print(f"load average after: {os.getloadavg()[0]:.2f}; goal: plan/motion <= 0.5 %")


if __name__ == "__main__":
    main()
