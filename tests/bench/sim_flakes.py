"""Spurious failures of ``gimbalctl --port <sim> status`` against ``gimbalctl sim`` (issue 22).

Starts ``gimbalctl sim --pty`` (and/or ``--tcp 0``) in a process of its own, ``--busy K``
processes that spin on a core each, and runs ``gimbalctl --port <device> status`` ``--n`` times
one after another (a new process each, as a user or a CI script does), for each transport.
Prints, per transport, the calls that failed with their error lines, the count, and the
wall time per call; the load average before and after. Exit status 1 if any call failed.

Run under ``nice`` on a shared machine (the relative priority of the client, the simulator and
the busy loops is what matters, and it is unchanged): ``nice -n 10 python
tests/bench/sim_flakes.py --n 500 --busy 3``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
GIMBALCTL = [sys.executable, "-m", "gimbalctl"]


def _busy(k: int) -> list[subprocess.Popen[bytes]]:
    spin = "while True:\n    pass\n"
    return [subprocess.Popen([sys.executable, "-c", spin]) for _ in range(k)]


def _serve(transport: str, env: dict[str, str]) -> tuple[subprocess.Popen[str], str]:
    where = ["--pty"] if transport == "pty" else ["--tcp", "0"]
    sim = subprocess.Popen(
        [*GIMBALCTL, "sim", *where], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env=env,
    )
    assert sim.stdout is not None
    line = sim.stdout.readline().strip()
    if not line:
        sim.kill()
        raise SystemExit(f"gimbalctl sim {' '.join(where)} printed no device: {sim.stderr}")
    return sim, line


def run(transport: str, n: int, env: dict[str, str], show: int) -> tuple[int, float]:
    """``n`` status calls on one transport -> (failures, mean seconds per call)."""
    sim, device = _serve(transport, env)
    failures = 0
    started = time.perf_counter()
    try:
        for k in range(n):
            done = subprocess.run(
                [*GIMBALCTL, "--port", device, "status"], capture_output=True, text=True,
                env=env, timeout=60,
            )
            if done.returncode != 0:
                failures += 1
                if failures <= show:
                    err = " | ".join(done.stderr.strip().splitlines()[-3:])
                    print(f"  {transport} call {k + 1}: exit {done.returncode}: {err}", flush=True)
    finally:
        sim.terminate()
        sim.wait(timeout=10)
    return failures, (time.perf_counter() - started) / n


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=100, help="status calls per transport")
    p.add_argument("--busy", type=int, default=3, help="busy-loop processes beside")
    p.add_argument("--transport", choices=["pty", "tcp", "both"], default="both")
    p.add_argument("--show", type=int, default=10, help="failures printed per transport")
    args = p.parse_args()
    env = dict(os.environ)
    state = Path(env.get("TMPDIR", "/tmp")) / f"sim_flakes-{os.getpid()}"
    env["XDG_STATE_HOME"] = str(state)  # never the user's remembered simulator
    transports = ["pty", "tcp"] if args.transport == "both" else [args.transport]
    print(f"load average before: {os.getloadavg()}; {os.cpu_count()} cores; "
          f"{args.busy} busy loops; {args.n} calls per transport", flush=True)
    spinners = _busy(args.busy)
    total = 0
    try:
        for transport in transports:
            failures, per_call = run(transport, args.n, env, args.show)
            total += failures
            print(f"{transport}: {failures} failures in {args.n} calls "
                  f"({per_call:.2f} s per call; load average {os.getloadavg()[0]:.2f})",
                  flush=True)
    finally:
        for s in spinners:
            s.kill()
            s.wait()
    return 1 if total else 0


if __name__ == "__main__":
    sys.exit(main())
