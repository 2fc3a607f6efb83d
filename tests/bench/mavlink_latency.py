"""Benchmark: latency from a MAVLink setpoint to the Sync Write that carries it.

The gimbal is the built-in simulator on the wall clock with live control in its thread (100 Hz)
and the MAVLink device served in another thread on UDP 127.0.0.1; a pymavlink ground station in
the main thread sends GIMBAL_DEVICE_SET_ATTITUDE (yaw alternating ±20°, the gimbal at rest
before each). A telemetry observer finds the first control cycle whose
commanded goal moved; the latency is the time from ``sendto`` to that cycle's Sync Write (the
simulator records every Goal Position written with its ``time.monotonic`` time; a jerk-limited
start may not change a tick in the first cycles, so the tick alone cannot say which write
carries it). The times the serving thread wakes with the datagram and the device hands the
target to live control are recorded too, so the MAVLink part (thread wake-up, parse, inverse
kinematics, hand-off) and the wait for the next control cycle are printed apart. Baseline in
the same run: the same targets handed to ``LiveControl.set_joint_target`` directly (no
MAVLink), so the ratio shows what the MAVLink path adds to the live loop's own wait for its
next cycle.

Run: ``python tests/bench/mavlink_latency.py [--trials N]``.
"""

from __future__ import annotations

import argparse
import itertools
import math
import socket
import statistics
import sys
import threading
import time
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mav

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import gimbalctl  # noqa: E402
from gimbalctl.formats.mavlinkconfig import MavlinkConfig  # noqa: E402
from gimbalctl.mavlink import GimbalDevice, MavlinkLink, serve  # noqa: E402


class Stamps:
    """Telemetry observer: the monotonic time and commanded goal (rad) of every cycle; with
    the simulator's record of Goal Positions written, the Sync Write of a given cycle."""

    def __init__(self, recorder) -> None:
        self.recorder = recorder
        self.cycles: list[tuple[float, np.ndarray]] = []
        self.lock = threading.Lock()

    def on_cycle(self, sample) -> None:
        with self.lock:
            self.cycles.append((time.monotonic(), np.array(sample.goal)))

    def on_health(self, t, health) -> None:
        pass

    def on_event(self, event) -> None:
        pass

    def sync_write_after(self, t0: float, timeout: float = 2.0) -> float:
        """Seconds from ``t0`` to the Sync Write of the first cycle whose goal moved: the
        last goal written (servo 1) before that cycle published its telemetry."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                cycles = self.cycles[-400:]
            for (_, before), (t, goal) in itertools.pairwise(cycles):
                if t > t0 and np.max(np.abs(goal - before)) > 1e-12:
                    writes = [g.t for g in list(self.recorder.goals) if g.servo_id == 1]
                    return max(w for w in writes if w <= t) - t0
            time.sleep(0.001)
        raise TimeoutError("no goal moved")


class Woken:
    """Wraps the link's ``receive_from`` to stamp when the serving thread gets a datagram."""

    def __init__(self, link) -> None:
        self.link, self.times = link, []
        self._receive = link.receive_from
        link.receive_from = self.receive_from

    def receive_from(self, timeout_s):
        out = self._receive(timeout_s)
        if out:
            self.times.append(time.monotonic())
        return out


class Posts:
    """Wraps ``set_joint_target`` to stamp when the device hands a target over."""

    def __init__(self, live) -> None:
        self.live, self.times = live, []

    def set_joint_target(self, joints) -> None:
        self.times.append(time.monotonic())
        self.live.set_joint_target(joints)

    def __getattr__(self, name):
        return getattr(self.live, name)


def wait_rest(live, timeout=5.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not live.state().moving:
            return
        time.sleep(0.01)
    raise TimeoutError("the gimbal did not come to rest")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=30)
    args = ap.parse_args()
    gimbal = gimbalctl.open(ROOT / "config" / "sim.toml")
    stamps = Stamps(gimbal.simulator.recorder)
    gimbal.telemetry.subscribe(stamps)
    live = gimbal.live(thread=True)
    posts = Posts(live)
    settings = MavlinkConfig()
    link = MavlinkLink("udpin:127.0.0.1:0", system_id=1, component_id=154)
    port = link.conn.port.getsockname()[1]
    woken = Woken(link)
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
    results: dict[str, list[float]] = {"mavlink": [], "direct": []}
    handoff: list[float] = []
    wake: list[float] = []
    try:
        for i in range(2 * args.trials):
            yaw = math.radians(20 if i % 4 < 2 else -20)
            wait_rest(live)
            if i % 2 == 0:
                half = yaw / 2  # FRD yaw = -REP 103 yaw; quaternion about z (down)
                q = [math.cos(half), 0.0, 0.0, math.sin(-half)]
                buf = mav.MAVLink_gimbal_device_set_attitude_message(
                    1, 154, 32, q, math.nan, math.nan, math.nan
                ).pack(enc)
                t0 = time.monotonic()
                gcs.sendto(buf, ("127.0.0.1", port))
                results["mavlink"].append(stamps.sync_write_after(t0))
                handoff.append(posts.times[-1] - t0)
                wake.append(woken.times[-1] - t0)
            else:
                t0 = time.monotonic()
                live.set_joint_target([yaw, 0.0, 0.0])
                results["direct"].append(stamps.sync_write_after(t0))
    finally:
        stop.set()
        server.join(5)
        live.close()
        link.close()
        gimbal.close()
        gcs.close()
    print(f"latency setpoint -> the Sync Write that carries it, {args.trials} trials each (ms):")
    for name, values in [*results.items(), ("handoff", handoff), ("wake", wake)]:
        ms = sorted(v * 1000 for v in values)
        p95 = ms[min(len(ms) - 1, round(0.95 * (len(ms) - 1)))]
        print(
            f"  {name:8s} median {statistics.median(ms):6.2f}  p95 {p95:6.2f}  "
            f"min {ms[0]:6.2f}  max {ms[-1]:6.2f}"
        )
    ratio = statistics.median(results["mavlink"]) / statistics.median(results["direct"])
    print("  (inside 'mavlink': wake = sendto -> the serving thread has the datagram;")
    print("   handoff = sendto -> the device calls set_joint_target)")
    print(f"  ratio of medians mavlink/direct: {ratio:.2f}")


if __name__ == "__main__":
    main()
