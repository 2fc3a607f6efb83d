"""Mutation score of the modules where a bug moves metal or lies about state (issue 16).

Runs ``mutmut`` as configured in pyproject.toml ``[tool.mutmut]`` (the codec
``dynamixel/packets.py``, the read paths ``dynamixel/streams.py`` with the Fast Sync Read ID
check, ``servo_map.py``, ``planning/trajectory.py`` and its check; a fast test selection), then
prints per module: mutants, killed, survived, other (timeout, no tests), and the score
killed / (killed + survived), and lists the survivors (``mutmut show NAME`` shows one).

    pip install -e ".[test,mutation]"
    python tests/bench/mutation.py                 # everything (~15 min on 2 busy cores)
    python tests/bench/mutation.py --report        # only print the last run's results
    python tests/bench/mutation.py "gimbalctl.servo_map*"   # some mutants (mutmut's globs)

mutmut works in ./mutants (git-ignored); ``--max-children`` defaults to 2 (the shared cores).
"""

from __future__ import annotations

import argparse
import collections
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MUTMUT = shutil.which("mutmut", path=str(Path(sys.executable).parent)) or "mutmut"


def results() -> dict[str, str]:
    """``{mutant name: status}`` of the last run (``mutmut results --all true``)."""
    out = subprocess.run(
        [MUTMUT, "results", "--all", "true"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    found = {}
    for line in out.splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if sep and "__mutmut_" in name:
            found[name] = status
    return found


def module_of(name: str) -> str:
    """``gimbalctl.servo_map.xǁServoMapǁto_rad__mutmut_3`` -> ``gimbalctl.servo_map``."""
    return name.split(".x", 1)[0] if ".x" in name else name.rsplit(".", 1)[0]


def report(found: dict[str, str]) -> None:
    by_module: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    for name, status in found.items():
        by_module[module_of(name)][status] += 1
    print(f"{'module':38} {'mutants':>7} {'killed':>6} {'survived':>8} {'other':>5} {'score':>6}")
    for module, counts in sorted(by_module.items()):
        total = sum(counts.values())
        killed, survived = counts["killed"], counts["survived"]
        other = total - killed - survived
        score = killed / (killed + survived) if killed + survived else float("nan")
        print(f"{module:38} {total:7} {killed:6} {survived:8} {other:5} {score:6.1%}")
    others = sorted((n, s) for n, s in found.items() if s not in ("killed", "survived"))
    for name, status in others:
        print(f"  {status}: {name}")
    survivors = sorted(n for n, s in found.items() if s == "survived")
    print(f"\n{len(survivors)} survivors (mutmut show NAME):")
    for name in survivors:
        print(f"  {name}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mutants", nargs="*", help="mutant names or globs (default: all)")
    parser.add_argument("--report", action="store_true", help="print the last results only")
    parser.add_argument("--max-children", type=int, default=2)
    args = parser.parse_args()
    if not args.report:
        cmd = [MUTMUT, "run", "--max-children", str(args.max_children)]
        subprocess.run([*cmd, *args.mutants], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    report(results())
    return 0


if __name__ == "__main__":
    sys.exit(main())
