"""The gimbal device's bookkeeping and scheduling edges (issue 26: these survived mutation):
message counters, the return values and times it records, message id 0 (HEARTBEAT), long
message intervals read back exactly, the fixed grid of its sends and ``next_due``, a follow
setpoint that is not re-sent every tick, failure flags that add up, the default model name,
and a loop fault reported with its type.

Truth: the MAVLink common dialect (message ids, MAV_RESULT, GIMBAL_DEVICE_ERROR_FLAGS,
MAV_CMD_SET/GET_MESSAGE_INTERVAL in µs), real MAVLink 2 bytes through pymavlink, the virtual
clock, and for the fault the real live control of a gimbal on the simulator.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav
from scipy.spatial.transform import Rotation

import gimbalctl
import simulator
from gimbalctl.dynamixel.health import ServoHealth
from gimbalctl.formats.mavlinkconfig import MavlinkConfig
from gimbalctl.mavlink import GimbalDevice
from gimbalctl.rotation.quaternion import Quaternion

SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"
NAN = math.nan
VEHICLE = mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
STATUS_ID = mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS


def wxyz(ypr_deg):
    x, y, z, w = Rotation.from_euler("ZYX", ypr_deg, degrees=True).as_quat()
    return [w, x, y, z]


def set_attitude(ypr_deg, flags=VEHICLE):
    return mav.MAVLink_gimbal_device_set_attitude_message(
        1, 154, flags, wxyz(ypr_deg), NAN, NAN, NAN
    )


def command(cmd, *params):
    p = [*params, 0, 0, 0, 0, 0, 0, 0][:7]
    return mav.MAVLink_command_long_message(1, 154, cmd, 0, *p)


def acks(rig):
    return [(m.command, m.result) for m in rig.wire.of_type("COMMAND_ACK")]


def test_counters_count_handled_and_bad_data(make_rig):
    """Catches a garbled frame counted as ignored, or handled messages counted down."""
    rig = make_rig()
    for _ in range(3):
        rig.deliver(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    parsed = rig.wire.device_in.parse_buffer(b"\xfd\x09\x00\x00\x00\x01\x01" + bytes(20))
    for msg in parsed or []:
        rig.device.handle(msg)
    assert rig.device.counters["handled"] == 3
    assert rig.device.counters["bad_data"] >= 1
    assert rig.device.counters["ignored"] == 0


def test_an_accepted_setpoint_returns_true_and_records_when_it_was_handed_on(make_rig):
    """command_attitude's result and ``last_goal_t``: True and the clock's time for a
    setpoint obeyed (quaternion, NEUTRAL, rates). Catches False returned for an obeyed one,
    or the time not recorded."""
    rig = make_rig()
    rig.run(0.5)
    device = rig.device
    assert device.command_attitude(wxyz((20, -10, 0)), VEHICLE, (NAN,) * 3) is True
    assert device.last_goal_t == rig.clock.now()
    rig.run(0.3)
    assert device.command_attitude([NAN] * 4, mav.GIMBAL_DEVICE_FLAGS_NEUTRAL, (NAN,) * 3)
    assert device.last_goal_t == rig.clock.now()
    rig.run(0.3)
    assert device.command_attitude([NAN] * 4, VEHICLE, (0.0, 0.0, 0.2)) is True
    assert device.last_goal_t == rig.clock.now()


def test_request_message_0_is_heartbeat(make_rig):
    """HEARTBEAT's message id is 0: MAV_CMD_REQUEST_MESSAGE with param1 = 0 is accepted and
    answered with a HEARTBEAT. Catches id 0 refused as "no such message"."""
    rig = make_rig()
    rig.deliver(command(mav.MAV_CMD_REQUEST_MESSAGE, 0))
    assert acks(rig) == [(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAV_RESULT_ACCEPTED)]
    assert rig.wire.of_type("HEARTBEAT")


@pytest.mark.parametrize("interval_us", [5_000, 250_000, 1_000_000_000])
def test_a_message_interval_set_is_read_back_to_the_microsecond(make_rig, interval_us):
    """SET_MESSAGE_INTERVAL then GET_MESSAGE_INTERVAL: the MESSAGE_INTERVAL reply holds the
    same µs, also for 1000 s. Catches a wrong µs -> s conversion."""
    rig = make_rig()
    rig.deliver(command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, STATUS_ID, interval_us))
    rig.deliver(command(mav.MAV_CMD_GET_MESSAGE_INTERVAL, STATUS_ID))
    (reply,) = rig.wire.of_type("MESSAGE_INTERVAL")
    assert (reply.message_id, reply.interval_us) == (STATUS_ID, interval_us)


def test_status_keeps_a_fixed_grid_when_ticks_come_a_little_late(make_rig):
    """Status at 20 Hz, ticks every 13 ms: each status goes out at the first tick at or after
    its slot of the 50 ms grid, so the slots never drift. Catches a schedule that restarts
    from every late tick (then the statuses come every 52-65 ms)."""
    rig = make_rig()
    t0 = rig.clock.now()
    sent = []
    for _ in range(400):
        before = len(rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS"))
        rig.device.tick()
        if len(rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")) > before:
            sent.append(rig.clock.now() - t0)
        rig.clock.sleep(0.013)
    slots = np.floor(np.array(sent) / 0.05 + 1e-9)
    assert len(sent) == pytest.approx(400 * 0.013 / 0.05, abs=2)
    assert np.all(np.diff(slots) == 1)  # one status per 50 ms slot, none skipped


def test_a_tick_late_by_less_than_two_intervals_keeps_the_grid(make_rig):
    """Status every 50 ms, due at t0 + 50 ms; a tick at t0 + 120 ms (more than one interval
    late, less than two) sends it, and the next one is due on the grid at t0 + 150 ms, not
    50 ms after the tick; a tick more than two intervals late restarts the grid from now.
    Catches a schedule that restarts from every tick behind it."""
    rig = make_rig()
    rig.deliver(command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_HEARTBEAT, -1))
    t0 = rig.clock.now()
    rig.device.tick()
    assert rig.device.next_due() == pytest.approx(t0 + 0.05)
    rig.clock.sleep(0.12)
    rig.device.tick()
    assert rig.device.next_due() == pytest.approx(t0 + 0.15)
    rig.clock.sleep(0.14)  # t0 + 0.26: more than two intervals after the slot at 0.15
    rig.device.tick()
    assert rig.device.next_due() == pytest.approx(t0 + 0.31)


def test_next_due_is_the_earliest_send_and_a_second_when_none_is_scheduled(make_rig):
    """Catches ``next_due`` that fails, or that answers a time in the past when both the
    HEARTBEAT and the status are switched off (interval -1)."""
    rig = make_rig()
    rig.device.tick()
    now = rig.clock.now()
    assert now < rig.device.next_due() <= now + 1.0 / 20 + 1e-12
    for message_id in (mav.MAVLINK_MSG_ID_HEARTBEAT, STATUS_ID):
        rig.deliver(command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, message_id, -1))
    assert rig.device.next_due() == pytest.approx(rig.clock.now() + 1.0)


def test_a_follow_setpoint_without_a_vehicle_attitude_is_handed_on_once(make_rig):
    """No lock flag, no AUTOPILOT_STATE: nothing to re-resolve, so the ticks that follow do
    not hand the same target to live control again. Catches a re-resolve on every tick
    whatever the flags."""
    rig = make_rig()
    rig.deliver(set_attitude((30, -10, 0)))
    rig.run(1.0)
    targets = [c for c in rig.live.calls if c[0] == "set_joint_target"]
    assert len(targets) == 1


def test_failure_flags_add_up(make_rig):
    """A hot servo and no manager for over 3 s: both MOTOR-side error and NO_MANAGER are set.
    Catches NO_MANAGER replacing the other flags instead of adding to them."""
    rig = make_rig()
    rig.live.health[2] = ServoHealth(2, 0x04, ("overheating",), 75.0, 12.0)
    rig.run(4.0)
    flags = rig.device.failure_flags()
    assert flags & mav.GIMBAL_DEVICE_ERROR_FLAGS_NO_MANAGER
    assert flags & ~mav.GIMBAL_DEVICE_ERROR_FLAGS_NO_MANAGER  # the servo's flag kept


def test_the_default_model_name_and_a_uid_of_the_servos(make_rig):
    """GIMBAL_DEVICE_INFORMATION: model_name "Dynamixel gimbal" by default; the uid changes
    with the servo IDs. Catches either left out."""
    rig = make_rig()

    def device(servo_ids, **kw):
        return GimbalDevice(
            rig.live,
            rig.geometry,
            MavlinkConfig(),
            servo_ids=servo_ids,
            home=Quaternion.identity(),
            clock=rig.clock,
            send=rig.wire.send,
            **kw,
        )

    info = device((1, 2, 3)).information()
    assert info.model_name == "Dynamixel gimbal"
    assert info.uid != device((4, 5, 6)).information().uid


def test_a_fault_of_the_real_loop_is_reported_with_its_type(tmp_path):
    """A servo falls silent under the real live control: the loop stops; the device asks it
    for the typed error (stop() raises it) and reports COMMS_ERROR (a bus fault), not a bare
    SOFTWARE_ERROR. Catches the loop's fault text never turned into its error."""
    with gimbalctl.open(SIM, clock=simulator.VirtualClock()) as g:
        live = g.live(thread=False)
        sent = []
        device = GimbalDevice(
            live,
            g.geometry,
            MavlinkConfig(),
            servo_ids=(1, 2, 3),
            home=Quaternion.identity(),
            clock=g.clock,
            send=sent.append,
        )
        device.command_attitude(wxyz((30, 0, 0)), VEHICLE, (NAN,) * 3)
        for _ in range(5):
            live.step()
        g.simulator.faults.silence(2)
        with pytest.raises(gimbalctl.GimbalError, match=r"servo ID 2: .*no status packet"):
            for _ in range(20):
                live.step()
        device.tick()
        flags = device.failure_flags()
        live.close()  # the fault was raised to its callers already: close() holds
    assert isinstance(device.fault, gimbalctl.BusError)
    assert flags & mav.GIMBAL_DEVICE_ERROR_FLAGS_COMMS_ERROR
    assert not flags & mav.GIMBAL_DEVICE_ERROR_FLAGS_SOFTWARE_ERROR


def test_a_setpoint_with_nothing_in_it_holds_and_is_accepted(make_rig):
    """Quaternion and rates all NaN: "nothing to do", the last setpoint is held; accepted
    (True), nothing handed to live control."""
    rig = make_rig()
    rig.deliver(set_attitude((20, 0, 0)))
    calls = len(rig.live.calls)
    assert rig.device.command_attitude([NAN] * 4, VEHICLE, (NAN, NAN, NAN)) is True
    assert len(rig.live.calls) == calls
    # RETRACT without a retract pose: to the home (neutral) pose, accepted
    assert rig.device.command_attitude([NAN] * 4, mav.GIMBAL_DEVICE_FLAGS_RETRACT, (NAN,) * 3)
    assert rig.live.calls[-1][0] == "set_joint_target"
    assert np.allclose(rig.live.calls[-1][1], 0.0)
