"""Setup over a TCP link (issue 22): the link's baud rate is the far end's, not the host's to
set, so a scan tries that one rate (the same servos are not counted again at every rate); the
driver's refusal to move a servo to another rate there is tested in
tests/gimbalctl/dynamixel/test_setup.py."""

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
SIM = ROOT / "config" / "sim.toml"


@pytest.mark.e2e
def test_a_scan_over_tcp_counts_each_servo_once(first_line, stop_process):
    proc = subprocess.Popen(
        [sys.executable, "-m", "gimbalctl", "--config", str(SIM), "sim", "--tcp", "0"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    try:
        url = first_line(proc.stdout, 30.0, proc)
        done = subprocess.run(
            [sys.executable, "-m", "gimbalctl", "--config", str(SIM), "--port", url, "--json",
             "setup", "--scan"],
            cwd=ROOT, capture_output=True, text=True, timeout=120,
        )
    finally:
        stop_process(proc, signal.SIGINT)
    assert done.returncode == 0, done.stderr
    servos = json.loads(done.stdout)["servos"]
    assert [(s["id"], s["baudrate"], s["protocol"]) for s in servos] == [
        (1, 1_000_000, 2.0), (2, 1_000_000, 2.0), (3, 1_000_000, 2.0)]
