"""``gimbalctl ros2`` as a user runs it: a separate process, seen from a real rclpy node, then
stopped by SIGINT (exit 130) or SIGTERM (exit 143) after braking, leaving the graph. Also with
discovery restricted to the host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST on both sides), and a
bad flag refused before anything starts. In a private network namespace (conftest: ``netns``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.netns
INSIDE = os.environ.get("GIMBALCTL_TEST_NETNS") == "1"
WAIT_S = 60.0

if INSIDE:
    rclpy = pytest.importorskip("rclpy", reason="the ros-jazzy-rclpy wheels are not installed")
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState


def start(*flags, env=None):
    return subprocess.Popen(
        [sys.executable, "-m", "gimbalctl", "ros2", *flags],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, **(env or {})},
    )


class Peer:
    def __init__(self, name="cli_peer"):
        self.ctx = Context()
        rclpy.init(context=self.ctx, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.states = []
        self.node.create_subscription(JointState, "/joint_states",
                                      lambda m: self.states.append(m), 10)

    def until(self, cond, timeout=WAIT_S):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
            if cond():
                return True
        return False

    def has_gimbal(self):
        return ("gimbal", "/") in self.node.get_node_names_and_namespaces()

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.ctx.try_shutdown()


@pytest.mark.parametrize(
    ("backend", "sig", "code", "scope"),
    [
        ("rclpy", signal.SIGINT, 130, ""),
        ("dds", signal.SIGTERM, 143, ""),
        ("dds", signal.SIGINT, 130, "LOCALHOST"),
        ("rclpy", signal.SIGTERM, 143, "LOCALHOST"),
    ],
)
def test_serves_until_a_signal_then_brakes_and_leaves_the_graph(isolated, backend, sig, code,
                                                                scope):
    if not INSIDE:
        return
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": scope} if scope else {}
    os.environ.update(env)  # the peer too
    try:
        proc = start("--backend", backend, env=env)
        peer = Peer()
        try:
            assert peer.until(lambda: peer.has_gimbal() and len(peer.states) >= 3), (
                proc.poll(), proc.stderr.read() if proc.poll() is not None else "")
            proc.send_signal(sig)
            out, err = proc.communicate(timeout=WAIT_S)
            assert proc.returncode == code, (out, err)
            assert f"ros2: node /gimbal ({backend})" in out
            assert "Traceback" not in err
            assert ("interrupted" if code == 130 else "terminated") in err, err
            assert peer.until(lambda: not peer.has_gimbal(), 30.0)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            peer.close()
    finally:
        for key in env:
            os.environ.pop(key, None)


@pytest.mark.parametrize(
    ("flags", "says"),
    [
        (["--domain", "999"], "domain_id: 999 is outside the allowed range"),
        (["--node-name", "bad name"], "node_name: expected a ROS name"),
        (["--state-rate", "0"], "state_rate_hz: 0.0 is outside"),
    ],
)
def test_a_bad_flag_is_one_line_and_exit_2(isolated, flags, says):
    if not INSIDE:
        return
    proc = start(*flags)
    out, err = proc.communicate(timeout=WAIT_S)
    assert proc.returncode == 2, (out, err)
    assert says in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, err
