"""Re-plant known bugs (issue 16's three, issue 26's four classes), one at a time, in a scratch
copy; show which tests fail.

Each bug is a small textual edit of one module, applied to a copy of the work tree in a
temporary directory (the real tree is never touched). The suite (or ``--tests``) runs against
the copy; the script prints, per bug, the failing tests, and exits 1 if a bug is caught by none.

    python tests/bench/planted.py                 # the suite without slow/e2e tests
    python tests/bench/planted.py --tests tests/gimbalctl --all-markers

Bugs: ``unstuff`` (``parse_status`` no longer un-stuffs the reply), ``direction``
(``ServoMap.to_rad`` ignores ``direction``), ``fast-id`` (the Fast Sync Read per-segment ID
check removed); issue 26's four classes (the probe's own bugs are kept back; these stand for
them, and all but ``switch-accel`` passed the suite before issue 26):
``dead-man`` (a live parameter the loop ignores: the rate's dead-man time counted from the
cycle that took it, not from the call), ``switch-accel`` (a switch that drops the commanded
acceleration), ``earth-yaw-follow`` and ``lock-yaw`` (GIMBAL_DEVICE_FLAGS combinations: an
earth-frame yaw without roll/pitch locks that ignores the heading; one lock taking yaw from
the vehicle's body), ``multiturn-zero`` (a multi-turn zero reduced with C's remainder,
negative for a negative turn).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# name -> (file, exact text, replacement)
BUGS: dict[str, tuple[str, str, str]] = {
    "unstuff": (
        "gimbalctl/dynamixel/packets.py",
        "buf[start + 8], unstuff(memoryview(buf)[start + 9 : end - 2])",
        "buf[start + 8], bytes(memoryview(buf)[start + 9 : end - 2])",
    ),
    "direction": (
        "gimbalctl/servo_map.py",
        "return (t - self.zero_tick) * self.direction / self.ticks_per_rad",
        "return (t - self.zero_tick) / self.ticks_per_rad",
    ),
    "fast-id": (
        "gimbalctl/dynamixel/packets.py",
        "if fields[base + 1] != sid:",
        "if False:",
    ),
    "dead-man": (
        "gimbalctl/control/cycle.py",
        "omega, frame, t_call + timeout)",
        "omega, frame, now + timeout)",
    ),
    "switch-accel": (
        "gimbalctl/control/sources.py",
        "motion.set_state(state.position, state.velocity, state.acceleration)",
        "motion.set_state(state.position, state.velocity, [0.0, 0.0, 0.0])",
    ),
    "earth-yaw-follow": (
        "gimbalctl/mavlink/setpoint.py",
        "follow = vehicle * (heading.inverse() * setpoint if earth_yaw else setpoint)",
        "follow = vehicle * setpoint",
    ),
    "lock-yaw": (
        "gimbalctl/mavlink/setpoint.py",
        "ypr = [h[0], h[1] if pitch_lock else f[1], h[2] if roll_lock else f[2]]",
        "ypr = [f[0], h[1] if pitch_lock else f[1], h[2] if roll_lock else f[2]]",
    ),
    "multiturn-zero": (
        "gimbalctl/dynamixel/calibration.py",
        "out[spec.servo_id] = tick % turn if spec.multi_turn else tick",
        "out[spec.servo_id] = tick - turn * int(tick / turn) if spec.multi_turn else tick",
    ),
}


def copy_tree(dest: Path) -> None:
    """The tracked and untracked (not ignored) files of the work tree, copied to ``dest``."""
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split("\0")
    for name in filter(None, listed):
        src = ROOT / name
        if src.is_symlink():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            os.symlink(os.readlink(src), dest / name)
        elif src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def plant(tree: Path, bug: str) -> None:
    path, old, new = BUGS[bug]
    target = tree / path
    text = target.read_text()
    if text.count(old) != 1:
        raise SystemExit(f"{bug}: the text to replace is not found once in {path}; update BUGS")
    target.write_text(text.replace(old, new))


def run_suite(tree: Path, tests: list[str], markers: str | None) -> tuple[int, list[str]]:
    """Run pytest in ``tree`` (its own gimbalctl first on the path); the failing test ids."""
    env = os.environ | {"PYTHONPATH": str(tree), "PYTHONDONTWRITEBYTECODE": "1"}
    check = subprocess.run(
        [sys.executable, "-c", "import gimbalctl, simulator; print(gimbalctl.__file__)"],
        cwd=tree,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    if not Path(check).is_relative_to(tree):
        raise SystemExit(f"the copy imports gimbalctl from {check}, not from {tree}")
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rf", *tests]
    if markers:
        cmd += ["-m", markers]
    proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    failed = sorted(set(re.findall(r"^(?:FAILED|ERROR) (\S+)", proc.stdout, re.MULTILINE)))
    return proc.returncode, failed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bugs", nargs="*", default=list(BUGS), choices=list(BUGS))
    parser.add_argument("--tests", nargs="*", default=["tests"])
    parser.add_argument("--all-markers", action="store_true", help="include slow and e2e tests")
    args = parser.parse_args()
    markers = None if args.all_markers else "not slow and not e2e"
    missed = []
    for bug in args.bugs:
        with tempfile.TemporaryDirectory(prefix=f"planted-{bug}-") as tmp:
            tree = Path(tmp)
            copy_tree(tree)
            plant(tree, bug)
            code, failed = run_suite(tree, args.tests, markers)
        print(f"== {bug}: {BUGS[bug][0]}: pytest exit {code}, {len(failed)} failing")
        for test in failed:
            print(f"   {test}")
        if not failed:
            missed.append(bug)
    if missed:
        print("NOT CAUGHT: " + ", ".join(missed))
        return 1
    print("every planted bug is caught")
    return 0


if __name__ == "__main__":
    sys.exit(main())
