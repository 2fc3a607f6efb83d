"""Benchmark: latency from an rclpy publish of /gimbal/target to the Sync Write that carries it.

The gimbal is the built-in simulator on the wall clock (``time.monotonic``), live control in its
thread at the config's rate, ``Gimbal.serve_ros2`` (rclpy backend by default) in another thread
of this process. The publisher is a plain rclpy node in a separate process (a real DDS hop over
the loopback interface, Fast DDS on UDP), driven over a pipe: per trial this process asks for
one QuaternionStamped (a distinct yaw), the publisher stamps ``time.monotonic()`` just before
``publish`` and writes the stamp back. The cycle that takes a target publishes a ``retarget``
telemetry event (with the target's joint angles); the Sync Write that carries it is the first
Sync Write the simulator received at or after that cycle's start (its own receive stamp).

Baseline in the same run, interleaved trial by trial: the same kind of target handed to
``LiveControl.set_target`` directly from this process (no ROS 2), measured the same way, so the
difference of the medians is what ROS 2 adds (the DDS hop, the executor, the node's checks);
both include the live loop's own wait for its next cycle (up to one period).

Everything runs in a private network namespace (the script re-executes itself under
``unshare -n`` with only ``lo`` up; root); nothing is sent outside 127.0.0.0/8.

Run: ``python tests/bench/ros2_latency.py [--trials 1000] [--backend rclpy|dds]``. State the
machine load when quoting the figures.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
SYNC_WRITE = 0x83
INSIDE = "GIMBALCTL_BENCH_NETNS"


def reexec_in_namespace() -> None:
    """Run this script again in a private network namespace, and exit with its code."""
    script = 'ip link set lo up && ip link set lo multicast on && exec "$@"'
    env = {**os.environ, INSIDE: "1", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
    for key in ("CYCLONEDDS_URI", "ROS_STATIC_PEERS", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
        env.pop(key, None)
    cmd = ["unshare", "-n", "sh", "-c", script, "sh", sys.executable, *sys.argv]
    sys.exit(subprocess.call(cmd, env=env))


def publisher() -> None:
    """The child: one rclpy node; per stdin line ``yaw``: stamp, publish, print the stamp."""
    import rclpy
    from geometry_msgs.msg import QuaternionStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node("latency_publisher")
    pub = node.create_publisher(
        QuaternionStamped, "/gimbal/target", QoSProfile(depth=10,
                                                        reliability=ReliabilityPolicy.RELIABLE)
    )
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    print("ready" if pub.get_subscription_count() else "no subscriber", flush=True)
    msg = QuaternionStamped()
    msg.header.frame_id = "gimbal_base"
    for line in sys.stdin:
        yaw = float(line)
        msg.quaternion.z, msg.quaternion.w = math.sin(yaw / 2), math.cos(yaw / 2)
        t = time.monotonic()
        pub.publish(msg)
        print(repr(t), flush=True)
    node.destroy_node()
    rclpy.shutdown()


class Events:
    """Telemetry observer: the ``retarget`` events (cycle time, target yaw in deg)."""

    def __init__(self) -> None:
        self.retargets: list[tuple[float, float]] = []
        self.lock = threading.Lock()

    def on_cycle(self, sample) -> None:
        pass

    def on_health(self, t, health) -> None:
        pass

    def on_event(self, event) -> None:
        if event.kind == "retarget":
            with self.lock:
                self.retargets.append((event.t, event.data["joints_deg"][0]))

    def taken(self, yaw_deg: float, timeout: float = 2.0) -> float:
        """Cycle time at which the target of ``yaw_deg`` was taken."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                for t, yaw in reversed(self.retargets[-20:]):
                    if abs(yaw - yaw_deg) < 1e-6:
                        return t
            time.sleep(0.001)
        raise TimeoutError(f"no cycle took the target yaw {yaw_deg} deg")


def sync_write_after(sim, t0: float, timeout: float = 1.0) -> float:
    """The simulator's receive time of the first Sync Write at or after ``t0``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:  # the recorder's deque grows in the control thread meanwhile
            recent = list(sim.recorder.instructions)[-24:]
        except RuntimeError:
            continue
        records = [r.t for r in recent if r.instruction == SYNC_WRITE and r.t >= t0]
        if records:
            return min(records)
        time.sleep(0.001)
    raise TimeoutError("no Sync Write after the cycle")


def summary(name: str, ms: list[float]) -> tuple[float, float]:
    ms = sorted(ms)
    med, p95 = statistics.median(ms), ms[int(0.95 * (len(ms) - 1))]
    print(f"{name:<28} n={len(ms):4d}  median {med:6.3f} ms  p95 {p95:6.3f} ms  "
          f"max {ms[-1]:7.3f} ms")
    return med, p95


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--backend", choices=("rclpy", "dds"), default="rclpy")
    parser.add_argument("--publisher", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publisher:
        publisher()
        return 0
    if os.environ.get(INSIDE) != "1":
        reexec_in_namespace()
    assert [n for _, n in socket.if_nameindex()] == ["lo"], "not in a private namespace"

    import gimbalctl
    from gimbalctl.ros2.node import GimbalNode

    gimbal = gimbalctl.open(ROOT / "config" / "sim.toml")
    events = Events()
    gimbal.telemetry.subscribe(events)
    started, stop = threading.Event(), threading.Event()
    holder: dict[str, object] = {}

    arrivals: list[float] = []

    on_target = GimbalNode.on_target

    def stamped(self, msg):  # when the backend hands the message to the node's logic
        arrivals.append(time.monotonic())
        return on_target(self, msg)

    GimbalNode.on_target = stamped  # this run only

    def ready(node, backend):
        holder["live"] = node.live
        started.set()

    server = threading.Thread(
        target=lambda: gimbal.serve_ros2(backend=args.backend, ready=ready,
                                         should_stop=stop.is_set),
        daemon=True,
    )
    server.start()
    assert started.wait(30), "the node did not start"
    live = holder["live"]
    child = subprocess.Popen([sys.executable, __file__, "--publisher"], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True, bufsize=1)
    assert child.stdout.readline().strip() == "ready", "the publisher found no subscriber"
    rng = random.Random(21)
    ros_ms: list[float] = []
    hop_ms: list[float] = []
    lost: list[tuple[int, str]] = []
    after_ms: list[float] = []
    direct_ms: list[float] = []
    load = os.getloadavg()
    try:
        for k in range(100):  # warm-up: until the node's reader has matched the publisher
            yaw = k * 1e-6
            child.stdin.write(f"{yaw!r}\n")
            child.stdout.readline()
            try:
                events.taken(math.degrees(yaw), timeout=0.3)
                break
            except TimeoutError:
                continue
        for k in range(args.trials):
            for kind in ("ros", "direct"):
                yaw = math.radians(rng.uniform(-20, 20)) + k * 1e-7  # distinct targets
                if kind == "ros":
                    child.stdin.write(f"{yaw!r}\n")
                    t_call = float(child.stdout.readline())
                else:
                    t_call = time.monotonic()
                    live.set_target((yaw, 0.0, 0.0))
                try:
                    t_cycle = events.taken(math.degrees(yaw))
                except TimeoutError:
                    lost.append((k, kind))
                    continue
                t_write = sync_write_after(gimbal.simulator, t_cycle)
                (ros_ms if kind == "ros" else direct_ms).append(1e3 * (t_write - t_call))
                if kind == "ros":
                    hop_ms.append(1e3 * (arrivals[-1] - t_call))
                    after_ms.append(1e3 * (t_write - arrivals[-1]))
                time.sleep(rng.uniform(0.015, 0.03))  # past the next cycle, at a random phase
    finally:
        child.stdin.close()
        child.wait(10)
        stop.set()
        server.join(30)
        gimbal.close()
    rate = gimbal.settings.loop.rate_hz
    print(f"backend {args.backend}, control cycle {rate:g} Hz (period {1e3 / rate:.1f} ms), "
          f"load average before {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, "
          f"{os.cpu_count()} cores")
    if lost:
        print(f"targets never taken (2 s): {len(lost)}, first {lost[:5]}")
    ros = summary("rclpy publish -> Sync Write", ros_ms)
    summary("  of which publish -> handler", hop_ms)
    summary("  and handler -> Sync Write", after_ms)
    direct = summary("set_target -> Sync Write", direct_ms)
    print(f"ROS 2 adds {ros[0] - direct[0]:+.3f} ms to the median, {ros[1] - direct[1]:+.3f} ms "
          f"to the p95 (target: at most +2 ms to the median)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
