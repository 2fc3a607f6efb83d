"""MAVSDK (``mavsdk`` on PyPI: MAVSDK-Python on the in-process C++ library) drives the gimbal
through its Gimbal plugin, on UDP 127.0.0.1, as a ground station (system 245) talking to the
built-in manager: discovery, take_control, set_angles ONCE and STREAM, set_angular_rates ONCE
and STREAM, the attitude subscription, release_control.

The gimbal is the built-in simulator on the wall clock, live control in its thread, the
device served in another thread. Truth is the simulator's servo ticks, turned into FRD angles
by docs/conventions.md's formula (tick = 2048 + angle·4096/2π for config/sim.toml; the ZYX
joints in REP 103 are yaw = -j1, pitch = -j2, roll = j3 in FRD), and the wall clock for
rates. Every wait is a bounded wait on a condition; nothing sleeps for a fixed time to let
motion happen.
"""

import itertools
import math
import time

import pytest

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.gimbal.gimbal import (  # noqa: E402
    ControlMode,
    Gimbal,
    GimbalMode,
    GimbalResult,
    SendMode,
)

pytestmark = pytest.mark.e2e
STREAM_DEAD_MAN_S = 2.0  # MavlinkConfig's stream_rate_timeout_s default


class Rig:
    """A LiveServer (conftest) and MAVSDK talking to it as a ground station."""

    def __init__(self, kit):
        self.server = kit.LiveServer()
        self.wait = kit.wait_until
        self.frd_deg, self.at_rest, self.device = (
            self.server.frd_deg,
            self.server.at_rest,
            self.server.device,
        )
        assert self.server.settings.stream_rate_timeout_s == STREAM_DEAD_MAN_S
        config = mavsdk.Configuration.create_with_component_type(
            mavsdk.ComponentType.GROUND_STATION
        )
        self.sdk = mavsdk.Mavsdk(config)
        self.sdk.add_any_connection(f"udpout://127.0.0.1:{self.server.port}")
        self.system = self.wait(lambda: (self.sdk.get_systems() or [None])[0], 20, "system")
        self.plugin = Gimbal(self.system)
        self.wait(lambda: self.plugin.gimbal_list().gimbals, 20, "gimbal discovered")
        self.attitudes = []
        self.plugin.subscribe_attitude(lambda a, _ud=None: self.attitudes.append(a))

    def close(self):
        try:
            self.plugin.destroy()
            self.sdk.destroy()
        finally:
            self.server.close()


@pytest.fixture(scope="module")
def rig(clients_kit):
    r = Rig(clients_kit)
    yield r
    r.close()


def test_discovered_as_one_gimbal_with_its_device_id(rig):
    (item,) = rig.plugin.gimbal_list().gimbals
    assert (item.gimbal_id, item.gimbal_device_id, item.gimbal_manager_component_id) == (1, 1, 154)
    assert item.model_name == "XM430-W350 gimbal"


def test_take_control_then_angles_once(rig):
    assert rig.plugin.take_control(1, ControlMode.PRIMARY) == GimbalResult.SUCCESS
    status = rig.wait(
        lambda: (s := rig.plugin.get_control_status(1)).control_mode == ControlMode.PRIMARY and s,
        5,
        "primary control reported",
    )
    assert (status.sysid_primary_control, status.compid_primary_control) == (245, 190)
    rig.plugin.set_angles(1, 0, -30, 45, GimbalMode.YAW_FOLLOW, SendMode.ONCE)
    rig.wait(lambda: rig.server.arrived((0, -30, 45), tol_deg=0.05), 15, "reached")
    roll, pitch, yaw = rig.frd_deg()
    assert (roll, pitch, yaw) == pytest.approx((0, -30, 45), abs=0.1)
    att = rig.wait(
        lambda: (
            rig.attitudes
            and abs(rig.attitudes[-1].euler_angle_forward.yaw_deg - 45) < 0.2
            and rig.attitudes[-1]
        ),
        3,
        "attitude reported",
    )
    e = att.euler_angle_forward
    assert (e.roll_deg, e.pitch_deg, e.yaw_deg) == pytest.approx((roll, pitch, yaw), abs=0.1)


def test_angles_stream(rig):
    rig.plugin.take_control(1, ControlMode.PRIMARY)
    for _ in range(5):  # a stream is the caller's loop
        rig.plugin.set_angles(1, 5, -20, -30, GimbalMode.YAW_FOLLOW, SendMode.STREAM)
        time.sleep(0.05)
    rig.wait(lambda: rig.server.arrived((5, -20, -30), tol_deg=0.05), 15, "reached")
    assert rig.frd_deg() == pytest.approx((5, -20, -30), abs=0.1)


def test_rates_once_turn_on_at_the_commanded_rate(rig):
    rig.plugin.set_angles(1, 0, 0, -100, GimbalMode.YAW_FOLLOW, SendMode.ONCE)
    rig.wait(lambda: rig.server.arrived((0, 0, -100), tol_deg=0.05), 20, "start pose")
    rig.plugin.set_angular_rates(1, 0, 0, 20, GimbalMode.YAW_FOLLOW, SendMode.ONCE)
    sent = time.monotonic()
    rig.wait(lambda: rig.frd_deg()[2] > -95, 5, "turning")
    t0, y0 = time.monotonic(), rig.frd_deg()[2]
    rig.wait(lambda: time.monotonic() - sent > 3.0, 5, "3 s")  # a bounded wait, no motion
    t1, y1 = time.monotonic(), rig.frd_deg()[2]
    rate, last_change = rig.server.yaw_turn(t0, t1)
    reported = math.degrees(rig.attitudes[-1].angular_velocity.yaw_rad_s)
    print(
        f"\nrates ONCE: {rate:.2f} deg/s per control period, {(y1 - y0) / (t1 - t0):.2f} by "
        f"the ticks on the wall clock, over {t1 - t0:.2f} s; {reported:.2f} reported"
    )
    assert rate == pytest.approx(20, rel=0.05)
    assert reported == pytest.approx(20, rel=0.05)  # rates in and out: one definition
    assert t1 - last_change < 0.2  # still turning after 3 s (the dead-man no longer ends it)
    assert not rig.at_rest(0.2)
    rig.plugin.set_angular_rates(1, 0, 0, 0, GimbalMode.YAW_FOLLOW, SendMode.ONCE)
    rig.wait(rig.at_rest, 5, "stopped on rates 0")


def test_rates_stream_stop_after_the_dead_man(rig):
    last = None
    start = time.monotonic()
    while time.monotonic() - start < 1.0:  # the caller streams at 10 Hz for 1 s
        rig.plugin.set_angular_rates(1, 0, 10, 0, GimbalMode.YAW_FOLLOW, SendMode.STREAM)
        last = time.monotonic()
        time.sleep(0.1)
    rig.wait(lambda: time.monotonic() - last > STREAM_DEAD_MAN_S, 5, "past the dead-man")
    rig.wait(rig.at_rest, 5, "at rest")
    # the pitch servo's Goal Positions as the simulator received them (time.monotonic)
    goals = list(rig.server.gimbal.simulator.recorder.goals)
    pitch = [(g.t, g.position) for g in goals if g.servo_id == 2 and g.t > start]
    last_goals = [(round(g.t - start, 3), g.servo_id, g.position) for g in goals[-6:]]
    why = f"{rig.server.describe()}; last goals {last_goals}; {len(goals)} recorded"
    assert pitch and pitch[0][0] - start < 0.5, why  # the record reaches the stream's start
    changes = [t for (_, a), (t, b) in itertools.pairwise(pitch) if a != b]
    moving_until = max(changes) - last
    print(
        f"\nrates STREAM: last goal change {moving_until:.2f} s after the last message "
        f"(dead-man {STREAM_DEAD_MAN_S} s)"
    )
    assert STREAM_DEAD_MAN_S - 0.15 <= moving_until <= STREAM_DEAD_MAN_S + 0.5


def test_release_control(rig):
    assert rig.plugin.take_control(1, ControlMode.PRIMARY) == GimbalResult.SUCCESS
    assert rig.plugin.release_control(1) == GimbalResult.SUCCESS
    status = rig.wait(
        lambda: (s := rig.plugin.get_control_status(1)).control_mode == ControlMode.NONE and s,
        5,
        "control released",
    )
    assert status.sysid_primary_control == 0 and status.sysid_secondary_control == 0
    assert rig.device.counters["handler_error"] == 0
