"""Start-up cost: ``gimbalctl --help`` against ``python -c "import numpy"``, in one run.

Goal (issue 5): ``gimbalctl --help`` takes at most 1.5x the time of importing numpy.
Prints the median wall time of each over several runs and their ratio.

    python tests/bench/startup.py [--runs N]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def median_seconds(command: list[str], runs: int) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(command, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=15)
    runs = parser.parse_args().runs
    numpy = median_seconds([sys.executable, "-c", "import numpy"], runs)
    rows = [("python -c 'import numpy' (baseline)", numpy)]
    rows.append(("python -m gimbalctl --help", median_seconds(
        [sys.executable, "-m", "gimbalctl", "--help"], runs)))
    script = shutil.which("gimbalctl")
    if script:
        rows.append(("gimbalctl --help (console script)", median_seconds([script, "--help"], runs)))
    for label, seconds in rows:
        print(f"{label:<40} {seconds * 1000:7.1f} ms   {seconds / numpy:5.2f}x numpy")
    print("goal: gimbalctl --help <= 1.50x numpy")


if __name__ == "__main__":
    main()
