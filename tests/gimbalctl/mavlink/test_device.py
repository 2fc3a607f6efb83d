"""The gimbal device's protocol on a fake live control and a virtual clock.

Every message goes through real MAVLink 2 bytes (pymavlink packs and parses them). Truth:
the MAVLink message definitions (ids, flags, fields), SciPy for attitudes, and the fake's
joints for where the gimbal went.
"""

import itertools
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav
from scipy.spatial.transform import Rotation

from gimbalctl.dynamixel.health import ServoHealth
from gimbalctl.errors import BusTimeoutError, ServoAlarmError
from gimbalctl.formats.mavlinkconfig import MavlinkConfig

NAN = math.nan
HORIZON = mav.GIMBAL_DEVICE_FLAGS_ROLL_LOCK | mav.GIMBAL_DEVICE_FLAGS_PITCH_LOCK
EARTH = mav.GIMBAL_DEVICE_FLAGS_YAW_LOCK | mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
VEHICLE = mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME


def wxyz(ypr_deg):
    x, y, z, w = Rotation.from_euler("ZYX", ypr_deg, degrees=True).as_quat()
    return [w, x, y, z]


def ypr_of(msg):
    w, x, y, z = msg.q
    return Rotation.from_quat([x, y, z, w]).as_euler("ZYX", degrees=True)


def set_attitude(q=(NAN,) * 4, flags=VEHICLE, rates=(NAN, NAN, NAN), target=(1, 154)):
    return mav.MAVLink_gimbal_device_set_attitude_message(
        target[0], target[1], flags, list(q), *rates
    )


def command(cmd, *params, target=(1, 154)):
    p = [*params, 0, 0, 0, 0, 0, 0, 0][:7]
    return mav.MAVLink_command_long_message(target[0], target[1], cmd, 0, *p)


def autopilot(ypr_deg):
    return mav.MAVLink_autopilot_state_for_gimbal_device_message(
        1, 154, 0, wxyz(ypr_deg), 0, 0, 0, 0, 0, 0, 0, 0, 0
    )


def test_heartbeat_at_1_hz_as_a_gimbal(make_rig):
    rig = make_rig()
    rig.device.tick()
    rig.run(3.05)
    beats = rig.wire.of_type("HEARTBEAT")
    assert len(beats) == 4  # t = 0, 1, 2, 3 s
    b = beats[0]
    assert (b.type, b.autopilot, b.system_status) == (26, 8, mav.MAV_STATE_ACTIVE)
    assert (b.get_srcSystem(), b.get_srcComponent()) == (1, 154)


def test_request_message_283_acks_then_sends_the_information(make_rig):
    rig = make_rig(MavlinkConfig(retract=(0.0, math.radians(90), 0.0)))
    rig.deliver(command(mav.MAV_CMD_REQUEST_MESSAGE, 283))
    ack, info = rig.wire.received
    assert ack.get_type() == "COMMAND_ACK" and info.get_type() == "GIMBAL_DEVICE_INFORMATION"
    assert (ack.command, ack.result) == (512, mav.MAV_RESULT_ACCEPTED)
    assert (ack.target_system, ack.target_component) == (1, 190)
    assert info.vendor_name == "gimbalctl" and info.model_name == "XM430-W350 gimbal"
    assert info.firmware_version == (1 << 8)  # 0.1.0: major 0 | minor 1 << 8
    caps = info.cap_flags
    for name in (
        "HAS_RETRACT",
        "HAS_NEUTRAL",
        "HAS_ROLL_AXIS",
        "HAS_ROLL_FOLLOW",
        "HAS_ROLL_LOCK",
        "HAS_PITCH_AXIS",
        "HAS_PITCH_FOLLOW",
        "HAS_PITCH_LOCK",
        "HAS_YAW_AXIS",
        "HAS_YAW_FOLLOW",
        "HAS_YAW_LOCK",
        "SUPPORTS_YAW_IN_EARTH_FRAME",
    ):
        assert caps & getattr(mav, "GIMBAL_DEVICE_CAP_FLAGS_" + name), name
    assert not caps & mav.GIMBAL_DEVICE_CAP_FLAGS_SUPPORTS_INFINITE_YAW  # yaw is ±170°
    assert not caps & mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_RC_INPUTS
    ranges = [
        info.roll_min,
        info.roll_max,
        info.pitch_min,
        info.pitch_max,
        info.yaw_min,
        info.yaw_max,
    ]
    assert np.degrees(ranges) == pytest.approx([-150, 150, -100, 100, -170, 170], abs=1e-4)
    rig.deliver(command(mav.MAV_CMD_REQUEST_MESSAGE, 283))
    assert rig.wire.received[-1].uid == info.uid != 0  # stable


def test_no_retract_pose_no_retract_cap(make_rig):
    rig = make_rig()
    rig.deliver(command(mav.MAV_CMD_REQUEST_MESSAGE, 283))
    assert not rig.wire.received[-1].cap_flags & mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_RETRACT


def test_unsupported_commands_get_a_nack_not_silence(make_rig):
    rig = make_rig()
    rig.deliver(command(mav.MAV_CMD_DO_MOUNT_CONTROL, 10, 0, 0))
    rig.deliver(command(mav.MAV_CMD_REQUEST_MESSAGE, 33))  # GLOBAL_POSITION_INT: not ours
    acks = rig.wire.of_type("COMMAND_ACK")
    assert [(a.command, a.result) for a in acks] == [
        (mav.MAV_CMD_DO_MOUNT_CONTROL, mav.MAV_RESULT_UNSUPPORTED),
        (mav.MAV_CMD_REQUEST_MESSAGE, mav.MAV_RESULT_DENIED),
    ]


def count_status(rig, seconds):
    before = len(rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS"))
    rig.run(seconds)
    return len(rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")) - before


def test_status_rate_and_set_message_interval(make_rig):
    rig = make_rig()
    rig.device.tick()
    assert count_status(rig, 10.0) == pytest.approx(200, abs=2)  # 20 Hz default
    rig.deliver(command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 285, 100_000))  # 10 Hz
    assert rig.wire.received[-1].result == mav.MAV_RESULT_ACCEPTED
    assert count_status(rig, 10.0) == pytest.approx(100, abs=2)
    rig.deliver(command(mav.MAV_CMD_GET_MESSAGE_INTERVAL, 285))
    assert rig.wire.received[-1].interval_us == 100_000
    rig.deliver(command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 285, -1))
    assert count_status(rig, 2.0) == 0
    rig.deliver(command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 285, 0))  # back to the default
    assert count_status(rig, 2.0) == pytest.approx(40, abs=2)
    rig.deliver(command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 285, 10))  # 100 kHz: no
    rig.deliver(command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 1000))  # ATTITUDE: not ours
    assert [a.result for a in rig.wire.of_type("COMMAND_ACK")[-2:]] == [
        mav.MAV_RESULT_DENIED,
        mav.MAV_RESULT_DENIED,
    ]


@pytest.mark.parametrize("ypr", [(0, -30, 0), (45, 0, 0), (0, 0, 10), (45, -30, 10)])
def test_attitude_setpoints_are_reached_and_reported(make_rig, ypr):
    rig = make_rig()
    rig.deliver(set_attitude(wxyz(ypr)))
    rig.run(2.0)
    status = rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1]
    assert ypr_of(status) == pytest.approx(ypr, abs=0.5)
    # the fake's joints are ZYX angles in REP 103: yaw and pitch change sign
    assert np.degrees(rig.live.joints) == pytest.approx([-ypr[0], -ypr[1], ypr[2]], abs=0.5)
    assert status.flags & VEHICLE and not status.flags & HORIZON


def test_rate_mode_turns_and_stops_on_the_dead_man(make_rig):
    rig = make_rig(MavlinkConfig(rate_timeout_s=0.3))

    def feed(t):
        if t < 1.0 and round(t * 100) % 2 == 0:  # 50 Hz for 1 s
            rig.deliver(set_attitude(rates=(NAN, NAN, 0.5)))

    rig.run(1.0, each=feed)
    after_rates = float(np.degrees(-rig.live.joints[0]))
    assert after_rates == pytest.approx(28.6, abs=1.0)
    stopped_at = None
    for _ in range(100):
        rig.run(0.01)
        if rig.live.mode != "rate":
            stopped_at = rig.clock.now()
            break
    assert stopped_at is not None and stopped_at - 0.98 <= 0.3 + 0.02
    _, omega, frame, timeout = next(c for c in rig.live.calls if c[0] == "set_rate")
    assert frame == "base" and timeout == 0.3
    assert omega == pytest.approx([0, 0, -0.5])  # right = -z in REP 103


def test_messages_from_other_systems_or_for_others_move_nothing(make_rig):
    rig = make_rig()
    other = mav.MAVLink(None, srcSystem=7, srcComponent=1)
    rig.deliver(set_attitude(wxyz((45, 0, 0))), mav_from=other)
    rig.deliver(set_attitude(wxyz((45, 0, 0)), target=(1, 100)))
    rig.deliver(set_attitude(wxyz((45, 0, 0)), target=(2, 154)))
    rig.deliver(command(mav.MAV_CMD_REQUEST_MESSAGE, 283), mav_from=other)
    assert rig.live.calls == [] and rig.wire.received == []
    assert rig.device.counters["foreign_system"] == 2
    assert rig.device.counters["not_for_us"] == 2


def test_accept_system_ids_lets_a_listed_system_command(make_rig):
    rig = make_rig(MavlinkConfig(accept_system_ids=(1, 7)))
    other = mav.MAVLink(None, srcSystem=7, srcComponent=1)
    rig.deliver(set_attitude(wxyz((45, 0, 0))), mav_from=other)
    assert [c[0] for c in rig.live.calls] == ["set_joint_target"]


def test_retract_and_neutral(make_rig):
    rig = make_rig(MavlinkConfig(retract=(0.0, math.radians(80), 0.0)))
    rig.deliver(set_attitude(wxyz((45, 0, 0)), flags=mav.GIMBAL_DEVICE_FLAGS_RETRACT | VEHICLE))
    rig.run(2.0)
    assert np.degrees(rig.live.joints) == pytest.approx([0, 80, 0], abs=0.1)
    status = rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1]
    assert status.flags & mav.GIMBAL_DEVICE_FLAGS_RETRACT
    rig.deliver(set_attitude(wxyz((45, 0, 0)), flags=mav.GIMBAL_DEVICE_FLAGS_NEUTRAL | VEHICLE))
    rig.run(2.0)
    assert np.degrees(rig.live.joints) == pytest.approx([0, 0, 0], abs=0.1)
    assert rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1].flags & (
        mav.GIMBAL_DEVICE_FLAGS_NEUTRAL
    )


def test_out_of_range_setpoint_reaches_what_it_can_and_flags_the_limit(make_rig):
    rig = make_rig()
    rig.deliver(set_attitude(wxyz((0, -120, 0))))  # 120° down; pitch joint stops at 100°
    rig.run(2.0)
    status = rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1]
    assert status.failure_flags & mav.GIMBAL_DEVICE_ERROR_FLAGS_AT_PITCH_LIMIT
    assert not status.failure_flags & mav.GIMBAL_DEVICE_ERROR_FLAGS_AT_YAW_LIMIT


def health(sid, *errors):
    return ServoHealth(sid, 1, tuple(errors), 40.0, 12.0)


def test_failure_flags_from_servo_health(make_rig):
    rig = make_rig()
    rig.deliver(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    rig.live.health = {1: health(1, "overload error"), 2: health(2, "input voltage error")}
    rig.device.tick()
    status = rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1]
    f = status.failure_flags
    assert f & mav.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR
    assert f & mav.GIMBAL_DEVICE_ERROR_FLAGS_POWER_ERROR
    assert f & mav.GIMBAL_DEVICE_ERROR_FLAGS_COMMS_ERROR  # servo 3 is silent
    assert not f & mav.GIMBAL_DEVICE_ERROR_FLAGS_NO_MANAGER
    assert rig.wire.of_type("HEARTBEAT")[-1].system_status == mav.MAV_STATE_CRITICAL


def test_healthy_servos_no_failure_but_no_manager_yet(make_rig):
    rig = make_rig()
    rig.device.tick()
    status = rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1]
    assert status.failure_flags == mav.GIMBAL_DEVICE_ERROR_FLAGS_NO_MANAGER
    assert math.isnan(status.delta_yaw)


@pytest.mark.parametrize(
    ("exc", "flag"),
    [
        (BusTimeoutError("no reply from servo 2"), mav.GIMBAL_DEVICE_ERROR_FLAGS_COMMS_ERROR),
        (ServoAlarmError("overheating", servo_id=2), mav.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR),
    ],
)
def test_a_live_fault_is_reported_not_a_crash(make_rig, exc, flag):
    rig = make_rig()
    rig.live.raise_next = exc
    rig.deliver(set_attitude(wxyz((45, 0, 0))))
    rig.device.tick()
    assert rig.device.fault is exc
    assert rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1].failure_flags & flag


def test_yaw_lock_holds_north_while_the_vehicle_turns(make_rig):
    rig = make_rig()
    rig.deliver(set_attitude(wxyz((0, -20, 0)), flags=HORIZON | EARTH))
    plan = [(0.0, 0.0), (2.0, 60.0), (4.0, 60.0), (6.0, -30.0), (8.0, -30.0)]
    yaw_now = {"v": 0.0}

    def vehicle_yaw(t):
        for (t0, y0), (t1, y1) in itertools.pairwise(plan):
            if t0 <= t <= t1:
                return y0 + (y1 - y0) * (t - t0) / (t1 - t0)
        return plan[-1][1]

    worst = 0.0

    def feed(t):
        nonlocal worst
        if round(t * 100) % 2 == 0:  # 50 Hz
            yaw_now["v"] = vehicle_yaw(t)
            rig.deliver(autopilot((yaw_now["v"], 0, 0)))
        # the camera's earth yaw from the joints: vehicle yaw + (-yaw joint)
        err = yaw_now["v"] - math.degrees(rig.live.joints[0])
        worst = max(worst, abs(err)) if t > 0.5 else worst

    rig.run(8.0, each=feed)
    status = rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1]
    assert status.flags & mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
    assert ypr_of(status)[0] == pytest.approx(0, abs=2)  # earth frame: north
    assert status.delta_yaw == pytest.approx(math.radians(-30), abs=1e-3)
    assert math.degrees(rig.live.joints[0]) == pytest.approx(-30, abs=2)  # compensates
    assert worst < 5  # the fake follows at 180°/s; the sweep turns at 30-45°/s


def test_stale_vehicle_attitude_falls_back_to_follow_and_says_so(make_rig):
    rig = make_rig(MavlinkConfig(attitude_timeout_s=0.5))
    rig.deliver(autopilot((60, 0, 0)))
    rig.deliver(set_attitude(wxyz((0, -20, 0)), flags=HORIZON | EARTH))
    rig.run(0.2)
    status = rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1]
    assert status.flags & mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
    assert math.degrees(rig.live.goal[0]) == pytest.approx(60, abs=1e-6)
    rig.run(1.0)
    status = rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1]
    assert not status.flags & (HORIZON | EARTH) and status.flags & VEHICLE
    assert rig.device.fallback and math.isnan(status.delta_yaw)
    assert math.degrees(rig.live.goal[0]) == pytest.approx(0, abs=1e-6)  # follow


def test_both_yaw_frames_at_once_is_refused(make_rig):
    rig = make_rig()
    rig.deliver(
        set_attitude(wxyz((45, 0, 0)), flags=VEHICLE | mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME)
    )
    assert rig.live.calls == [] and rig.device.counters["invalid"] == 1


def test_nan_quaternion_and_nan_rates_hold(make_rig):
    rig = make_rig()
    rig.deliver(set_attitude())
    assert rig.live.calls == []
