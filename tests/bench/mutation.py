"""Mutation score of the modules where a bug moves metal or lies about state (issues 16, 26).

Runs ``mutmut`` (3.x) once per module, each in its own scratch copy of the work tree (under
``--work``, default ``$TMPDIR/gimbalctl-mutation``) whose ``[tool.mutmut]`` mutates that module
alone and runs a fast test selection focused on it (:data:`MODULES`), then prints per module:
mutants, killed, survived, other (timeout, no tests, ...), and the score
killed / (killed + survived), and lists the survivors. The real tree is never touched.

    pip install -e ".[test,mutation]"
    python tests/bench/mutation.py                        # every module, every mutant (hours)
    python tests/bench/mutation.py control/motion.py      # one module (a suffix of its path)
    python tests/bench/mutation.py --sample 60 --seed 1   # a fixed sample of 60 per module
    python tests/bench/mutation.py --report               # only print the last run's results
    python tests/bench/mutation.py --survivors calibration.py  # rerun the last survivors
    python tests/bench/mutation.py --smoke                # the CI smoke (see below)
    python tests/bench/mutation.py --show NAME            # the diff of one mutant

The smoke (``.ci/run``): a fixed sample (:data:`SMOKE`: seed and count per module) of the
safety-critical modules' mutants, failing (exit 1) when a module's score is below
:data:`SMOKE_FLOOR`; it fits in 5 minutes on this project's 2-core machine. ``--max-children``
defaults to 2 (the shared cores); mutmut's children run under the caller's niceness.
"""

from __future__ import annotations

import argparse
import collections
import os
import random
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
MUTMUT = shutil.which("mutmut", path=str(BIN)) or "mutmut"

C, M, D = "tests/gimbalctl/control/", "tests/gimbalctl/mavlink/", "tests/gimbalctl/dynamixel/"

MODULES: dict[str, list[str]] = {
    # module -> its focused test selection (fast, in-process, no e2e; not the CLI tests,
    # which tell a shipped config by its path and fail in a scratch copy)
    "gimbalctl/dynamixel/packets.py": [
        f"{D}test_packets.py",
        f"{D}test_receive_side.py",
        f"{D}test_codec_edges.py",
        f"{D}test_driver.py",
    ],
    "gimbalctl/servo_map.py": [
        "tests/gimbalctl/test_directions.py",
        f"{D}test_servo_models.py",
        f"{D}test_driver.py",
    ],
    "gimbalctl/dynamixel/streams.py": [
        f"{D}test_packets.py",
        f"{D}test_receive_side.py",
        f"{D}test_driver.py",
    ],
    "gimbalctl/planning/trajectory.py": [
        "tests/gimbalctl/planning/test_trajectory_check.py",
        "tests/gimbalctl/planning/test_trajectory_at.py",
        "tests/gimbalctl/planning/test_planner.py",
    ],
    "gimbalctl/control/motion.py": [
        f"{C}test_motion.py",
        f"{C}test_motion_outputs.py",
        f"{C}test_cycle.py",
        f"{C}test_loop.py",
        f"{C}test_switches.py",
        f"{C}test_switch_continuity.py",
        f"{C}test_param_loop.py",
    ],
    "gimbalctl/control/cycle.py": [
        f"{C}test_mut_cycle.py",
        f"{C}test_cycle.py",
        f"{C}test_cycle_reports.py",
        f"{C}test_source_edges.py",
        f"{C}test_loop.py",
        f"{C}test_drifts.py",
        f"{C}test_live_parameters.py",
        f"{C}test_param_loop.py",
        f"{C}test_switches.py",
        f"{C}test_switch_continuity.py",
        "tests/gimbalctl/test_move_faults.py",
    ],
    "gimbalctl/control/sources.py": [
        f"{C}test_mut_sources.py",
        f"{C}test_source_edges.py",
        f"{C}test_loop.py",
        f"{C}test_cycle_reports.py",
        f"{C}test_switches.py",
        f"{C}test_switch_continuity.py",
        f"{C}test_live_parameters.py",
        f"{C}test_param_loop.py",
        f"{C}test_drifts.py",
        "tests/gimbalctl/test_move_faults.py",
    ],
    "gimbalctl/mavlink/frames.py": [
        f"{M}test_frames.py",
        f"{M}test_frames_bounds.py",
        f"{M}test_setpoint.py",
        f"{M}test_flag_table.py",
        f"{M}test_device.py",
    ],
    "gimbalctl/mavlink/setpoint.py": [
        f"{M}test_setpoint.py",
        f"{M}test_fallback_table.py",
        f"{M}test_reach_table.py",
        f"{M}test_flag_table.py",
        f"{M}test_device.py",
    ],
    "gimbalctl/mavlink/device.py": [
        f"{M}test_mut_device.py",
        f"{M}test_device.py",
        f"{M}test_device_edges.py",
        f"{M}test_flag_table.py",
        f"{M}test_manager.py",
    ],
    "gimbalctl/dynamixel/calibration.py": [
        f"{D}test_box_to_gimbal.py",
        f"{D}test_multiturn_calibration.py",
        f"{D}test_calibration_registers.py",
    ],
    "gimbalctl/dynamixel/setup.py": [
        f"{D}test_mut_setup.py",
        f"{D}test_setup.py",
        f"{D}test_setup_edges.py",
        f"{D}test_setup_scan_alarm.py",
        f"{D}test_box_to_gimbal.py",
        f"{D}test_multiturn_setup.py",
    ],
    "gimbalctl/formats/config.py": [
        "tests/gimbalctl/formats/test_mut_config.py",
        "tests/gimbalctl/formats/test_config.py",
        "tests/gimbalctl/formats/test_config_defaults.py",
        "tests/gimbalctl/formats/test_config_rate.py",
        "tests/gimbalctl/formats/test_did_you_mean.py",
    ],
}

SMOKE: dict[str, tuple[int, list[str]]] = {
    # the safety-critical modules of the smoke: how many of their mutants, and a lighter
    # test selection than MODULES' (the stats run of each selection is most of the time)
    "gimbalctl/control/motion.py": (
        16,
        [f"{C}test_motion.py", f"{C}test_motion_outputs.py", f"{C}test_switch_continuity.py"],
    ),
    "gimbalctl/control/sources.py": (
        16,
        [f"{C}test_mut_sources.py", f"{C}test_source_edges.py", f"{C}test_switch_continuity.py"],
    ),
    "gimbalctl/mavlink/setpoint.py": (
        16,
        [f"{M}test_setpoint.py", f"{M}test_flag_table.py", f"{M}test_reach_table.py"],
    ),
    "gimbalctl/mavlink/frames.py": (
        # all of its ~60 (its tests take a second): a sample of 12 holds 2 to 5 of its 8
        # equivalents, depending on where an edit shifts the mutants' numbers
        100,
        [f"{M}test_frames.py", f"{M}test_frames_bounds.py", f"{M}test_flag_table.py"],
    ),
    "gimbalctl/dynamixel/calibration.py": (
        12,
        [f"{D}test_multiturn_calibration.py", f"{D}test_calibration_registers.py"],
    ),
}
SMOKE_SEED = 26
SMOKE_FLOOR = 0.70
"""The smoke fails when a module's sampled score (killed / (killed + survived)) is below this.
12-16 mutants a module, a few of them equivalent (docs/testing.md), so one survivor is 6-8
points; on main 056bb3f with issue 26's tests the lowest module scored 81 % (3 survivors of
16, all equivalent), on branch issue-26b 87.5 %: 70 % lets one or two more equivalents into
a sample (a module's
mutant names shift when it changes) and fails on a collapse (a selection that no longer
reaches the module, tests that stopped asserting). The full scores are measured without
--smoke."""


DESELECT = [
    # timing-dependent on a loaded machine (the cycle's thread decides where the join starts;
    # under mutmut's tracing it can start where no join keeps the camera cap): not a verdict
    # on a mutant
    "tests/gimbalctl/control/test_drifts.py::test_a_planned_move_inside_threaded_live_ends_at_its_goal",
]


def slug(module: str) -> str:
    return module.removesuffix(".py").replace("/", ".")


def copy_tree(dest: Path) -> None:
    """The tracked and untracked (not ignored) files of the work tree, copied to ``dest``
    (every file but caches when the tree is not a git checkout, e.g. a ``git archive``)."""
    if not (ROOT / ".git").exists():
        junk = shutil.ignore_patterns(
            "__pycache__", "*.pyc", "mutants", ".hypothesis", "*.egg-info"
        )
        shutil.copytree(ROOT, dest, ignore=junk, dirs_exist_ok=True)
        return
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split("\0")
    for name in filter(None, listed):
        src = ROOT / name
        if src.is_symlink():  # e.g. gimbalctl/data/*.toml -> config/
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            os.symlink(os.readlink(src), dest / name)
        elif src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def mutmut_section(module: str, tests: list[str]) -> str:
    def toml_list(items: list[str]) -> str:
        return "[" + ", ".join(f'"{x}"' for x in items) + "]"

    args = ["-p", "no:cacheprovider", "-p", "no:randomly", "-m", "not slow and not e2e"]
    for test in DESELECT:
        args += ["--deselect", test]
    return (
        "[tool.mutmut]\n"
        'source_paths = ["gimbalctl"]\n'
        f"only_mutate = {toml_list([module])}\n"
        'also_copy = ["simulator", "config", "gimbalctl/data"]\n'
        f"pytest_add_cli_args = {toml_list(args)}\n"
        f"pytest_add_cli_args_test_selection = {toml_list(tests)}\n"
    )


def prepare(work: Path, module: str, selection: list[str] | None = None) -> Path:
    """A fresh scratch tree for ``module``: the work tree's files, ``[tool.mutmut]`` for it
    (its test ``selection``, default MODULES')."""
    tree = work / slug(module)
    if tree.exists():
        shutil.rmtree(tree)
    tree.mkdir(parents=True)
    copy_tree(tree)
    tests = [t for t in (selection or MODULES[module]) if (tree / t).exists()]
    pyproject = tree / "pyproject.toml"
    text = pyproject.read_text()
    text = re.sub(r"(?ms)^\[tool\.mutmut\]\n.*?(?=^\[|\Z)", "", text)
    pyproject.write_text(text.rstrip() + "\n\n" + mutmut_section(module, tests))
    return tree


def mutmut(tree: Path, *args: str, quiet: bool = True, check: bool = True) -> str:
    env = os.environ | {"PYTHONDONTWRITEBYTECODE": "1"}
    proc = subprocess.run(
        [MUTMUT, *args],
        cwd=tree,
        env=env,
        check=False,
        stdout=subprocess.PIPE if quiet else None,
        stderr=subprocess.STDOUT if quiet else None,
        text=True,
    )
    if check and proc.returncode != 0:
        raise SystemExit(f"mutmut {' '.join(args[:2])} failed in {tree}:\n{proc.stdout}")
    return proc.stdout or ""


def results(tree: Path) -> dict[str, str]:
    """``{mutant name: status}`` of the last run in ``tree`` (``mutmut results --all true``)."""
    found = {}
    for line in mutmut(tree, "results", "--all", "true").splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if sep and "__mutmut_" in name:
            found[name] = status
    return found


def run_module(
    tree: Path, sample: int | None, seed: int, children: int, only: list[str] | None = None
) -> dict[str, str]:
    """Generate the module's mutants, run all of them, a fixed sample, or the mutants named
    in ``only``; the results."""
    if sample is None and only is None:
        mutmut(tree, "run", "--max-children", str(children))
        return results(tree)
    # generation and the stats run only (a name no mutant has: mutmut then stops with an
    # assertion, which is expected here), then the sample by name
    mutmut(tree, "run", "--max-children", str(children), "no-such-mutant", check=False)
    names = sorted(results(tree))
    if only is not None:
        chosen = sorted(set(only) & set(names))
    else:
        chosen = sorted(random.Random(seed).sample(names, min(sample or 0, len(names))))
    if chosen:
        mutmut(tree, "run", "--max-children", str(children), *chosen)
    found = results(tree)
    return {n: found[n] for n in chosen}


def report(by_module: dict[str, dict[str, str]], floor: float | None = None) -> list[str]:
    """Print the table and the survivors; the modules below ``floor``."""
    low = []
    print(f"{'module':36} {'mutants':>7} {'killed':>6} {'survived':>8} {'other':>5} {'score':>6}")
    for module, found in by_module.items():
        counts = collections.Counter(found.values())
        killed, survived = counts["killed"], counts["survived"]
        other = len(found) - killed - survived
        score = killed / (killed + survived) if killed + survived else float("nan")
        print(f"{module:36} {len(found):7} {killed:6} {survived:8} {other:5} {score:6.1%}")
        if floor is not None and not score >= floor:
            low.append(module)
    for module, found in by_module.items():
        survivors = sorted(n for n, s in found.items() if s == "survived")
        others = sorted(f"{s}: {n}" for n, s in found.items() if s not in ("killed", "survived"))
        if survivors or others:
            print(f"\n{module}: {len(survivors)} survivors (--show NAME)")
            for line in survivors + others:
                print(f"  {line}")
    return low


def pick(patterns: list[str]) -> list[str]:
    if not patterns:
        return list(MODULES)
    chosen = [m for m in MODULES if any(m.endswith(p) for p in patterns)]
    if not chosen:
        raise SystemExit(f"no module matches {patterns}; one of {', '.join(MODULES)}")
    return chosen


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("modules", nargs="*", help="modules (a suffix of the path; default all)")
    parser.add_argument("--sample", type=int, help="a fixed sample of this many mutants each")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sample")
    parser.add_argument("--report", action="store_true", help="print the last results only")
    parser.add_argument(
        "--survivors",
        action="store_true",
        help="rerun only the last run's survivors (and untested, timed-out) with the tests as "
        "they are now; the table is the last run with those results replaced",
    )
    parser.add_argument("--smoke", action="store_true", help="the CI smoke (fixed sample, floor)")
    parser.add_argument("--names", nargs="+", metavar="NAME", help="run only these mutants")
    parser.add_argument("--show", metavar="NAME", help="print one mutant's diff")
    parser.add_argument("--max-children", type=int, default=2)
    parser.add_argument("--work", type=Path, default=Path(os.environ.get("TMPDIR", "/tmp")))
    args = parser.parse_args()
    work = args.work / "gimbalctl-mutation"
    if args.show:
        module = next(m for m in MODULES if args.show.startswith(slug(m) + "."))
        trees = [work / slug(module), work / "smoke" / slug(module)]
        print(mutmut(next((t for t in trees if t.exists()), trees[0]), "show", args.show))
        return 0
    start = time.monotonic()
    by_module: dict[str, dict[str, str]] = {}
    if args.smoke:
        work = work / "smoke"
        for module, (count, selection) in SMOKE.items():
            tree = prepare(work, module, selection)
            by_module[module] = run_module(tree, count, SMOKE_SEED, args.max_children)
        low = report(by_module, SMOKE_FLOOR)
        print(f"\nmutation smoke: {time.monotonic() - start:.0f} s, floor {SMOKE_FLOOR:.0%}")
        if low:
            print("BELOW THE FLOOR: " + ", ".join(low))
            return 1
        return 0
    for module in pick(args.modules):
        tree = work / slug(module)
        if args.report:
            if tree.exists():
                by_module[module] = results(tree)
            continue
        last = None
        if args.survivors and tree.exists():  # (a sample's other mutants are "not checked")
            last = {n: s for n, s in results(tree).items() if s != "not checked"}
        if args.survivors and not last:
            raise SystemExit(f"--survivors: no last run of {module} in {tree}")
        rerun = None if last is None else [n for n, s in last.items() if s != "killed"]
        tree = prepare(work, module)
        only = (
            rerun if args.names is None else [n for n in args.names if n.startswith(slug(module))]
        )
        found = run_module(tree, args.sample, args.seed, args.max_children, only)
        by_module[module] = found if last is None else last | found
        print(f"# {module}: {time.monotonic() - start:.0f} s so far", file=sys.stderr)
    report(by_module)
    return 0


if __name__ == "__main__":
    sys.exit(main())
