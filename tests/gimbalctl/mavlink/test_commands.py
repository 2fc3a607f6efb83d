"""Commands as COMMAND_LONG and COMMAND_INT: every command the device knows, fuzzed, answered.

Truth: common.xml's command protocol (every command addressed to a component gets one
COMMAND_ACK naming it; COMMAND_INT's x/y are param5/param6, z is param7) and the fake live
control's record of what moved.
"""

import logging
import math
import random

import pytest
from pymavlink.dialects.v20 import common as mav

from gimbalctl.formats.mavlinkconfig import MavlinkConfig
from gimbalctl.mavlink.commands import INT32_MAX, command_of

NAN = math.nan
KNOWN = (
    mav.MAV_CMD_REQUEST_MESSAGE,
    mav.MAV_CMD_SET_MESSAGE_INTERVAL,
    mav.MAV_CMD_GET_MESSAGE_INTERVAL,
    mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
    mav.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
    mav.MAV_CMD_DO_MOUNT_CONTROL,
    mav.MAV_CMD_DO_MOUNT_CONFIGURE,
)
WILD = [NAN, math.inf, -math.inf, 3.4e38, -3.4e38, 0.0, 1.0, -1.0, -2.0, -3.0, 1e-40, 0.5]
WILD_INT = [0, 1, -1, INT32_MAX, -(2**31), 32, 154, 280, 285]


def test_command_int_params_are_x_y_z():
    msg = mav.MAVLink_command_int_message(1, 154, 0, 1000, 0, 0, 1, 2, 3, 4, 12, INT32_MAX, 7)
    buf = msg.pack(mav.MAVLink(None, 1, 190))
    cmd = command_of(mav.MAVLink(None, 1, 154).parse_buffer(buf)[0])
    assert cmd.params[:5] == (1, 2, 3, 4, 12) and math.isnan(cmd.param(6)) and cmd.param(7) == 7
    assert (cmd.kind, cmd.source) == ("COMMAND_INT", (1, 190))


def random_command(rng, command):
    def f():
        return rng.choice(WILD) if rng.random() < 0.5 else rng.uniform(-400, 400)

    if rng.random() < 0.5:
        return mav.MAVLink_command_long_message(1, 154, command, 0, *(f() for _ in range(7)))

    def i():
        return rng.choice(WILD_INT) if rng.random() < 0.5 else rng.randrange(-(2**31), 2**31)

    return mav.MAVLink_command_int_message(
        1, 154, rng.randrange(256), command, 0, 0, f(), f(), f(), f(), i(), i(), f()
    )


@pytest.mark.parametrize("manager", [False, True], ids=["device", "manager"])
def test_fuzzed_commands_every_one_answered_none_fatal(make_rig, manager):
    rig = make_rig(MavlinkConfig(manager=manager))
    rng = random.Random(23 + manager)
    unknown = [0, 1, 176, 205 if not manager else 2000, 65535]
    sent = 0
    for n in range(3000):
        command = rng.choice(KNOWN + tuple(unknown))
        before = len(rig.wire.of_type("COMMAND_ACK"))
        rig.deliver(random_command(rng, command))
        sent += 1
        new = rig.wire.of_type("COMMAND_ACK")[before:]
        assert [a.command for a in new] == [command], (n, command)
        if n % 10 == 0:
            rig.run(0.02)
    assert rig.device.counters["handler_error"] == 0
    assert len(rig.wire.of_type("COMMAND_ACK")) == sent
    for call in rig.live.calls:  # nothing non-finite reached live control
        if call[0] in ("set_joint_target", "set_rate"):
            assert all(math.isfinite(v) for v in call[1]), call
    # still answering normally
    rig.deliver(mav.MAVLink_command_long_message(1, 154, 512, 0, 283, 0, 0, 0, 0, 0, 0))
    assert rig.wire.received[-1].get_type() == "GIMBAL_DEVICE_INFORMATION"


def test_an_error_in_a_handler_is_logged_and_nacked_never_fatal(make_rig, caplog):
    rig = make_rig(MavlinkConfig(manager=True))

    def broken(*args, **kwargs):
        raise AttributeError("'MAVLink_command_int_message' object has no attribute 'param7'")

    rig.device.manager.command = broken
    pitchyaw = mav.MAVLink_command_int_message(1, 154, 0, 1000, 0, 0, NAN, NAN, 0, 20, 0, 0, 1)
    with caplog.at_level(logging.ERROR, logger="gimbalctl.mavlink"):
        rig.deliver(pitchyaw)
    ack = rig.wire.of_type("COMMAND_ACK")[-1]
    assert (ack.command, ack.result) == (1000, mav.MAV_RESULT_FAILED)
    assert rig.device.counters["handler_error"] == 1
    assert "COMMAND_INT" in caplog.text and "param7" in caplog.text
    rig.deliver(mav.MAVLink_command_long_message(1, 154, 512, 0, 283, 0, 0, 0, 0, 0, 0))
    assert rig.wire.received[-1].get_type() == "GIMBAL_DEVICE_INFORMATION"


def test_a_foreign_system_is_logged_once_per_system(make_rig, caplog):
    rig = make_rig()
    setpoint = mav.MAVLink_gimbal_device_set_attitude_message(1, 154, 32, [1, 0, 0, 0], 0, 0, 0)
    with caplog.at_level(logging.WARNING, logger="gimbalctl.mavlink"):
        for system in (255, 255, 245, 255):
            rig.deliver(setpoint, mav_from=mav.MAVLink(None, system, 190))
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 2 and "system 255" in lines[0] and "system 245" in lines[1]
    assert "accept_system_ids" in lines[0]
    assert rig.live.calls == [] and rig.device.counters["foreign_system"] == 4
