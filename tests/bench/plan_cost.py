"""Planning cost: ms per waypoint and planning time as a share of the motion time, for 10 to
1,000 random waypoints on the default simulated gimbal, this tree against a baseline tree in
the same run.

Run from the repository root: ``nice python tests/bench/plan_cost.py [--baseline REV]
[--sizes 10,100,1000] [--rounds 3] [--tree DIR]``. The baseline (default ``056bb3f``, main
before the planning-speed work) is exported with ``git archive`` into a temporary directory; each
measurement runs in a fresh subprocess (``python -c`` with that tree first on ``sys.path``),
the two trees alternating (``--tree``: measure a copy, e.g. ``git archive HEAD``, instead of
the working tree being edited), and the median of the rounds is printed with the spread (lowest to
highest), as wall-clock ms per waypoint, CPU ms per waypoint (the process's own time: what
the planner costs, less sensitive to other programs on the machine than the wall clock) and
wall-clock planning time over the motion time. Not a test: it prints figures and the goal
they are read against (planning <= 0.5 % of the motion time). The waypoints are the same for
both trees (seeded): yaw in ±160°, pitch in ±60°, roll in ±100° (inside the ranges). State
the machine's load when you quote a figure: it is printed with them.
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
started, cpu = time.perf_counter(), time.process_time()
traj = g.plan(waypoints)
took, cpu = time.perf_counter() - started, time.process_time() - cpu
print(json.dumps({"seconds": took, "cpu": cpu, "motion_s": float(traj.duration)}))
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


def _spread(values: list[float]) -> str:
    """``median (lowest-highest)`` of ms figures."""
    med = statistics.median(values)
    return f"{med:.2f} ({min(values):.1f}-{max(values):.1f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", default="056bb3f", help="git revision of the baseline")
    parser.add_argument("--sizes", default="10,100,1000", help="waypoint counts")
    parser.add_argument("--rounds", type=int, default=3, help="rounds per size (median)")
    parser.add_argument("--tree", type=Path, default=ROOT,
                        help="the tree to measure (default: this one; e.g. a copy of a commit)")
    args = parser.parse_args()
    sizes = [int(x) for x in args.sizes.split(",")]
    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores shared)")
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"baseline": _export(args.baseline, Path(tmp)), "this tree": args.tree}
        print(
            f"{'waypoints':>9}  {'tree':<9}  {'wall ms/wp (spread)':>22}  "
            f"{'CPU ms/wp (spread)':>22}  {'plan/motion':>11}  {'CPU/motion':>10}"
        )
        for n in sizes:
            runs: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
            for r in range(args.rounds if n < 1000 else 1):
                for name, tree in (trees.items() if r % 2 == 0 else reversed(trees.items())):
                    runs[name].append(_measure(tree, n, seed=25 + r))
            medians = {}
            for name, results in runs.items():
                wall = [x["seconds"] * 1000 / n for x in results]
                cpu = [x["cpu"] * 1000 / n for x in results]
                share = statistics.median(100 * x["seconds"] / x["motion_s"] for x in results)
                cpu_share = statistics.median(100 * x["cpu"] / x["motion_s"] for x in results)
                medians[name] = (statistics.median(wall), statistics.median(cpu))
                print(
                    f"{n:>9}  {name:<9}  {_spread(wall):>22}  {_spread(cpu):>22}  "
                    f"{share:>10.2f} %  {cpu_share:>8.2f} %"
                )
            (bw, bc), (tw, tc) = medians["baseline"], medians["this tree"]
            print(
                f"{'':>9}  speed-up: {bw / tw:.2f}x wall, {bc / tc:.2f}x CPU; "
                f"load average now: {os.getloadavg()[0]:.2f}"
            )
    print(f"load average after: {os.getloadavg()[0]:.2f}; goal: plan/motion <= 0.5 %")


if __name__ == "__main__":
    main()
