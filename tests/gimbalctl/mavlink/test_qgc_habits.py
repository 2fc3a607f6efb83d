"""QGroundControl's gimbal habits, replayed with pymavlink (QGroundControl itself cannot be
installed here: docs/mavlink.md). The messages are the ones its gimbal controller sends, as
read in its source (docs/mavlink.md, QGroundControl): a GCS heartbeat (system 255, component
190); MAV_CMD_REQUEST_MESSAGE for GIMBAL_MANAGER_INFORMATION to each component heard;
MAV_CMD_SET_MESSAGE_INTERVAL 0 (the default rate) for GIMBAL_MANAGER_STATUS and, the device id
being 1-6, GIMBAL_DEVICE_ATTITUDE_STATUS on the manager's component; CONFIGURE (its own
sysid/compid primary, -1 -1 secondary) before a setpoint; PITCHYAW as COMMAND_LONG with
ROLL_LOCK | PITCH_LOCK | YAW_IN_VEHICLE_FRAME and the device id in param 7; rates as PITCHYAW
with NaN angles, re-sent every 0.5 s while a button is held, and rates 0 on release; CONFIGURE
-3 -3 -1 -1 to release.

Against the built-in manager served over UDP 127.0.0.1 (the LiveServer of conftest). Truth:
the servo ticks (docs/conventions.md), the control cycle's goal record, common.xml's ACK
rules. Every wait is bounded, on a condition.
"""

import math
import time

import pytest
from pymavlink.dialects.v20 import common as mav

pytestmark = pytest.mark.e2e
NAN = math.nan
QGC = {"system": 255, "component": 190}
VEHICLE_FRAME = (
    mav.GIMBAL_MANAGER_FLAGS_ROLL_LOCK
    | mav.GIMBAL_MANAGER_FLAGS_PITCH_LOCK
    | mav.GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME
)


@pytest.fixture
def server(clients_kit):
    s = clients_kit.LiveServer()
    yield s
    s.close()


def command(gcs, cmd, *params):
    """Send COMMAND_LONG ``cmd`` (params 1-7) to the manager (1/154), as QGroundControl does."""
    p = [*params, *[0.0] * (7 - len(params))]
    gcs.send(mav.MAVLink_command_long_message(1, 154, cmd, 0, *p))


def answer(gcs, kind, match=lambda m: True, timeout=10.0):
    """The first ``kind`` message received (since the last :func:`answer` for it) that
    ``match`` accepts, waiting at most ``timeout`` s."""
    deadline = time.monotonic() + timeout
    seen = len(gcs.of_type(kind))
    while time.monotonic() < deadline:
        gcs.receive(0.05)
        for m in gcs.of_type(kind)[seen:]:
            if match(m):
                return m
    pytest.fail(f"no {kind} within {timeout} s; received {len(gcs.received)} messages")


def acked(gcs, cmd, send):
    """``send()`` the command ``cmd`` and return the result of its COMMAND_ACK."""
    seen = len([m for m in gcs.of_type("COMMAND_ACK") if m.command == cmd])
    send()
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        gcs.receive(0.05)
        acks = [m for m in gcs.of_type("COMMAND_ACK") if m.command == cmd]
        if len(acks) > seen:
            return acks[seen].result
    pytest.fail(f"no COMMAND_ACK for command {cmd} within 10 s")


def discovered(gcs):
    """QGroundControl's discovery of the gimbal manager; returns the device id it uses."""
    gcs.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3))
    beat = answer(gcs, "HEARTBEAT")
    assert (beat.get_srcSystem(), beat.get_srcComponent()) == (1, 154)
    command(gcs, mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION)
    info = answer(gcs, "GIMBAL_MANAGER_INFORMATION")
    assert info.gimbal_device_id != 0  # QGroundControl drops a manager reporting 0
    device_id = info.gimbal_device_id
    assert 1 <= device_id <= 6  # so it asks the manager itself for the attitude below
    for message_id in (
        mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS,
        mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS,
    ):
        result = acked(
            gcs,
            mav.MAV_CMD_SET_MESSAGE_INTERVAL,
            lambda m=message_id: command(gcs, mav.MAV_CMD_SET_MESSAGE_INTERVAL, m, 0),
        )
        assert result == mav.MAV_RESULT_ACCEPTED
    status = answer(gcs, "GIMBAL_MANAGER_STATUS")
    assert status.gimbal_device_id == device_id
    attitude = answer(gcs, "GIMBAL_DEVICE_ATTITUDE_STATUS")
    assert attitude.gimbal_device_id == device_id
    return device_id


def test_discovery_control_and_angles_as_qgroundcontrol_does(server, udp_gcs, clients_kit):
    gcs = udp_gcs(server.port, **QGC)
    device_id = discovered(gcs)
    configure = mav.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE
    take = (255, 190, -1, -1, NAN, NAN, device_id)
    assert acked(gcs, configure, lambda: command(gcs, configure, *take)) == mav.MAV_RESULT_ACCEPTED
    status = answer(gcs, "GIMBAL_MANAGER_STATUS", lambda m: m.primary_control_sysid == 255)
    assert status.primary_control_compid == 190  # QGroundControl's "we have control"
    pitchyaw = mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
    angles = (-20, 30, NAN, NAN, VEHICLE_FRAME, 0, device_id)  # pitch, yaw deg (FRD)
    assert acked(gcs, pitchyaw, lambda: command(gcs, pitchyaw, *angles)) == mav.MAV_RESULT_ACCEPTED
    clients_kit.wait_until(lambda: server.arrived((0, -20, 30), tol_deg=0.05), 30, "angles")
    assert server.frd_deg() == pytest.approx((0, -20, 30), abs=0.1)
    centre = (0, 0, NAN, NAN, VEHICLE_FRAME, 0, device_id)  # its "center gimbal"
    assert acked(gcs, pitchyaw, lambda: command(gcs, pitchyaw, *centre)) == mav.MAV_RESULT_ACCEPTED
    clients_kit.wait_until(lambda: server.arrived((0, 0, 0), tol_deg=0.05), 30, "centred")
    release = (-3, -3, -1, -1, NAN, NAN, device_id)
    result = acked(gcs, configure, lambda: command(gcs, configure, *release))
    assert result == mav.MAV_RESULT_ACCEPTED
    answer(gcs, "GIMBAL_MANAGER_STATUS", lambda m: m.primary_control_sysid == 0)
    assert server.device.counters["handler_error"] == 0


def test_a_held_rate_button_turns_at_its_rate_and_stops_on_release(server, udp_gcs, clients_kit):
    gcs = udp_gcs(server.port, **QGC)
    device_id = discovered(gcs)
    configure = mav.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE
    command(gcs, configure, 255, 190, -1, -1, NAN, NAN, device_id)
    answer(gcs, "GIMBAL_MANAGER_STATUS", lambda m: m.primary_control_sysid == 255)
    pitchyaw = mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
    flags = mav.GIMBAL_MANAGER_FLAGS_ROLL_LOCK | mav.GIMBAL_MANAGER_FLAGS_PITCH_LOCK
    start = time.monotonic()
    while time.monotonic() - start < 2.5:  # the button held: re-sent every 0.5 s
        command(gcs, pitchyaw, NAN, NAN, 0, 15, flags, 0, device_id)  # yaw 15 deg/s
        time.sleep(0.5)  # QGroundControl's re-send period: the stimulus, not a wait for motion
    t1 = time.monotonic()
    rate, last_change = server.yaw_turn(start + 0.5, t1)
    print(f"\nQGroundControl-style held rate: {rate:.2f} deg/s per control period")
    assert rate == pytest.approx(15, rel=0.05)
    assert t1 - last_change < 0.2  # turning until released
    command(gcs, pitchyaw, NAN, NAN, 0, 0, flags, 0, device_id)  # released: rates 0
    clients_kit.wait_until(server.at_rest, 5, "stopped on release")
    assert not server.live.state().moving
    assert server.device.counters["handler_error"] == 0
