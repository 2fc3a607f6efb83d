"""The optional built-in gimbal manager (``[mavlink] manager = true``), on the fake live control.

Truth: MAVLink's definitions (MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW takes degrees, pitch up and
yaw right positive) and SciPy for the reported attitude.
"""

import math

import pytest
from pymavlink.dialects.v20 import common as mav
from scipy.spatial.transform import Rotation

from gimbalctl.formats.mavlinkconfig import MavlinkConfig

NAN = math.nan


def ypr_of(msg):
    w, x, y, z = msg.q
    return Rotation.from_quat([x, y, z, w]).as_euler("ZYX", degrees=True)


def pitchyaw_command(pitch, yaw, flags=32, device_id=0):
    return mav.MAVLink_command_long_message(
        1,
        154,
        mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        0,
        pitch,
        yaw,
        NAN,
        NAN,
        flags,
        0,
        device_id,
    )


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
    assert (manager.gimbal_device_id, manager.primary_control_sysid) == (154, 1)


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
    rig.deliver(mav.MAVLink_command_long_message(1, 154, 512, 0, 280, 0, 0, 0, 0, 0, 0))
    ack, info = rig.wire.received
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    assert info.get_type() == "GIMBAL_MANAGER_INFORMATION" and info.gimbal_device_id == 154
    assert math.degrees(info.pitch_max) == pytest.approx(100, abs=1e-4)
