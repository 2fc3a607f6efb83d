"""Where planning time goes: one plan of random waypoints (the same as ``plan_cost.py``'s) with
its phases timed, as ms per waypoint and as a share of the whole plan.

Run from the repository root: ``python tests/bench/plan_phases.py [--waypoints 100]
[--seed 25] [--rounds 3]``. Each phase is timed by wrapping the planner function that does it
(the wrapper's own cost, about a microsecond per call, is counted in); the phases nest
(``_time_path`` holds ``time_optimal``, ``smoothed_profile`` and ``path_bounds``;
``slerp_paths`` holds ``_refined_slerp`` and ``_split_paths``), so their shares do not add up
to 100 %. The best of ``--rounds`` plans is printed. Not a test: it prints figures; state the
machine's load when you quote one (it is printed with them).
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import gimbalctl
from gimbalctl.planning import arcpath, jerk, pathchoice, planner, timing

#: (module holding the function, its name, the modules whose reference to it is wrapped)
PHASES: list[tuple[Any, str, list[Any]]] = [
    (arcpath, "slerp_paths", [pathchoice]),
    (arcpath, "_refined_slerp", [arcpath]),
    (arcpath, "_split_paths", [arcpath]),
    (planner, "_time_path", [planner]),
    (timing, "time_optimal", [planner]),
    (jerk, "smoothed_profile", [planner]),
    (jerk, "path_bounds", [planner]),
    (planner, "_sample", [planner]),
]


def _wrap(f: Callable[..., Any], name: str, spent: dict[str, float], calls: dict[str, int]):
    def timed(*args: Any, **kwargs: Any) -> Any:
        started = time.perf_counter()
        try:
            return f(*args, **kwargs)
        finally:
            spent[name] += time.perf_counter() - started
            calls[name] += 1

    return timed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--waypoints", type=int, default=100)
    parser.add_argument("--seed", type=int, default=25)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    n = args.waypoints
    rng = np.random.default_rng(args.seed)
    ypr = np.column_stack(
        [rng.uniform(-160, 160, n), rng.uniform(-60, 60, n), rng.uniform(-100, 100, n)]
    )
    g = gimbalctl.open("sim", connect=False)
    waypoints = [
        gimbalctl.Waypoint(gimbalctl.Quaternion.from_euler("ZYX", a, degrees=True)) for a in ypr
    ]
    spent: dict[str, float] = collections.defaultdict(float)
    calls: dict[str, int] = collections.defaultdict(int)
    for module, name, users in PHASES:
        timed = _wrap(getattr(module, name), name, spent, calls)
        for user in users:
            setattr(user, name, timed)
    g.plan(waypoints[:2])  # imports and caches
    best: tuple[float, dict[str, float], dict[str, int]] | None = None
    for _ in range(args.rounds):
        spent.clear()
        calls.clear()
        started = time.perf_counter()
        traj = g.plan(waypoints)
        took = time.perf_counter() - started
        if best is None or took < best[0]:
            best = (took, dict(spent), dict(calls))
    assert best is not None
    took, phase_s, phase_calls = best
    print(
        f"load average: {os.getloadavg()[0]:.2f}; {n} waypoints, seed {args.seed}, best of "
        f"{args.rounds}: {took * 1e3 / n:.2f} ms per waypoint, "
        f"{took / traj.duration * 100:.3f} % of the {traj.duration:.1f} s motion"
    )
    for name, seconds in sorted(phase_s.items(), key=lambda kv: -kv[1]):
        print(
            f"  {name:18s} {seconds * 1e3 / n:6.2f} ms/wp  {phase_calls[name]:6d} calls  "
            f"{seconds / took * 100:5.1f} %"
        )


if __name__ == "__main__":
    main()
