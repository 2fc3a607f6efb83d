"""``gimbalctl doctor`` against a simulator in another process (issue 22): over a pty the
simulator's own hold of the pty (its master side) is recognised, not reported as a process to
close, and over both a pty and TCP every check of the list reaches a result.

Every wait is on a condition with a bounded timeout; none is a fixed sleep.
"""

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
SIM = ROOT / "config" / "sim.toml"
IDS = (1, 2, 3)
PER_SERVO = ("model", "Return Delay Time", "position", "position limits", "input voltage",
             "temperature", "Hardware Error Status")

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux ptys"),
]


@pytest.fixture(params=["pty", "tcp"])
def served(request, first_line, stop_process):
    where = ["--pty"] if request.param == "pty" else ["--tcp", "0"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "gimbalctl", "--config", str(SIM), "sim", *where],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    try:
        yield request.param, first_line(proc.stdout, 30.0, proc), proc.pid
    finally:
        stop_process(proc, signal.SIGINT)


def test_doctor_gives_the_whole_checklist(served):
    kind, port, sim_pid = served
    done = subprocess.run(
        [sys.executable, "-m", "gimbalctl", "--config", str(SIM), "--port", port, "--json",
         "doctor"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    report = json.loads(done.stdout)
    checks = {c["name"]: c for c in report["checks"]}
    assert report["ok"] is True
    if kind == "pty":
        host = ["port exists", "port access", "port free", "latency timer"]
        assert f"(pid {sim_pid}) from the pty's master side" in checks["port free"]["detail"]
    else:
        host = ["port"]
    servo = [f"ID {i} {what}" for i in IDS for what in PER_SERVO]
    expected = [*host, "servos found", *servo, "Sync Read round trip"]
    assert sorted(checks) == sorted(expected)
    assert [c["name"] for c in report["checks"]][: len(host) + 1] == [*host, "servos found"]
