"""The from-the-box walk, run exactly as written: the fenced block after the marker
``<!-- walk:from-the-box -->`` in README.md or docs/*.md (wherever it lives), in bash, on a
``gimbalctl sim --factory`` (factory-fresh servos, plugged in one at a time). Every command must
succeed (``bash -e``); then the walk's output (where setup found each servo and what it made of
it, doctor's verdict, the pose status reports after the move) and the config it wrote are
checked."""

import contextlib
import os
import re
import shutil
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
MARKER = "<!-- walk:from-the-box -->"

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux ptys"),
]


def walk_block() -> str:
    found = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = doc.read_text(encoding="utf-8")
        if MARKER in text:
            after = text.split(MARKER, 1)[1]
            block = re.match(r"\s*```(?:bash|sh)\n(.*?)\n```", after, re.DOTALL)
            assert block, f"{doc}: no fenced bash block right after {MARKER}"
            found.append(block.group(1))
    assert len(found) == 1, f"{MARKER} must appear exactly once in README.md and docs/*.md"
    return found[0]


def test_the_walk_finds_exactly_one_block():
    assert "setup" in walk_block() and "calibrate" in walk_block() and "doctor" in walk_block()


def test_the_from_the_box_walk_runs_as_written(tmp_path):
    script = walk_block()
    shutil.copytree(ROOT / "config", tmp_path / "config")
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    proc = subprocess.Popen(
        ["bash", "-euo", "pipefail", "-c", script], cwd=tmp_path, env=env,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        else:
            with contextlib.suppress(ProcessLookupError):  # the simulator, if the walk failed
                os.killpg(proc.pid, signal.SIGTERM)
    assert proc.returncode == 0, f"the walk failed:\n{out}\n{err}"
    assert "ID 1 XM430-W350 (firmware 48) at 57600 bps, Protocol 2.0" in out  # the scan
    for joint, sid in (("yaw", 1), ("pitch", 2), ("roll", 3)):
        assert f"{joint}: ID 1 XM430-W350 (firmware 48) at 57600 bps, Protocol 2.0 -> ID {sid} " \
               "at 1000000 bps" in out
    assert "checks passed" in out  # doctor
    config = tomllib.loads((tmp_path / "my-gimbal.toml").read_text())
    assert config["bus"]["baudrate"] == 1_000_000
    assert [j["id"] for j in config["joint"]] == [1, 2, 3]
    landed = re.findall(r"joints\s+yaw\s+(-?[\d.]+)°, pitch\s+(-?[\d.]+)°, roll\s+(-?[\d.]+)°", out)
    assert landed, out
    # the last status: within the move's 0.5° position tolerance of the goal
    assert [float(v) for v in landed[-1]] == pytest.approx([30.0, 10.0, 0.0], abs=0.5)
