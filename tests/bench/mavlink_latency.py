"""Benchmark: latency from a MAVLink setpoint to the Sync Write that carries it.

The gimbal is the built-in simulator on the wall clock with live control in its thread (100 Hz)
and the MAVLink device served in another thread on UDP 127.0.0.1; a pymavlink ground station in
the main thread sends GIMBAL_DEVICE_SET_ATTITUDE (yaw alternating ±20°, the gimbal at rest
before each). Trials come in pairs, one MAVLink and one direct, both started at the same phase
of the control cycle (the time left until the next cycle is due, read from the cycle), the
phases spread evenly over the period: the wait for the next cycle is most of either latency,
and a free-running start is not uniform in phase (the threads hand the GIL to each other at the
cycle's edges), which biased the ratio by more than what MAVLink adds. A telemetry observer (in
the cycle's thread) marks the first control cycle whose commanded goal moved; the latency is
the time from ``sendto`` to that cycle's Sync Write (the simulator records every Goal Position
written with its ``time.monotonic`` time; a jerk-limited start may not change a tick in the
first cycles, so the tick alone cannot say which write carries it). The main thread blocks on
an event meanwhile (a polling observer would hold the GIL the serving thread needs, and slow
the MAVLink path only).

Baseline in the same run, alternating with the MAVLink trials: the same targets handed to
``LiveControl.set_joint_target`` directly (no MAVLink); the ratio of the medians is the
figure the issue bounds (at most 1.3). Both include the wait for the next control cycle
(uniform over one period), which MAVLink cannot shorten.

Stages of the MAVLink path, each as ms after ``sendto`` (median, p95): ``due`` the next control
cycle was due then (the phase; the same in both paths); ``wake`` the serving
thread runs with the datagram (select returned, GIL held); ``parsed`` pymavlink decoded it
(and checked the signature, none here); ``state`` the device read live control's state (the IK
seed); ``ik`` the joint angles solved; ``posted`` ``set_joint_target`` returned; ``taken``
the control cycle took the command; ``write`` the Sync Write. For the direct path: ``due``,
``posted``, ``taken``, ``write``.

Run: ``python tests/bench/mavlink_latency.py [--trials N] [--seed S] [--switch-ms MS]``
(``--switch-ms 5`` measures with Python's default switch interval).
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import random
import socket
import statistics
import sys
import threading
import time
from pathlib import Path

from pymavlink.dialects.v20 import common as mav

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import gimbalctl  # noqa: E402
import gimbalctl.mavlink.device as device_module  # noqa: E402
import gimbalctl.mavlink.transport as transport  # noqa: E402
from gimbalctl.formats.mavlinkconfig import MavlinkConfig  # noqa: E402
from gimbalctl.mavlink import GimbalDevice, MavlinkLink, serve  # noqa: E402

Marks = dict[str, float]


class Moved:
    """Telemetry observer in the cycle's thread: the monotonic time of the first cycle after
    :meth:`arm` whose commanded goal moved, signalled by an event."""

    def __init__(self) -> None:
        self.before: list[float] | None = None
        self.armed_at = math.inf
        self.at = math.nan
        self.event = threading.Event()
        self.starts: list[float] = []  # every cycle's start (its clock), s

    def arm(self, t0: float) -> None:
        self.at, self.armed_at = math.nan, t0
        self.event.clear()

    def on_cycle(self, sample) -> None:
        t = time.monotonic()
        self.starts.append(sample.t)
        goal = sample.goal.tolist()
        before, self.before = self.before, goal
        if before is not None and t > self.armed_at and goal != before:
            self.at, self.armed_at = t, math.inf
            self.event.set()

    def on_health(self, t, health) -> None:
        pass

    def on_event(self, event) -> None:
        pass


def stamp(marks: Marks, name: str, fn):
    """``fn`` wrapped to record in ``marks[name]`` when it returns (the first time per trial)."""

    def wrapped(*args, **kwargs):
        out = fn(*args, **kwargs)
        marks.setdefault(name, time.monotonic())
        return out

    return wrapped


def instrument(link, live, marks: Marks) -> None:
    """Stamp each stage of the MAVLink path into ``marks`` (see the module docstring)."""
    recv = link.conn.recv

    def first_recv():
        marks.setdefault("wake", time.monotonic())  # select returned, this thread runs
        return recv()

    link.conn.recv = first_recv
    link._parse = stamp(marks, "parsed", link._parse)
    device_module.reachable_joints = stamp(marks, "ik", device_module.reachable_joints)
    cycle = live.cycle
    apply = cycle._apply

    def taken(command, now):
        marks.setdefault("taken", time.monotonic())
        return apply(command, now)

    cycle._apply = taken


class Posts:
    """Live control as the device sees it, stamping ``state`` and ``posted``."""

    def __init__(self, live, marks: Marks) -> None:
        self.live, self.marks = live, marks

    def state(self):
        out = self.live.state()
        if "wake" in self.marks:  # the serving thread's other reads are not of this trial
            self.marks.setdefault("state", time.monotonic())
        return out

    def set_joint_target(self, joints) -> None:
        self.live.set_joint_target(joints)
        self.marks.setdefault("posted", time.monotonic())

    def __getattr__(self, name):
        return getattr(self.live, name)


def sync_write(recorder, moved_at: float) -> float:
    """Time of the Sync Write of the cycle that published at ``moved_at``: the last Goal
    Position written to servo 1 before it."""
    return max(g.t for g in list(recorder.goals) if g.servo_id == 1 and g.t <= moved_at)


GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def start_at(cycle, phase: float) -> None:
    """Sleep until ``phase`` s before a control cycle is due (the cycle's own schedule)."""
    now = time.monotonic()
    due = cycle._next_t  # the next cycle's due time on the wall clock (private: a bench)
    while due - phase < now + 0.001:  # at least 1 ms ahead, so the sleep can end in time
        due += cycle.period
    time.sleep(due - phase - now)


def wait_rest(live, timeout=5.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not live.state().moving:
            return
        time.sleep(0.01)
    raise TimeoutError(f"the gimbal did not come to rest: {live.state()}")


def summary(values: list[float]) -> tuple[float, float]:
    """(median, p95) of ``values`` (s) in ms."""
    ms = sorted(v * 1000 for v in values)
    return statistics.median(ms), ms[min(len(ms) - 1, round(0.95 * (len(ms) - 1)))]


MAVLINK_STAGES = ("due", "wake", "parsed", "state", "ik", "posted", "taken", "write")
DIRECT_STAGES = ("due", "posted", "taken", "write")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=60)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--switch-ms",
        type=float,
        default=None,
        help="the GIL switch interval serve() sets, ms (default: the package's SWITCH_S)",
    )
    args = ap.parse_args()
    if args.switch_ms is not None:
        transport.SWITCH_S = args.switch_ms / 1000.0
    offset = random.Random(args.seed).random()
    gimbal = gimbalctl.open(ROOT / "config" / "sim.toml")
    recorder = gimbal.simulator.recorder
    moved = Moved()
    gimbal.telemetry.subscribe(moved)
    live = gimbal.live(thread=True)
    period = live.cycle.period
    marks: Marks = {}
    posts = Posts(live, marks)
    settings = MavlinkConfig()
    link = MavlinkLink("udpin:127.0.0.1:0", system_id=1, component_id=154)
    port = link.conn.port.getsockname()[1]
    instrument(link, live, marks)
    device = GimbalDevice(
        posts,
        gimbal.geometry,
        settings,
        servo_ids=gimbal.config.servo_ids,
        home=gimbal.home_orientation,
        clock=gimbal.clock,
        send=link.send,
    )
    stop = threading.Event()
    server = threading.Thread(
        target=serve,
        args=(device, link, gimbal.clock),
        kwargs={"should_stop": stop.is_set, "max_wait_s": 0.05},
    )
    server.start()
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    enc = mav.MAVLink(None, srcSystem=1, srcComponent=190)
    trials: dict[str, list[Marks]] = {"mavlink": [], "direct": []}
    load = [os.getloadavg()[0]]
    cycles = (live.cycles, live.late_cycles)
    try:
        for i in range(2 * args.trials):
            yaw = math.radians(20 if i % 4 < 2 else -20)
            wait_rest(live)
            if i % 2 == 0:  # the pair's phase: a low-discrepancy sequence over the period
                phase = (offset + (i // 2) * GOLDEN) % 1.0 * period
            start_at(live.cycle, phase)
            marks.clear()
            if i % 2 == 0:
                half = yaw / 2  # FRD yaw = -REP 103 yaw; quaternion about z (down)
                q = [math.cos(half), 0.0, 0.0, math.sin(-half)]
                buf = mav.MAVLink_gimbal_device_set_attitude_message(
                    1, 154, 32, q, math.nan, math.nan, math.nan
                ).pack(enc)
                t0 = time.monotonic()
                marks["due"] = live.cycle._next_t
                moved.arm(t0)
                gcs.sendto(buf, ("127.0.0.1", port))
                kind = "mavlink"
            else:
                t0 = time.monotonic()
                marks["due"] = live.cycle._next_t
                moved.arm(t0)
                posts.set_joint_target([yaw, 0.0, 0.0])
                kind = "direct"
            if not moved.event.wait(2.0):
                raise TimeoutError(f"{kind} trial {i}: no goal moved within 2 s")
            marks["write"] = sync_write(recorder, moved.at)
            trials[kind].append({k: v - t0 for k, v in marks.items()})
        cycles = (live.cycles - cycles[0], live.late_cycles - cycles[1])
    finally:
        stop.set()
        server.join(5)
        live.close()
        link.close()
        gimbal.close()
        gcs.close()
    load.append(os.getloadavg()[0])
    switch = transport.SWITCH_S * 1000
    gaps = sorted(b - a for a, b in itertools.pairwise(moved.starts))
    print(
        f"latency setpoint -> the Sync Write that carries it, {args.trials} trials each, "
        f"load average {load[0]:.1f} -> {load[1]:.1f}, switch interval while serving "
        f"{switch:g} ms; control cycles: {cycles[1]} of {cycles[0]} late by more than a "
        f"period, start to start p99 {gaps[int(0.99 * (len(gaps) - 1))] * 1000:.1f} ms, "
        f"max {gaps[-1] * 1000:.1f} ms"
    )
    report(trials)


def report(trials: dict[str, list[Marks]]) -> None:
    print("  ms after the setpoint is sent:")
    print(f"  {'stage':8s} {'median':>7s} {'p95':>7s}")
    for kind, stages in (("mavlink", MAVLINK_STAGES), ("direct", DIRECT_STAGES)):
        print(f" {kind}:")
        for stage in stages:
            values = [m[stage] for m in trials[kind] if stage in m]
            if len(values) == len(trials[kind]):
                med, p95 = summary(values)
                print(f"  {stage:8s} {med:7.2f} {p95:7.2f}")
    total = {k: [m["write"] for m in v] for k, v in trials.items()}
    ms = {k: sorted(x * 1000 for x in v) for k, v in total.items()}
    for kind in ("mavlink", "direct"):
        print(f"  {kind} total: min {ms[kind][0]:.2f}  max {ms[kind][-1]:.2f}")
    med = {k: statistics.median(v) for k, v in ms.items()}
    p95 = {k: summary(v)[1] for k, v in total.items()}
    gap = [m["posted"] for m in trials["mavlink"]]
    both = zip(trials["mavlink"], trials["direct"], strict=True)
    pairs = [m["write"] - d["write"] for m, d in both]
    print(
        f"  MAVLink's own part (sendto -> posted): median {summary(gap)[0]:.2f} ms; "
        f"paired difference mavlink - direct (same phase): median {summary(pairs)[0]:.2f} ms"
    )
    print(
        f"  ratio mavlink/direct (same run): median {med['mavlink'] / med['direct']:.2f} "
        f"({med['mavlink']:.2f} / {med['direct']:.2f} ms), p95 "
        f"{p95['mavlink'] / p95['direct']:.2f}  [goal: median ratio <= 1.3]"
    )


if __name__ == "__main__":
    main()
