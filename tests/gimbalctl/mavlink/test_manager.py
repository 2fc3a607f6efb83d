"""The built-in gimbal manager (``[mavlink] manager = true``), on the fake live control.

Truth: common.xml (MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW takes degrees, pitch up and yaw right
positive; COMMAND_INT carries param5/param7 as x/z; CONFIGURE's 0/-1/-2/-3 values; the
gimbal_device_id rule for a manager and device in one component) and SciPy for attitudes.
"""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav
from scipy.spatial.transform import Rotation

from gimbalctl.formats.mavlinkconfig import MavlinkConfig

NAN = math.nan
MANAGER = MavlinkConfig(manager=True, accept_system_ids=(1, 245, 255))
HORIZON = mav.GIMBAL_MANAGER_FLAGS_ROLL_LOCK | mav.GIMBAL_MANAGER_FLAGS_PITCH_LOCK
PITCHYAW = mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
CONFIGURE = mav.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE


def ypr_of(msg):
    w, x, y, z = msg.q
    return Rotation.from_quat([x, y, z, w]).as_euler("ZYX", degrees=True)


def long(cmd, *p):
    p = [*p, 0, 0, 0, 0, 0, 0, 0][:7]
    return mav.MAVLink_command_long_message(1, 154, cmd, 0, *p)


def pitchyaw_command(pitch, yaw, flags=32, device_id=0, rates=(NAN, NAN)):
    return long(PITCHYAW, pitch, yaw, *rates, flags, 0, device_id)


def pitchyaw_int(pitch, yaw, pitch_rate, yaw_rate, flags, device_id):
    """As MAVSDK's set_angular_rates(ONCE) sends it: flags in x, the device id in z."""
    return mav.MAVLink_command_int_message(
        1, 154, 0, PITCHYAW, 0, 0, pitch, yaw, pitch_rate, yaw_rate, flags, 0, device_id
    )


def sender(system, component=190):
    return mav.MAVLink(None, srcSystem=system, srcComponent=component)


def acks(rig):
    return [(a.command, a.result) for a in rig.wire.of_type("COMMAND_ACK")]


def test_without_the_manager_its_command_is_unsupported(make_rig):
    rig = make_rig()
    rig.deliver(pitchyaw_command(-30, 45))
    assert rig.wire.received[-1].result == mav.MAV_RESULT_UNSUPPORTED
    assert rig.live.calls == []


def test_pitchyaw_command_points_the_camera(make_rig):
    rig = make_rig(MavlinkConfig(manager=True))
    rig.deliver(pitchyaw_command(-30, 45))
    ack = rig.wire.received[-1]
    assert (ack.command, ack.result) == (1000, mav.MAV_RESULT_ACCEPTED)
    rig.run(2.0)
    status = rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1]
    assert ypr_of(status) == pytest.approx([45, -30, 0], abs=0.5)
    manager = rig.wire.of_type("GIMBAL_MANAGER_STATUS")[-1]
    # no CONFIGURE: no one is in control (a commander is not made primary by commanding)
    assert (manager.gimbal_device_id, manager.primary_control_sysid) == (1, 0)


def test_the_same_command_as_command_int_is_obeyed_not_a_crash(make_rig):
    rig = make_rig(MavlinkConfig(manager=True))
    rig.deliver(pitchyaw_int(-30, 45, NAN, NAN, 32, 1))
    assert rig.wire.received[-1].result == mav.MAV_RESULT_ACCEPTED
    rig.run(2.0)
    assert ypr_of(rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1]) == pytest.approx(
        [45, -30, 0], abs=0.5
    )


def test_a_one_shot_rate_turns_on_until_told_otherwise(make_rig):
    rig = make_rig(MavlinkConfig(manager=True))
    rig.deliver(pitchyaw_int(NAN, NAN, 0, 20, HORIZON, 1))  # yaw right 20°/s, once
    assert rig.wire.received[-1].result == mav.MAV_RESULT_ACCEPTED
    beat = mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    rig.run(4.0, each=lambda t: rig.deliver(beat) if round(t * 100) % 100 == 0 else None)
    turned = -math.degrees(rig.live.joints[0])  # REP 103 yaw: right is negative
    assert turned == pytest.approx(80, abs=2)  # 4 s at 20°/s, not 0.2 s of it
    assert rig.live.mode == "rate"
    rig.deliver(pitchyaw_int(NAN, NAN, 0, 0, HORIZON, 1))  # rates 0: stop
    assert rig.live.mode == "stopping"


def test_a_one_shot_rate_stops_when_its_sender_goes_silent(make_rig):
    rig = make_rig(MavlinkConfig(manager=True))
    rig.deliver(pitchyaw_int(NAN, NAN, 0, 10, HORIZON, 1))
    rig.run(2.9)
    assert rig.live.mode == "rate"
    rig.run(0.3)  # 3 s without a word from it
    assert rig.live.mode != "rate"


def test_a_one_shot_rate_ends_at_its_timeout(make_rig):
    rig = make_rig(MavlinkConfig(manager=True, command_rate_timeout_s=1.0))
    rig.deliver(pitchyaw_int(NAN, NAN, 0, 10, HORIZON, 1))
    rig.run(0.95)
    assert rig.live.mode == "rate"
    rig.run(0.1)
    assert rig.live.mode != "rate"


def test_streamed_manager_rates_keep_their_dead_man(make_rig):
    rig = make_rig(MavlinkConfig(manager=True, stream_rate_timeout_s=0.5))

    sent = []

    def feed(t):
        if round(t * 100) % 10 == 0:  # 10 Hz for 1 s
            sent.append(t)
            rig.deliver(
                mav.MAVLink_gimbal_manager_set_attitude_message(
                    1, 154, HORIZON, 1, [NAN] * 4, 0, 0, math.radians(20)
                )
            )

    rig.run(1.0, each=feed)
    assert rig.live.mode == "rate"
    rig.run(sent[-1] + 0.45 - rig.clock.now())
    assert rig.live.mode == "rate"  # 0.45 s after the last one
    rig.run(0.1)
    assert rig.live.mode != "rate"


def test_a_pitch_rate_reads_back_as_itself_at_any_yaw(make_rig):
    """One definition of rates in and out: a pitch rate at yaw 33° reports (0, pitch, 0)."""
    rig = make_rig(MavlinkConfig(manager=True))
    rig.deliver(pitchyaw_command(0, 33))
    rig.run(2.0)
    pitch_rate = -0.40
    rig.deliver(
        mav.MAVLink_gimbal_manager_set_pitchyaw_message(1, 154, 0, 1, NAN, NAN, pitch_rate, 0)
    )
    rig.run(0.5)
    status = rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1]
    assert ypr_of(status)[0] == pytest.approx(33, abs=0.5)  # yaw held while tilting
    rates = (status.angular_velocity_x, status.angular_velocity_y, status.angular_velocity_z)
    assert rates == pytest.approx((0, pitch_rate, 0), abs=0.01)


def configure(p1, p2, p3=-1, p4=-1, device_id=0):
    return long(CONFIGURE, p1, p2, p3, p4, 0, 0, device_id)


def test_take_and_release_control_as_mavsdk_does(make_rig):
    rig = make_rig(MANAGER)
    mavsdk = sender(245, 190)
    rig.deliver(configure(245, 190, 245, 190, device_id=1), mav_from=mavsdk)  # take_control
    assert acks(rig)[-1] == (CONFIGURE, mav.MAV_RESULT_ACCEPTED)
    status = rig.wire.of_type("GIMBAL_MANAGER_STATUS")[-1]  # sent at once on the change
    assert (status.primary_control_sysid, status.primary_control_compid) == (245, 190)
    assert (status.secondary_control_sysid, status.secondary_control_compid) == (245, 190)
    rig.deliver(configure(-3, -3, -3, -3, device_id=1), mav_from=mavsdk)  # release_control
    assert acks(rig)[-1] == (CONFIGURE, mav.MAV_RESULT_ACCEPTED)
    status = rig.wire.of_type("GIMBAL_MANAGER_STATUS")[-1]
    assert [
        status.primary_control_sysid,
        status.primary_control_compid,
        status.secondary_control_sysid,
        status.secondary_control_compid,
    ] == [0, 0, 0, 0]


def test_configure_values_minus_one_two_three(make_rig):
    rig = make_rig(MANAGER)
    qgc = sender(255, 190)
    rig.deliver(configure(-2, -2), mav_from=qgc)  # itself
    assert rig.device.manager.primary == (255, 190)
    rig.deliver(configure(-1, -1, 1, 191))  # leave primary, set a secondary
    assert (rig.device.manager.primary, rig.device.manager.secondary) == ((255, 190), (1, 191))
    rig.deliver(configure(-3, -3))  # system 1/190 does not hold primary: unchanged
    assert rig.device.manager.primary == (255, 190)
    rig.deliver(configure(-3, -3), mav_from=qgc)
    assert rig.device.manager.primary == (0, 0)
    for bad in (NAN, 0.5, -4, 256, math.inf):
        rig.deliver(configure(bad, 0))
        assert acks(rig)[-1] == (CONFIGURE, mav.MAV_RESULT_DENIED)
    rig.deliver(configure(0, 0, device_id=155))  # another gimbal
    assert acks(rig)[-1] == (CONFIGURE, mav.MAV_RESULT_DENIED)


def test_a_secondary_is_ignored_while_a_primary_holds_control(make_rig):
    rig = make_rig(MANAGER)
    qgc, companion = sender(255, 190), sender(1, 191)
    rig.deliver(configure(255, 190, 1, 191), mav_from=qgc)
    rig.deliver(pitchyaw_command(-20, 30), mav_from=companion)
    ack = rig.wire.of_type("COMMAND_ACK")[-1]
    assert (ack.result, ack.result_param2) == (mav.MAV_RESULT_TEMPORARILY_REJECTED, 255)
    rig.deliver(
        mav.MAVLink_gimbal_manager_set_pitchyaw_message(1, 154, 0, 0, 0.3, 0.3, NAN, NAN),
        mav_from=companion,
    )
    assert rig.live.calls == [] and rig.device.counters["not_in_control"] == 1
    rig.deliver(pitchyaw_command(-20, 30), mav_from=qgc)
    assert acks(rig)[-1] == (PITCHYAW, mav.MAV_RESULT_ACCEPTED)
    assert [c[0] for c in rig.live.calls] == ["set_joint_target"]
    rig.deliver(configure(0, 0, -1, -1), mav_from=qgc)  # primary gone: the secondary leads
    rig.deliver(pitchyaw_command(-10, 10), mav_from=companion)
    assert acks(rig)[-1] == (PITCHYAW, mav.MAV_RESULT_ACCEPTED)
    rig.deliver(pitchyaw_command(-10, 10), mav_from=qgc)
    assert acks(rig)[-1] == (PITCHYAW, mav.MAV_RESULT_TEMPORARILY_REJECTED)


def test_manager_status_at_5_hz_and_on_every_change(make_rig):
    rig = make_rig(MANAGER)
    rig.device.tick()
    rig.run(10.0)
    statuses = rig.wire.of_type("GIMBAL_MANAGER_STATUS")
    assert len(statuses) == pytest.approx(50, abs=2)
    before = len(statuses)
    rig.deliver(configure(-2, -2))
    rig.device.tick()
    assert len(rig.wire.of_type("GIMBAL_MANAGER_STATUS")) == before + 1
    assert rig.wire.of_type("GIMBAL_MANAGER_STATUS")[-1].primary_control_sysid == 1


def test_gimbal_device_id_is_1_when_manager_and_device_are_one_component(make_rig):
    rig = make_rig(MavlinkConfig(manager=True))
    rig.deliver(long(mav.MAV_CMD_REQUEST_MESSAGE, 280))
    rig.deliver(long(mav.MAV_CMD_REQUEST_MESSAGE, 283))
    rig.deliver(long(mav.MAV_CMD_REQUEST_MESSAGE, 285))
    rig.deliver(long(mav.MAV_CMD_REQUEST_MESSAGE, 281))
    for kind in (
        "GIMBAL_MANAGER_INFORMATION",
        "GIMBAL_DEVICE_INFORMATION",
        "GIMBAL_DEVICE_ATTITUDE_STATUS",
        "GIMBAL_MANAGER_STATUS",
    ):
        assert rig.wire.of_type(kind)[-1].gimbal_device_id == 1, kind
    alone = make_rig()
    alone.deliver(long(mav.MAV_CMD_REQUEST_MESSAGE, 283))
    alone.deliver(long(mav.MAV_CMD_REQUEST_MESSAGE, 285))
    assert alone.wire.of_type("GIMBAL_DEVICE_INFORMATION")[-1].gimbal_device_id == 0
    assert alone.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1].gimbal_device_id == 0


def test_set_pitchyaw_with_yaw_nan_keeps_the_yaw(make_rig):
    rig = make_rig(MavlinkConfig(manager=True))
    rig.deliver(pitchyaw_command(0, 60))
    rig.run(2.0)
    msg = mav.MAVLink_gimbal_manager_set_pitchyaw_message(
        1, 154, 32, 0, math.radians(-20), NAN, NAN, NAN
    )
    rig.deliver(msg)
    rig.run(2.0)
    status = rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1]
    assert ypr_of(status) == pytest.approx([60, -20, 0], abs=0.5)


def test_another_gimbal_device_id_is_not_ours(make_rig):
    rig = make_rig(MavlinkConfig(manager=True))
    rig.deliver(pitchyaw_command(-30, 45, device_id=155))
    assert rig.wire.received[-1].result == mav.MAV_RESULT_DENIED
    assert rig.live.calls == []


def test_manager_information_on_request(make_rig):
    rig = make_rig(MavlinkConfig(manager=True))
    rig.deliver(long(mav.MAV_CMD_REQUEST_MESSAGE, 280))
    ack, info = rig.wire.received
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    assert info.get_type() == "GIMBAL_MANAGER_INFORMATION" and info.gimbal_device_id == 1
    assert math.degrees(info.pitch_max) == pytest.approx(100, abs=1e-4)


def test_mavproxy_gimbal_angle_and_mode(make_rig):
    """MAVProxy's ``gimbal angle R P Y`` (MAV_CMD_DO_MOUNT_CONTROL, MAVLINK_TARGETING) and
    ``gimbal mode neutral`` (MAV_CMD_DO_MOUNT_CONFIGURE)."""
    rig = make_rig(MavlinkConfig(manager=True))
    rig.deliver(long(mav.MAV_CMD_DO_MOUNT_CONTROL, -25, 0, 40, 0, 0, 0, 2))
    assert acks(rig)[-1] == (mav.MAV_CMD_DO_MOUNT_CONTROL, mav.MAV_RESULT_ACCEPTED)
    rig.run(2.0)
    assert ypr_of(rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1]) == pytest.approx(
        [40, -25, 0], abs=0.5
    )
    rig.deliver(long(mav.MAV_CMD_DO_MOUNT_CONFIGURE, mav.MAV_MOUNT_MODE_NEUTRAL, 1, 1, 1))
    assert acks(rig)[-1] == (mav.MAV_CMD_DO_MOUNT_CONFIGURE, mav.MAV_RESULT_ACCEPTED)
    rig.run(2.0)
    assert np.degrees(rig.live.joints) == pytest.approx([0, 0, 0], abs=0.5)
    rig.deliver(long(mav.MAV_CMD_DO_MOUNT_CONTROL, 0, 0, 0, 0, 0, 0, mav.MAV_MOUNT_MODE_GPS_POINT))
    assert acks(rig)[-1] == (mav.MAV_CMD_DO_MOUNT_CONTROL, mav.MAV_RESULT_DENIED)


def test_device_setpoints_obey_the_same_control_rule(make_rig):
    rig = make_rig(MANAGER)
    qgc = sender(255, 190)
    rig.deliver(configure(255, 190), mav_from=qgc)
    rig.deliver(mav.MAVLink_gimbal_device_set_attitude_message(1, 154, 32, [1, 0, 0, 0], 0, 0, 0))
    assert rig.live.calls == [] and rig.device.counters["not_in_control"] == 1


def test_a_one_shot_rate_stops_when_its_commander_loses_control(make_rig):
    rig = make_rig(MANAGER)
    qgc = sender(255, 190)
    rig.deliver(pitchyaw_int(NAN, NAN, 0, 10, HORIZON, 1), mav_from=qgc)
    rig.run(0.5)
    assert rig.live.mode == "rate"
    rig.deliver(configure(1, 190))  # system 1 takes primary control
    assert rig.live.mode == "stopping"
