"""Every subcommand on a corpus of hostile inputs: never a traceback, the documented exit code.

Each case runs ``gimbalctl`` in-process on the built-in simulator's virtual clock (nothing
waits on the wall) twice: as a person types it and with ``--json``. A person gets one
``error:`` line on stderr (no traceback, no Python ``None``, no numpy warning); ``--json``
gets exactly one JSON document on stdout with ``ok`` false, the error's ``kind`` and the
command's name. Exit codes as the README documents them: 2 usage or config error, 3 refused
plan, 4 bus or servo fault. Files that would block (a FIFO), never end (``/dev/zero``) or are
not files (a directory) are refused before a byte is read.
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import simulator
from gimbalctl.cli import main

ROOT = Path(__file__).resolve().parents[1]
SIM = ROOT / "config" / "sim.toml"
HUGE = "9" * 400  # beyond any float
ENORMOUS = "9" * 5000  # beyond Python's int-from-string limit
COMMANDS = {  # every subcommand (the README's synopsis)
    "scan",
    "status",
    "move",
    "run",
    "plan",
    "home",
    "torque",
    "sim",
    "demo",
    "report",
    "track",
    "jog",
    "mavlink",
    "doctor",
    "setup",
    "calibrate",
    "completion",
    "ros2",
}


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, str]:
    """Hostile files by name: configs, waypoint files, recordings."""
    d = tmp_path_factory.mktemp("hostile")
    sim = SIM.read_text()

    def write(name: str, text: str | bytes) -> str:
        path = d / name
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
        return str(path)

    fifo = d / "fifo.toml"
    os.mkfifo(fifo)
    wp = "[[waypoint]]\n"
    return {
        "fifo": str(fifo),
        "dir": str(d),
        "speed_1e308": write(
            "s.toml", sim.replace("max_speed_deg_s = 180.0", "max_speed_deg_s = 1e308", 1)
        ),
        "jerk_tiny": write(
            "j.toml", sim.replace("max_jerk_deg_s3 = 7200.0", "max_jerk_deg_s3 = 1e-300", 1)
        ),
        "settle_huge": write(
            "t.toml", sim.replace("settle_timeout_s = 2.0", "settle_timeout_s = 1e308")
        ),
        "nul_port": write("n.toml", sim.replace('port = "sim"', 'port = "/dev/tty\\u0000USB0"')),
        "typo_key": write("p.toml", sim.replace('port = "sim"', 'prot = "sim"')),
        "huge_int": write("h.toml", sim.replace("retries = 2", f"retries = {HUGE}")),
        "enormous_int": write("e.toml", sim.replace("retries = 2", f"retries = {ENORMOUS}")),
        "deep": write("d.toml", "x = " + "[" * 100_000 + "]" * 100_000 + "\n"),
        "binary": write("b.toml", b"\xff\xfe\x00\x01" * 100),
        "empty": write("empty.toml", ""),
        "wp_ypr_typo": write("w1.toml", wp + "ypr = [1, 2, 3]\n"),
        "wp_inf": write("w2.toml", wp + "ypr_deg = [1e400, 0, 0]\n"),
        "wp_huge": write("w3.toml", wp + f"ypr_deg = [{HUGE}, 0, 0]\n"),
        "wp_nan": write("w4.toml", wp + "quat = [nan, 0, 0, 1]\n"),
        "wp_zero_quat": write("w5.toml", wp + "quat = [0, 0, 0, 0]\n"),
        "wp_limit": write("w6.toml", wp + "ypr_deg = [0, 120, 0]\n"),
        "wp_speed": write("w7.toml", wp + "ypr_deg = [10, 0, 0]\nspeed_deg_s = 5e-324\n"),
        "wp_hold": write("w8.toml", wp + "ypr_deg = [10, 0, 0]\nhold_s = 1e308\n"),
        "mcap_garbage": write("g.mcap", b"\x89MCAP0\r\n" + b"\x00" * 64),
        "mcap_text": write("t.mcap", "not a recording\n"),
    }


def _cases(f: dict[str, str]) -> list[tuple[list[str], int]]:
    """(argv, exit code) for every subcommand."""
    cfg = ["--config", str(SIM)]
    bad_configs = [
        (f[name], 2)
        for name in (
            "fifo",
            "dir",
            "speed_1e308",
            "jerk_tiny",
            "settle_huge",
            "nul_port",
            "typo_key",
            "huge_int",
            "enormous_int",
            "deep",
            "binary",
            "empty",
        )
    ]
    out: list[tuple[list[str], int]] = []
    for config, code in [*bad_configs, ("/dev/zero", 2), ("nosuch", 2), ("a\0b", 2)]:
        for command in (
            ["status"],
            ["scan"],
            ["home"],
            ["move", "--ypr", "1,2,3"],
            ["plan", "tour"],
            ["torque", "on"],
            ["doctor"],
            ["calibrate", "--yes"],
            ["setup", "--scan"],
            ["ros2"],
        ):
            out.append((["--config", config, *command], code))
    out += [
        (["--port", "/dev/tty\0S0", "status"], 2),
        (["--port", "\x01", "move", "--ypr", "1,0,0"], 2),
        (["--port", "/dev/tty\0S0", "demo"], 2),
        (["--port", "/dev/tty\0S0", "mavlink"], 2),
    ]
    for value in (
        "1e999,0,0",
        "nan,0,0",
        f"{HUGE},0,0",
        f"{ENORMOUS},0,0",
        "a,b,c",
        "1,2",
        "1,2,3,4",
        "",
        ",,",
        "0x10,0,0",
        "∞,0,0",
    ):
        out.append(([*cfg, "move", "--ypr", value], 2))
    for flag, value in (
        ("--quat", "0,0,0,0"),
        ("--quat", "nan,0,0,1"),
        ("--quat-wxyz", "1e309,0,0,0"),
        ("--axis-angle", "0,0,0,30"),
        ("--axis-angle", f"1,0,0,{HUGE}"),
        ("--look-at", "0,0,0"),
        ("--look-at", "nan,1,1"),
    ):
        out.append(([*cfg, "move", flag, value], 2))
    for timing in (
        ["--duration", "-1"],
        ["--duration", "nan"],
        ["--duration", "1e308"],
        ["--duration", "0"],
        ["--speed", "0"],
        ["--speed", "inf"],
        ["--speed", "5e-324"],
        ["--duration", HUGE],
        ["--speed", "-3"],
    ):
        out.append(([*cfg, "move", "--ypr", "10,0,0", *timing], 2))
    out += [
        ([*cfg, "move", "--ypr", "0,120,0"], 3),  # beyond pitch's range: refused plan
        ([*cfg, "move", "--sped", "10"], 2),
        ([*cfg, "move"], 2),
        ([*cfg, "move", "--ypr", "1,2,3", "--quat", "0,0,0,1"], 2),
        ([*cfg, "move", "--ypr", "1,2,3", "--relative", "sideways"], 2),
    ]
    for name in (
        "fifo",
        "dir",
        "binary",
        "empty",
        "deep",
        "wp_ypr_typo",
        "wp_inf",
        "wp_huge",
        "wp_nan",
        "wp_zero_quat",
        "wp_speed",
        "wp_hold",
        "enormous_int",
    ):
        out.append(([*cfg, "plan", f[name]], 2))
        out.append(([*cfg, "run", f[name]], 2))
    out += [
        ([*cfg, "plan", f["wp_limit"]], 3),
        ([*cfg, "run", f["wp_limit"]], 3),
        ([*cfg, "plan", "/dev/zero"], 2),
        ([*cfg, "plan", "tuor"], 2),
        ([*cfg, "plan", "tour", "--csv", "/nonexistent/dir/x.csv"], 2),
        ([*cfg, "plan", "tour", "--plot", f"{f['dir']}/x.weird"], 2),
        ([*cfg, "plan", "tour", "--plot", f["dir"]], 2),
        ([*cfg, "torque", "sideways"], 2),
        ([*cfg, "sim", "--tcp", "99999"], 2),
        ([*cfg, "sim", "--tcp", "-1"], 2),
        ([*cfg, "sim", "--tcp", HUGE], 2),
        ([*cfg, "status", "--watch", "--rate", "nan"], 2),
        ([*cfg, "status", "--watch", "--rate", "1e308"], 2),
        ([*cfg, "track", "--rate-timeout", "nan"], 2),
        ([*cfg, "track", "--rate-timeout", "-1"], 2),
        ([*cfg, "jog"], 2),  # not a terminal (and with --json: refused)
        ([*cfg, "jog", "--speed", "nan"], 2),
        ([*cfg, "completion", "fish"], 2),
        ([*cfg, "setup", "--assign", "nosuchjoint"], 2),
        ([*cfg, "setup", "--baud", HUGE], 2),
        ([*cfg, "mavlink", "--url", "\0"], 2),
        # refused before any DDS participant exists (nothing may reach the network here)
        ([*cfg, "ros2", "--domain", "233"], 2),
        ([*cfg, "ros2", "--domain", HUGE], 2),
        ([*cfg, "ros2", "--state-rate", "nan"], 2),
        ([*cfg, "ros2", "--state-rate", "1e308"], 2),
        ([*cfg, "ros2", "--node-name", "9 bad/name"], 2),
        ([*cfg, "ros2", "--namespace", "no-leading-slash!"], 2),
        ([*cfg, "ros2", "--backend", "zenoh"], 2),
        (["nosuchcommand"], 2),
        ([], 2),
        (["--config"], 2),
    ]
    for name in ("dir", "binary", "empty", "mcap_garbage", "mcap_text"):
        out.append(([*cfg, "report", f[name]], 2))
    out.append(([*cfg, "report", "/dev/zero"], 2))
    return out  # report on a FIFO: test_report_refuses_a_fifo (a child process: it may block)


def _ids(cases):
    return [" ".join(a if len(a) < 40 else a[:20] + "..." for a in argv) for argv, _ in cases]


def _run(argv: list[str], monkeypatch, capsys, stdin: bytes = b"") -> tuple[int, str, str]:
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(stdin), encoding="utf-8"))
    code = main(argv, clock=simulator.VirtualClock())
    out, err = capsys.readouterr()
    return code, out, err


def _assert_clean(err: str) -> None:
    assert "Traceback" not in err and "RuntimeWarning" not in err and "None" not in err, err
    lines = [line for line in err.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1, err


def test_every_subcommand_on_the_hostile_corpus(files, monkeypatch, capsys):
    """Every case: the documented exit code and one error line; with ``--json`` one document
    (``ok`` false, ``kind``, ``command``) and the same code."""
    failures = []
    for argv, expected in _cases(files):
        try:
            code, out, err = _run(argv, monkeypatch, capsys)
            assert code == expected, f"exit {code}, expected {expected}: {err}"
            _assert_clean(err)
            code, out, err = _run(["--json", *argv], monkeypatch, capsys)
            assert code == expected, f"--json: exit {code}, expected {expected}: {err}"
            doc = json.loads(out)
            assert doc["ok"] is False and doc["kind"] and doc["error"], doc
            assert "Traceback" not in err and "None" not in doc["error"], err
            command = next((w for w in argv if w in COMMANDS), None)
            assert doc["command"] == command, doc
        except AssertionError as exc:
            failures.append(f"{' '.join(argv)[:120]!r}: {str(exc)[:400]}")
    assert not failures, "\n".join(failures)


HOSTILE_LINES = [
    b"[" * 100_000,
    b'{"ypr_deg": [' + HUGE.encode() + b", 0, 0]}",
    b'{"ypr_deg": [' + ENORMOUS.encode() + b", 0, 0]}",
    b'{"ypr_deg": [1e400, 0, 0]}',
    b'{"ypr_deg": [NaN, 0, 0]}',
    b'{"ypr_deg": [0, 120, 0]}',
    b'{"quat": [0, 0, 0, 0]}',
    b'{"rate_deg_s": [1e308, 0, 0]}',
    b'{"look_at": [0, 0, 0]}',
    b'{"ypr_deg": "30"}',
    b"\xff\xfe\xfd",
    b"x" * 100_000,
    b'{"ypr_deg": [1, 2, 3], "frame": "base"}',
    b"null",
    b'{"' + b"k" * 3000 + b'": 1}',
]


def test_track_names_and_skips_every_hostile_line(monkeypatch, capsys):
    """Each hostile line is named on stderr and skipped; the valid lines around them are
    followed; exit 0 (``--strict``: exit 2 at the first)."""
    good = b'{"ypr_deg": [20, 0, 0]}'
    stdin = b"\n".join([good, *HOSTILE_LINES, good]) + b"\n" + b"y" * 50_000  # no final newline
    code, out, err = _run(["--json", "--config", str(SIM), "track"], monkeypatch, capsys, stdin)
    assert code == 0, err
    assert "Traceback" not in err
    doc = json.loads(out)
    assert doc["command"] == "track" and doc["targets"] == 2
    last = len(HOSTILE_LINES) + 3  # the line without a newline, longer than the limit
    assert [r["line"] for r in doc["rejected"]] == [*range(2, len(HOSTILE_LINES) + 2), last]
    for number in range(2, len(HOSTILE_LINES) + 2):
        assert f"track: line {number}: " in err
    code, out, err = _run(
        ["--json", "--config", str(SIM), "track", "--strict"],
        monkeypatch,
        capsys,
        b"\n".join([good, HOSTILE_LINES[0]]) + b"\n",
    )
    assert code == 2 and json.loads(out)["kind"] == "UsageError" and "line 2" in err


def test_report_refuses_a_fifo(files):
    """``report FIFO``: exit 2 at once naming the file (it used to wait for a writer forever);
    in a child process with a deadline, so a regression fails instead of hanging the suite."""
    run = subprocess.run(
        [sys.executable, "-m", "gimbalctl", "report", files["fifo"]],
        capture_output=True,
        text=True,
        timeout=60,
        stdin=subprocess.DEVNULL,
    )
    assert run.returncode == 2 and "FIFO" in run.stderr and "Traceback" not in run.stderr


def test_the_corpus_covers_every_subcommand(files):
    """A subcommand added to the parser without a hostile case here fails this test."""
    import argparse

    from gimbalctl.cli.parser import build_parser

    registered = {
        name
        for action in build_parser()._actions
        if isinstance(action, argparse._SubParsersAction)
        for name in action.choices
    }
    covered = {w for argv, _ in _cases(files) for w in argv if w in COMMANDS}
    assert registered <= COMMANDS, registered - COMMANDS
    assert registered <= covered, registered - covered
