"""Benchmark: ``gimbalctl report`` of long recordings and of decompression bombs, peak memory
and time, in bounded memory whatever the file's size.

Writes its own files with gimbalctl's writer (``McapSink``, chunks closed every 50 cycles as
the recorder does every 0.5 s at 100 Hz): 1,000, 100,000 and 1,000,000 cycles (with a health
read every 20 cycles and a retarget event every 100, as ``track`` writes), and two bombs: one
zstd chunk of 1.2 GB of zeros that states its size, and one that states 1,000 bytes. Then runs
``python -m gimbalctl report FILE`` (and ``--plot``) as a child process and reads its peak RSS
(``os.wait4``'s ``ru_maxrss``), CPU time (user + system) and wall time (on a loaded machine
the wall time is the CPU time stretched by the share of a core the child got). The 1,000-cycle
report is the same-run baseline (interpreter, numpy and the imports); the ratios are against
it. ``--reuse`` keeps files already written in ``--keep DIR`` (the 1,000,000-cycle one takes
minutes to write).

``--baseline DIR`` also runs each report with the gimbalctl of DIR (a tree of an older commit,
e.g. ``git archive 056bb3f | tar -x -C DIR``) on ``PYTHONPATH``, alternating with this tree
``--rounds`` times, and prints the ratio of CPU and wall times, this tree over DIR's, per
round: the machine's load weighs on both alike.

Run: ``python tests/bench/report_scale.py [--cycles N ...] [--no-plot] [--keep DIR]
[--reuse] [--baseline DIR [--rounds N]]``.
"""

from __future__ import annotations

import argparse
import io
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import gimbalctl  # noqa: E402
from gimbalctl.recording import GimbalInfo, topics  # noqa: E402
from gimbalctl.recording.writer import McapSink  # noqa: E402
from gimbalctl.telemetry import CycleSample, Event  # noqa: E402

FLUSH_EVERY = 50  # cycles: the recorder's 0.5 s at 100 Hz


def write_recording(path: Path, cycles: int) -> float:
    """A recording of ``cycles`` synthetic live cycles at 100 Hz; returns the seconds taken."""
    started = time.perf_counter()
    with gimbalctl.open(ROOT / "config" / "sim.toml", connect=False) as g:
        info = GimbalInfo(g.geometry, g.config.servo_ids, 100.0, "bench")
    sink = McapSink(path, info)
    rng = np.random.default_rng(24)
    ticks_per_rad = 4096 / (2 * np.pi)
    from gimbalctl.dynamixel.health import ServoHealth

    health = {i: ServoHealth(i, 0, (), 35.0, 12.0) for i in (1, 2, 3)}
    for start in range(0, cycles, FLUSH_EVERY):
        k = np.arange(start, min(start + FLUSH_EVERY, cycles))
        t = k * 0.01
        goal = np.column_stack([np.sin(t / 7.0), 0.3 * np.sin(t / 3.0), 0.1 * np.cos(t / 5.0)])
        present = goal + rng.normal(0.0, 2e-4, goal.shape)
        ticks = np.rint(2048 + goal * ticks_per_rad).astype(int)
        sink.write_cycles(
            [CycleSample(t[i], goal[i], ticks[i], present[i], "live") for i in range(len(k))]
        )
        for i in k[k % 20 == 0]:
            sink.write_health(i * 0.01, health)
        for i in k[k % 100 == 0]:
            target = [float(goal[0, 0]), 0.0, 0.0]
            sink.write_event(Event(i * 0.01, "retarget", "new target", {"joints_deg": target}))
        sink.flush()
    sink.close({"cycles": cycles, "healths": 0, "events": 0, "dropped": 0})
    return time.perf_counter() - started


def write_bomb(path: Path, inflated: int, stated: int) -> None:
    """One zstd chunk of ``inflated`` zero bytes stating ``stated`` bytes (mcap's records)."""
    import zstandard
    from mcap.data_stream import RecordBuilder
    from mcap.records import Chunk, DataEnd, Footer, Header, Metadata

    with gimbalctl.open(ROOT / "config" / "sim.toml", connect=False) as g:
        meta = GimbalInfo(g.geometry, g.config.servo_ids, 100.0, "bomb").metadata()
    out = io.BytesIO()
    with zstandard.ZstdCompressor().stream_writer(out, closefd=False) as z:
        block = bytes(1 << 20)
        for _ in range(inflated >> 20):
            z.write(block)
    b = RecordBuilder()
    Header(profile="", library="bench").write(b)
    Metadata(name=topics.META_GIMBAL, metadata=meta).write(b)
    Chunk(
        compression="zstd",
        data=out.getvalue(),
        message_start_time=0,
        message_end_time=0,
        uncompressed_crc=0,
        uncompressed_size=stated,
    ).write(b)
    DataEnd(data_section_crc=0).write(b)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(b)
    path.write_bytes(b"\x89MCAP0\r\n" + b.end() + b"\x89MCAP0\r\n")


def measure(*argv: str, tree: Path = ROOT) -> tuple[float, float, float, int, str]:
    """(wall s, CPU s, peak RSS MB, exit status, last line of stderr) of ``gimbalctl argv``,
    with the gimbalctl of ``tree``."""
    started = time.perf_counter()
    env = dict(os.environ, PYTHONPATH=str(tree))
    proc = subprocess.Popen(
        [sys.executable, "-c", "import sys; from gimbalctl.cli import main; "
         "sys.exit(main(sys.argv[1:]))", *argv],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        cwd=tree,
        env=env,
    )
    assert proc.stderr is not None
    err = proc.stderr.read().decode(errors="replace")
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - started
    proc.returncode = os.waitstatus_to_exitcode(status)
    line = err.strip().splitlines()[-1] if err.strip() else ""
    cpu = usage.ru_utime + usage.ru_stime
    return wall, cpu, usage.ru_maxrss / 1024.0, proc.returncode, line


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, nargs="+", default=[1_000, 100_000, 1_000_000])
    parser.add_argument("--no-plot", action="store_true", help="skip the --plot runs")
    parser.add_argument("--keep", type=Path, help="write the files here (default: a temp dir)")
    parser.add_argument("--reuse", action="store_true", help="reuse files in --keep DIR")
    parser.add_argument("--baseline", type=Path, help="a tree of an older gimbalctl to compare")
    parser.add_argument("--rounds", type=int, default=2, help="alternations with --baseline")
    args = parser.parse_args()
    where = args.keep or Path(tempfile.mkdtemp())
    where.mkdir(parents=True, exist_ok=True)
    print(f"CPU: {os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f} at the start")
    rows = []
    for n in args.cycles:
        path = where / f"cycles-{n}.mcap"
        took = 0.0 if args.reuse and path.exists() else write_recording(path, n)
        size = path.stat().st_size
        wall, cpu, rss, code, _ = measure("report", str(path))
        rows.append((n, size, took, wall, cpu, rss, code, "report"))
        if not args.no_plot:
            png = str(where / f"{n}.png")
            wall, cpu, rss, code, _ = measure("report", str(path), "--plot", png)
            rows.append((n, size, took, wall, cpu, rss, code, "report --plot"))
    base_cpu, base_rss = rows[0][4], rows[0][5]
    print(f"\nreport of recordings (files written in {where})")
    print(
        "      cycles   file MB  written s   command           wall s   CPU s  x base"
        "   peak MB  x base"
    )
    for n, size, took, wall, cpu, rss, code, what in rows:
        print(
            f"  {n:10,d}  {size / 1e6:8.1f}  {took:9.1f}   {what:16s} {wall:7.2f} {cpu:7.2f}  "
            f"{cpu / base_cpu:6.2f}  {rss:8.1f}  {rss / base_rss:6.2f}  exit {code}"
        )
    print("  (x base: against the 1,000-cycle report of this run; CPU s = user + system)")
    print("\ndecompression bombs (one zstd chunk of 1.2 GB of zeros)")
    for label, stated in (("states 1.2 GB", 1200 << 20), ("states 1,000 B", 1000)):
        path = where / f"bomb-{stated}.mcap"
        write_bomb(path, 1200 << 20, stated)
        wall, cpu, rss, code, line = measure("report", str(path))
        print(
            f"  {label:15s} {path.stat().st_size / 1e3:6.1f} kB: wall {wall:5.2f} s, CPU "
            f"{cpu:5.2f} s, peak "
            f"{rss:6.1f} MB, exit {code}\n    {line}"
        )
    if args.baseline is not None:
        compare(args.baseline.resolve(), [where / f"cycles-{n}.mcap" for n in args.cycles],
                args.rounds)
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end (2 cores, shared)")


def compare(baseline: Path, paths: list[Path], rounds: int) -> None:
    """This tree's ``report`` against ``baseline``'s, alternating, per file and round."""
    print(f"\nthis tree against {baseline}, alternating (CPU s = user + system)")
    print("      cycles  round   base wall   base CPU   base MB    wall      CPU     MB"
          "   CPU ratio  wall ratio  load")
    for path in paths:
        cycles = int(path.stem.split("-")[1])
        for k in range(rounds):
            order = (baseline, ROOT) if k % 2 == 0 else (ROOT, baseline)
            got = {tree: measure("report", str(path), tree=tree) for tree in order}
            (bw, bc, bm, bx, _), (w, c, m, x, _) = got[baseline], got[ROOT]
            print(
                f"  {cycles:10,d}  {k + 1:5d}  {bw:10.2f} {bc:10.2f} {bm:9.1f}  {w:7.2f} {c:8.2f} "
                f"{m:6.1f}   {c / bc:9.3f}  {w / bw:10.3f}  {os.getloadavg()[0]:4.1f}"
                + ("" if bx == x == 0 else f"  exit {bx}/{x}")
            )


if __name__ == "__main__":
    main()
