"""``gimbalctl mavlink`` as a separate process on the wall clock (the built-in simulator), and a
pymavlink ground station on UDP 127.0.0.1 in the test: discovery, a setpoint reached, the
status rate, and SIGTERM / Ctrl-C ending it with 143 / 130 after braking.

Every wait is a bounded wait on a condition (select with a deadline), never a fixed sleep.
"""

import math
import os
import signal
import socket
import subprocess
import sys
import time

import pytest
from pymavlink.dialects.v20 import common as mav
from scipy.spatial.transform import Rotation

pytestmark = pytest.mark.e2e
NAN = math.nan


def free_udp_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_with_ctrl_c(args, **kwargs):
    """``subprocess.Popen(args)`` with Ctrl-C (SIGINT) at its default in the child even when
    this process ignores it: a job put in the background by a non-interactive shell ignores
    SIGINT, its children inherit that, and Python then never raises KeyboardInterrupt (the
    Ctrl-C test timed out 4 of 4 times run that way). A handled signal is reset to its
    default across exec; an ignored one is not."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return subprocess.Popen(args, **kwargs)
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.fixture
def device_process(first_line, stop_process):
    port = free_udp_port()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = start_with_ctrl_c(
        [
            sys.executable,
            "-m",
            "gimbalctl",
            "--port",
            "sim",
            "mavlink",
            "--url",
            f"udpin:127.0.0.1:{port}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    try:
        line = first_line(proc.stdout, 60.0, proc)
        assert f"udpin:127.0.0.1:{port}" in line and "1/154" in line
        yield proc, port
    finally:
        if proc.poll() is None:
            stop_process(proc, signal.SIGKILL)


def wait_for(gcs, predicate, timeout, hello=None):
    """The first message within ``timeout`` s for which ``predicate`` holds (``hello()`` is
    called every 0.5 s meanwhile); fails the test when none comes."""
    deadline, last = time.monotonic() + timeout, -1.0
    while time.monotonic() < deadline:
        if hello is not None and time.monotonic() - last >= 0.5:
            hello()
            last = time.monotonic()
        for message in gcs.receive(0.05):
            if predicate(message):
                return message
    pytest.fail(f"no matching message within {timeout} s")


def heartbeat():
    return mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)


def test_the_process_is_a_gimbal_device(device_process, udp_gcs, stop_process):
    proc, port = device_process
    gcs = udp_gcs(port)
    hello_at = time.monotonic()
    beat = wait_for(
        gcs, lambda m: m.get_type() == "HEARTBEAT", 1.5, hello=lambda: gcs.send(heartbeat())
    )
    seen = time.monotonic() - hello_at
    assert beat.type == mav.MAV_TYPE_GIMBAL and beat.get_srcComponent() == 154
    gcs.send(mav.MAVLink_command_long_message(1, 154, 512, 0, 283, 0, 0, 0, 0, 0, 0))
    info = wait_for(gcs, lambda m: m.get_type() == "GIMBAL_DEVICE_INFORMATION", 2.0)
    assert info.vendor_name == "gimbalctl"
    x, y, z, w = Rotation.from_euler("ZYX", [45, -30, 0], degrees=True).as_quat()
    gcs.send(
        mav.MAVLink_gimbal_device_set_attitude_message(1, 154, 32, [w, x, y, z], NAN, NAN, NAN)
    )
    target = Rotation.from_quat([x, y, z, w])

    def reached(m):
        if m.get_type() != "GIMBAL_DEVICE_ATTITUDE_STATUS":
            return False
        qw, qx, qy, qz = m.q
        return math.degrees((Rotation.from_quat([qx, qy, qz, qw]) * target.inv()).magnitude()) < 0.5

    sent = time.monotonic()
    wait_for(gcs, reached, 10.0)
    reach_s = time.monotonic() - sent
    gcs.received.clear()
    start = time.monotonic()
    while time.monotonic() - start < 2.0:
        gcs.receive(0.05)
    rate = len(gcs.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")) / (time.monotonic() - start)
    print(
        f"\nprocess: heartbeat {seen:.3f} s after the first hello, setpoint reached in "
        f"{reach_s:.2f} s, status {rate:.1f} Hz (wall clock)"
    )
    assert rate == pytest.approx(20, rel=0.1)
    assert stop_process(proc, signal.SIGTERM) == 143
    assert b"terminated" in proc.stderr.read()


def test_ctrl_c_exits_130(device_process, udp_gcs, stop_process):
    proc, port = device_process
    gcs = udp_gcs(port)
    wait_for(gcs, lambda m: m.get_type() == "HEARTBEAT", 1.5, hello=lambda: gcs.send(heartbeat()))
    assert stop_process(proc, signal.SIGINT) == 130
    assert b"interrupted" in proc.stderr.read()


def test_a_dropped_system_is_logged_once_per_system(device_process, udp_gcs, line_reader):
    proc, port = device_process
    err = line_reader(proc.stderr, proc)
    setpoint = mav.MAVLink_gimbal_device_set_attitude_message(1, 154, 32, [1, 0, 0, 0], 0, 0, 0)
    stranger = udp_gcs(port, system=42)
    for _ in range(3):
        stranger.send(setpoint)
    first = err.next(10.0)
    assert "system 42" in first and "accept_system_ids" in first
    udp_gcs(port, system=43).send(setpoint)
    second = err.next(10.0)  # not system 42 again: the next line is the next system's
    assert "system 43" in second, second
