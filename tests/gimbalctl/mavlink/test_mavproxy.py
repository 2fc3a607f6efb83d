"""MAVProxy (``mavproxy`` on PyPI) as a separate process, its own ``gimbal`` module driving the
built-in manager over UDP 127.0.0.1 as system 255: ``gimbal rate`` (GIMBAL_MANAGER_SET_ATTITUDE
rates, repeated at the module's 1 Hz default), ``gimbal angle`` (MAV_CMD_DO_MOUNT_CONTROL) and
``gimbal mode neutral`` (MAV_CMD_DO_MOUNT_CONFIGURE).

MAVProxy's gimbal module imports its map module, which imports wxPython for window layout; wx
is a desktop toolkit that is not on the package index as a wheel for this platform, so the
MAVProxy process gets an empty stand-in ``wx`` (every attribute a bare class) on its path. The
gimbal commands themselves are MAVProxy's code, unchanged; the map is never drawn (no wx).

Truth: the simulator's servo ticks (docs/conventions.md) and the wall clock. Commands go in
with ``--cmd`` at start; every wait is a bounded wait on a condition.
"""

import os
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("MAVProxy")

pytestmark = pytest.mark.e2e
WX_STAND_IN = "def __getattr__(name):\n    return type(name, (), {})\n"


@pytest.fixture
def server(clients_kit):
    s = clients_kit.LiveServer()
    yield s
    s.close()


@pytest.fixture
def mavproxy(tmp_path, stop_process):
    made = []
    stub = tmp_path / "stub" / "wx"
    stub.mkdir(parents=True)
    (stub / "__init__.py").write_text(WX_STAND_IN)

    def start(port, commands):
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "MAVProxy.mavproxy",
                f"--master=udpout:127.0.0.1:{port}",
                "--source-system=255",
                "--non-interactive",
                "--nowait",
                "--default-modules=",
                f"--state-basedir={tmp_path}",
                "--cmd=module load gimbal; " + commands,
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            cwd=tmp_path,
            env=dict(os.environ, PYTHONPATH=str(stub.parent)),
        )
        made.append(proc)
        return proc

    yield start
    for proc in made:
        if proc.poll() is None:
            stop_process(proc, signal.SIGKILL)


def test_gimbal_rate_at_1_hz_turns_at_the_rate_and_stops_when_mavproxy_does(
    server, mavproxy, clients_kit, stop_process
):
    wait = clients_kit.wait_until
    proc = mavproxy(server.port, "gimbal rate 0 0 20")
    wait(lambda: server.frd_deg()[2] > 1, 60, "MAVProxy's rates arrive")
    t0, y0 = time.monotonic(), server.frd_deg()[2]
    wait(lambda: time.monotonic() - t0 > 3.0, 5, "3 s")  # a bounded wait, no motion assumed
    t1, y1 = time.monotonic(), server.frd_deg()[2]
    rate, last_change = server.yaw_turn(t0, t1)
    print(
        f"\nMAVProxy gimbal rate 0 0 20 at 1 Hz: {rate:.2f} deg/s per control period, "
        f"{(y1 - y0) / (t1 - t0):.2f} deg/s by the ticks on the wall clock, over {t1 - t0:.2f} s"
    )
    why = f"{rate:.2f} deg/s, device counters {dict(server.device.counters)}"
    assert rate == pytest.approx(20, rel=0.05), why  # 3 s at 20°/s is 60°, not 12°
    assert t1 - last_change < 0.2, why  # still turning after 3 s (not stopped by a dead-man)
    stop_process(proc, signal.SIGTERM)
    gone = time.monotonic()
    wait(server.at_rest, 5, "at rest after MAVProxy stopped")
    assert time.monotonic() - gone < server.settings.stream_rate_timeout_s + 1.5
    assert server.device.counters["handler_error"] == 0


def test_gimbal_angle_and_mode(server, mavproxy, clients_kit):
    wait = clients_kit.wait_until
    mavproxy(server.port, "gimbal angle 0 -25 40")
    wait(lambda: server.arrived((0, -25, 40), tol_deg=0.05), 60, "angle reached")
    assert server.frd_deg() == pytest.approx((0, -25, 40), abs=0.1)
    mavproxy(server.port, "gimbal mode neutral")
    wait(lambda: server.arrived((0, 0, 0), tol_deg=0.05), 60, "neutral reached")
    assert server.frd_deg() == pytest.approx((0, 0, 0), abs=0.1)
