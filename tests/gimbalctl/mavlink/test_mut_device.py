"""The gimbal device's message bookkeeping, its failure handling and its identity (issue 26:
these survived mutation of ``mavlink/device.py``).

docs/mavlink.md and the module's promises: every message is counted once under its outcome
(``bad_data``, ``ignored``, ``handled``, ``invalid``, ``handler_error``); ``handle`` returns
whether the message passed the acceptance rules; an error while handling one message is
logged (naming the message and its sender), counted and, for a command, NACKed with
MAV_RESULT_FAILED to its sender; a live control that cannot give a state yet still gives a
status (the identity, the fault in the failure flags); GIMBAL_DEVICE_INFORMATION counts
``time_boot_ms`` from the device's start and its ``uid`` tells two gimbals apart.

Truth: the MAVLink common dialect (message names, MAV_RESULT, GIMBAL_DEVICE_ERROR_FLAGS), real
MAVLink 2 bytes through pymavlink (the ``make_rig`` fixture), the virtual clock.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav
from scipy.spatial.transform import Rotation

import simulator
from gimbalctl.errors import BusError, GimbalError, ServoError
from gimbalctl.formats.config import load_config
from gimbalctl.formats.mavlinkconfig import MavlinkConfig
from gimbalctl.gimbal import geometry_from_config
from gimbalctl.mavlink import GimbalDevice
from gimbalctl.rotation.quaternion import Quaternion

SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"
NAN = math.nan
GCS = (1, 190)  # the rig's ground station (system, component)
STATUS_ID = mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS


def request(message_id):
    return mav.MAVLink_command_long_message(
        1, 154, mav.MAV_CMD_REQUEST_MESSAGE, 0, message_id, 0, 0, 0, 0, 0, 0
    )


def unknown_message(rig):
    """A MAVLink 2 frame of a message id the dialect does not know (60000), as parsed."""
    buf = bytearray(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(rig.wire.gcs))
    buf[7:10] = (60000).to_bytes(3, "little")
    (msg,) = rig.wire.device_in.parse_buffer(bytes(buf))
    assert msg.get_type() == "UNKNOWN_60000"
    return msg


def test_garbled_and_unknown_messages_are_counted_once_each_and_not_accepted(make_rig):
    """Two garbled frames are ``bad_data`` twice; two messages of an unknown id are
    ``ignored`` twice (not taken for a foreign system's); neither is accepted (False) nor
    makes a sender heard. Catches a count by 2, or an unknown message taken further."""
    rig = make_rig()
    device = rig.device
    garbled = rig.wire.device_in.parse_buffer(b"\xfd\x09\x00\x00\x00\x01\x01" + bytes(20)) or []
    bad = [m for m in garbled if m.get_type() == "BAD_DATA"][:1]
    assert bad
    for msg in bad * 2 + [unknown_message(rig), unknown_message(rig)]:
        assert device.handle(msg) is False
    assert device.counters == {"bad_data": 2, "ignored": 2}
    assert device.heard == {}


def test_accepted_messages_are_counted_by_outcome_and_accepted(make_rig):
    """From the accepted ground station: 3 messages the device has no handler for are
    ``ignored`` 3 times, 2 heartbeats ``handled``; one addressed to another component is
    ``not_for_us``; each is accepted (True) and makes the sender heard. Catches a counter
    set to 1 instead of counted, or an accepted message returned as refused."""
    rig = make_rig()
    device = rig.device
    for _ in range(3):
        msg = rig.wire.to_device(mav.MAVLink_system_time_message(0, 0))
        assert device.handle(msg) is True
    for _ in range(2):
        assert device.handle(rig.wire.to_device(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)))
    other = mav.MAVLink_command_long_message(
        1, 99, mav.MAV_CMD_REQUEST_MESSAGE, 0, STATUS_ID, 0, 0, 0, 0, 0, 0
    )
    assert device.handle(rig.wire.to_device(other)) is True
    assert device.counters == {"ignored": 3, "handled": 2, "not_for_us": 1}
    assert device.heard == {GCS: rig.clock.now()}
    assert rig.wire.of_type("COMMAND_ACK") == []


def test_an_error_while_handling_a_command_is_logged_counted_and_nacked(make_rig, caplog):
    """Live control failing with an unexpected error while the device answers a request for
    the status, twice: ``handler_error`` 2, each logged as "mavlink: error handling
    COMMAND_LONG from 1: RuntimeError(...)", each NACKed (MAV_RESULT_FAILED) for that command
    to the ground station that sent it; the device goes on (a third request is answered).
    Catches the count set instead of added, the log line losing its text or the sender, or
    the NACK sent without the command or to no system."""
    rig = make_rig()
    device = rig.device
    with caplog.at_level(logging.ERROR, logger="gimbalctl.mavlink"):
        for n in (1, 2):
            rig.live.raise_next = RuntimeError(f"boom {n}")
            assert device.handle(rig.wire.to_device(request(STATUS_ID))) is True
    assert device.counters["handler_error"] == 2 and device.counters["handled"] == 2
    assert [r.getMessage() for r in caplog.records] == [
        "mavlink: error handling COMMAND_LONG from 1: RuntimeError('boom 1')",
        "mavlink: error handling COMMAND_LONG from 1: RuntimeError('boom 2')",
    ]
    nacks = rig.wire.of_type("COMMAND_ACK")
    assert [(m.command, m.result) for m in nacks] == [
        (mav.MAV_CMD_REQUEST_MESSAGE, mav.MAV_RESULT_FAILED)
    ] * 2
    assert {(m.target_system, m.target_component) for m in nacks} == {GCS}
    rig.deliver(request(STATUS_ID))
    assert rig.wire.of_type("COMMAND_ACK")[-1].result == mav.MAV_RESULT_ACCEPTED
    assert len(rig.wire.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")) == 1


def test_an_error_while_handling_a_setpoint_is_counted_and_not_nacked(make_rig):
    """The same failure on a setpoint (not a command): counted, no COMMAND_ACK sent."""
    rig = make_rig()
    rig.live.raise_next = RuntimeError("boom")
    setpoint = mav.MAVLink_gimbal_device_set_attitude_message(
        1, 154, mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME, [1.0, 0.0, 0.0, 0.0], NAN, NAN, NAN
    )
    assert rig.device.handle(rig.wire.to_device(setpoint)) is True
    assert rig.device.counters["handler_error"] == 1
    assert rig.wire.of_type("COMMAND_ACK") == []


def test_a_vehicle_attitude_that_is_no_rotation_is_counted_invalid(make_rig):
    """AUTOPILOT_STATE_FOR_GIMBAL_DEVICE with a quaternion of norm 2 (neither NaN nor all
    zero, which mean "unknown") is refused, counted ``invalid`` once each; no vehicle
    attitude is kept."""
    rig = make_rig()
    for _ in range(2):
        rig.deliver(
            mav.MAVLink_autopilot_state_for_gimbal_device_message(
                1, 154, 0, [2.0, 0.0, 0.0, 0.0], 0, 0, 0, 0, 0, 0, 0, 0, 0
            )
        )
    assert rig.device.counters["invalid"] == 2
    assert rig.device.vehicle_attitude() is None


def test_a_status_without_any_live_state_reports_the_identity_and_the_fault(make_rig):
    """Live control raising a ServoError for every state asked for (no state was ever read),
    a ground station heard: the status is the identity attitude at rest and its failure
    flags are exactly MOTOR_ERROR (no limit, no NO_MANAGER), the HEARTBEAT CRITICAL, and a
    rate setpoint's ticks go on without an error. Catches an initial state that is not None,
    failure flags not starting from 0, or a missing-attribute read of the state's fault."""
    rig = make_rig()
    rig.deliver(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))

    def no_state():
        raise ServoError("overload", servo_id=2)

    rig.live.state = no_state
    status = rig.device.status()
    assert rig.device.fault is not None
    assert list(status.q) == [1.0, 0.0, 0.0, 0.0]
    assert [status.angular_velocity_x, status.angular_velocity_y, status.angular_velocity_z] == [
        0.0
    ] * 3
    assert status.failure_flags == mav.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR
    assert rig.device.heartbeat().system_status == mav.MAV_STATE_CRITICAL
    rates = [0.0, 0.0, 0.2]
    assert rig.device.command_attitude(
        [NAN] * 4, mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME, rates
    )
    for _ in range(5):
        rig.clock.sleep(0.01)
        rig.device.tick()
    assert rig.device.counters["handler_error"] == 0


def test_information_counts_its_time_from_the_devices_start_and_tells_gimbals_apart():
    """A device started 5 s into the clock answers GIMBAL_DEVICE_INFORMATION 2.5 s later with
    time_boot_ms 2500; two gimbals that differ only by their component id or their axis chain
    have different uids, and the same gimbal the same uid. Catches the time counted the wrong
    way, or the uid made without the component id or the axis chain."""
    config = load_config(SIM, env={})
    clock = simulator.VirtualClock()
    clock.sleep(5.0)

    def device(component_id=154, sequence=None):
        geometry = geometry_from_config(config)
        if sequence is not None:
            geometry = dataclasses.replace(geometry, sequence=sequence)  # same joints
        return GimbalDevice(
            object(),  # information() needs no live state
            geometry,
            MavlinkConfig(component_id=component_id),
            servo_ids=config.servo_ids,
            home=Quaternion.identity(),
            clock=clock,
            send=lambda m: None,
        )

    first = device()
    clock.sleep(2.5)
    info = first.information()
    assert info.time_boot_ms == 2500
    assert device().information().uid == info.uid
    assert device(component_id=155).information().uid != info.uid
    assert device(sequence="ZXY").information().uid != info.uid


def test_accepts_only_parsed_messages_from_an_accepted_system(make_rig):
    """docs/mavlink.md: only a parsed message from a system in ``accept_system_ids`` may be
    sent telemetry. A garbled frame, a message of an unknown id and one from system 42 are
    not accepted; the ground station's heartbeat and a command to another component are (the
    acceptance is about the sender, not the addressee)."""
    rig = make_rig()
    device = rig.device
    garbled = rig.wire.device_in.parse_buffer(b"\xfd\x09\x00\x00\x00\x01\x01" + bytes(20)) or []
    bad = [m for m in garbled if m.get_type() == "BAD_DATA"]
    assert bad and not any(device.accepts(m) for m in bad)
    bad[0]._header = mav.MAVLink_header(0, srcSystem=GCS[0], srcComponent=GCS[1])
    assert bad[0].get_srcSystem() == 1 and device.accepts(bad[0]) is False
    unknown = unknown_message(rig)
    assert device.accepts(unknown) is False
    # pymavlink leaves an unknown message's sender 0; refused with the sender known, too
    unknown._header = mav.MAVLink_header(60000, srcSystem=GCS[0], srcComponent=GCS[1])
    assert unknown.get_srcSystem() == 1 and device.accepts(unknown) is False
    assert device.handle(unknown) is False and device.counters["ignored"] == 1
    stranger = mav.MAVLink(None, srcSystem=42, srcComponent=190)
    heartbeat = mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    assert device.accepts(rig.wire.to_device(heartbeat, stranger)) is False
    assert device.accepts(rig.wire.to_device(heartbeat)) is True
    other = mav.MAVLink_command_long_message(
        1, 99, mav.MAV_CMD_REQUEST_MESSAGE, 0, STATUS_ID, 0, 0, 0, 0, 0, 0
    )
    assert device.accepts(rig.wire.to_device(other)) is True


def test_a_foreign_system_is_dropped_counted_and_logged_once_per_system(make_rig, caplog):
    """docs/mavlink.md: a message from a system that is not accepted moves nothing and is
    logged once per system, in the documented words. Two messages from system 42 and one
    from 43: three ``foreign_system``, two log lines, each refused (False), nobody heard.
    Catches a log per message or none, the line's text or values lost."""
    rig = make_rig()
    device = rig.device
    heartbeat = mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    with caplog.at_level(logging.WARNING, logger="gimbalctl.mavlink"):
        for system in (42, 42, 43):
            sender = mav.MAVLink(None, srcSystem=system, srcComponent=190)
            assert device.handle(rig.wire.to_device(heartbeat, sender)) is False
    assert device.counters == {"foreign_system": 3} and device.heard == {}
    assert [r.getMessage() for r in caplog.records] == [
        f"mavlink: dropping HEARTBEAT from system {s} (not in accept_system_ids [1]); "
        "logged once per system"
        for s in (42, 43)
    ]


def test_an_error_while_handling_a_command_int_is_nacked_too(make_rig):
    """docs/mavlink.md: every command works as COMMAND_LONG and as COMMAND_INT, and a fault
    while handling one is answered MAV_RESULT_FAILED: the same for COMMAND_INT."""
    rig = make_rig()
    rig.live.raise_next = RuntimeError("boom")
    msg = mav.MAVLink_command_int_message(
        1, 154, 0, mav.MAV_CMD_REQUEST_MESSAGE, 0, 0, STATUS_ID, 0, 0, 0, 0, 0, 0
    )
    assert rig.device.handle(rig.wire.to_device(msg)) is True
    assert rig.device.counters["handler_error"] == 1
    (nack,) = rig.wire.of_type("COMMAND_ACK")
    assert (nack.command, nack.result, nack.result_param2) == (
        mav.MAV_CMD_REQUEST_MESSAGE,
        mav.MAV_RESULT_FAILED,
        0,
    )


def test_a_message_without_a_target_is_for_a_device_of_any_system_id(make_rig):
    """A HEARTBEAT has no target fields: it is for every device, also one of system id 2 (a
    broadcast), and handled. Catches a missing target read as system 1."""
    rig = make_rig(MavlinkConfig(system_id=2))
    assert rig.device.handle(rig.wire.to_device(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)))
    assert rig.device.counters == {"handled": 1}


def autopilot_state(q_wxyz):
    return mav.MAVLink_autopilot_state_for_gimbal_device_message(
        1, 154, 0, list(q_wxyz), 0, 0, 0, 0, 0, 0, 0, 0, 0
    )


def test_a_vehicle_attitude_re_aims_only_a_locked_setpoint(make_rig):
    """A vehicle attitude without any setpoint is handled without an error; after a follow
    setpoint (no lock) each new vehicle attitude leaves the target alone (one joint target
    for the setpoint, none per attitude); after a yaw-locked one each attitude re-aims it.
    Catches the setpoint's lock flags tested with | or the test made an or."""
    rig = make_rig()
    device = rig.device
    level = [1.0, 0.0, 0.0, 0.0]
    rig.deliver(autopilot_state(level))
    assert device.counters == {"handled": 1}
    targets = lambda: [c for c in rig.live.calls if c[0] == "set_joint_target"]  # noqa: E731
    assert device.command_attitude(level, mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME, [NAN] * 3)
    for _ in range(3):
        rig.deliver(autopilot_state(level))
    assert len(targets()) == 1
    lock = mav.GIMBAL_DEVICE_FLAGS_YAW_LOCK | mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
    assert device.command_attitude(level, lock, [NAN] * 3)
    for _ in range(3):
        rig.deliver(autopilot_state(level))
    assert len(targets()) == 1 + 1 + 3
    assert device.counters["handler_error"] == 0


INVALID = {
    # GIMBAL_DEVICE_SET_ATTITUDE's fields the protocol does not allow (docs/mavlink.md)
    "both yaw frames": (
        [1.0, 0.0, 0.0, 0.0],
        mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME | mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME,
        [NAN] * 3,
    ),
    "a quaternion of norm 2": (
        [2.0, 0.0, 0.0, 0.0],
        mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME,
        [NAN] * 3,
    ),
    "an infinite rate": (
        [NAN] * 4,
        mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME,
        [0.0, math.inf, NAN],
    ),
}


def test_a_setpoint_the_protocol_does_not_allow_is_refused_counted_and_moves_nothing(make_rig):
    """Each of both yaw frames at once, a quaternion that is no rotation and an infinite
    rate, twice: refused (False) each time, ``invalid`` counted twice, live control never
    called. Catches a count set, counted down or by two, under another key, or the setpoint
    reported as obeyed."""
    for name, (q, flags, rates) in INVALID.items():
        rig = make_rig()
        for _ in range(2):
            assert rig.device.command_attitude(q, flags, rates) is False, name
        assert rig.device.counters == {"invalid": 2}, name
        assert rig.live.calls == [] and rig.device.last_goal_t is None, name


def test_retract_without_a_retract_pose_goes_home_and_says_neutral(make_rig):
    """docs/mavlink.md: RETRACT goes to ``retract_ypr_deg``; without one configured it goes
    to the NEUTRAL pose, and the flags in effect say NEUTRAL, not RETRACT."""
    rig = make_rig()
    assert rig.device.retract is None
    assert rig.device.command_attitude([NAN] * 4, mav.GIMBAL_DEVICE_FLAGS_RETRACT, [NAN] * 3)
    flags = rig.device.current_flags()
    assert flags & mav.GIMBAL_DEVICE_FLAGS_NEUTRAL and not flags & mav.GIMBAL_DEVICE_FLAGS_RETRACT
    (call,) = rig.live.calls
    assert call[0] == "set_joint_target" and list(call[1]) == [0.0, 0.0, 0.0]


LIMITS = (
    mav.GIMBAL_DEVICE_ERROR_FLAGS_AT_ROLL_LIMIT
    | mav.GIMBAL_DEVICE_ERROR_FLAGS_AT_PITCH_LIMIT
    | mav.GIMBAL_DEVICE_ERROR_FLAGS_AT_YAW_LIMIT
)


def test_rates_clear_the_limits_and_the_fallback_of_the_setpoint_before(make_rig):
    """A yaw-locked setpoint beyond the yaw range without a vehicle attitude (fallback on, the
    yaw stopped at its range end), then rates: the fallback is off and no AT_*_LIMIT flag
    remains (the joints are inside their ranges). Catches a joint left flagged stopped, or
    the fallback left on."""
    rig = make_rig()
    device = rig.device
    lock = mav.GIMBAL_DEVICE_FLAGS_YAW_LOCK | mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
    yaw_180 = [0.0, 0.0, 0.0, 1.0]  # (w, x, y, z): 180° about z, past the ±170° yaw range
    assert device.command_attitude(yaw_180, lock, [NAN] * 3)
    assert device.fallback is True and device.failure_flags() & LIMITS
    assert device.command_attitude(
        [NAN] * 4, mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME, [0.1] * 3
    )
    assert device.fallback is False
    assert device.failure_flags() & LIMITS == 0


def test_a_target_live_control_refuses_is_not_recorded_as_handed_on(make_rig):
    """Live control raising a GimbalError for a setpoint's joint target: the fault is kept,
    ``last_goal_t`` is not set (nothing was handed on)."""
    rig = make_rig()

    def refuse(joints_rad):
        raise ServoError("overload", servo_id=1)

    rig.live.set_joint_target = refuse
    rig.device.command_attitude(
        [1.0, 0.0, 0.0, 0.0], mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME, [NAN] * 3
    )
    assert rig.device.fault is not None and rig.device.last_goal_t is None


def test_get_message_interval_of_a_message_it_does_not_send_is_denied(make_rig):
    """MAV_CMD_GET_MESSAGE_INTERVAL: for the status (285) ACCEPTED with a MESSAGE_INTERVAL
    of its interval (µs, 20 Hz: 50,000); for SYS_STATUS (1), which it never sends, DENIED and
    no MESSAGE_INTERVAL; every ACK's result_param2 is 0."""
    rig = make_rig()
    get = mav.MAV_CMD_GET_MESSAGE_INTERVAL
    for message_id in (STATUS_ID, 1):
        rig.deliver(mav.MAVLink_command_long_message(1, 154, get, 0, message_id, 0, 0, 0, 0, 0, 0))
    acks = rig.wire.of_type("COMMAND_ACK")
    assert [(a.command, a.result, a.result_param2) for a in acks] == [
        (get, mav.MAV_RESULT_ACCEPTED, 0),
        (get, mav.MAV_RESULT_DENIED, 0),
    ]
    (interval,) = rig.wire.of_type("MESSAGE_INTERVAL")
    assert (interval.message_id, interval.interval_us) == (STATUS_ID, 50_000)


def test_information_names_the_joints_and_its_uid_tells_models_and_systems_apart():
    """GIMBAL_DEVICE_INFORMATION's custom_name lists the joints (config/sim.toml's names);
    the uid differs between two models or two system ids, and is the same for the same
    gimbal."""
    config = load_config(SIM, env={})
    clock = simulator.VirtualClock()

    def info(model="Dynamixel gimbal", system_id=1):
        return GimbalDevice(
            object(),
            geometry_from_config(config),
            MavlinkConfig(system_id=system_id),
            servo_ids=config.servo_ids,
            home=Quaternion.identity(),
            clock=clock,
            send=lambda m: None,
            model=model,
        ).information()

    first = info()
    assert first.custom_name == ", ".join(j.name for j in config.joints) == "yaw, pitch, roll"
    assert info().uid == first.uid
    assert info(model="XM540-W270 gimbal").uid != first.uid
    assert info(system_id=2).uid != first.uid


def test_a_message_of_type_unknown_is_ignored_not_taken_further(make_rig):
    """A message whose type is plain ``UNKNOWN`` (what pymavlink names an undecodable one) from
    the ground station: counted ``ignored``, refused, its sender not heard."""
    rig = make_rig()
    msg = unknown_message(rig)
    msg._type = "UNKNOWN"
    msg._header = mav.MAVLink_header(60000, srcSystem=GCS[0], srcComponent=GCS[1])
    assert rig.device.accepts(msg) is False
    assert rig.device.handle(msg) is False
    assert rig.device.counters == {"ignored": 1} and rig.device.heard == {}


def test_a_fresh_device(make_rig):
    """Before any setpoint: no fallback, no goal handed on, no failure flag once a ground
    station is heard (the servos healthy, no joint at a limit)."""
    rig = make_rig()
    device = rig.device
    assert device.fallback is False and device.last_goal_t is None
    rig.deliver(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    assert device.failure_flags() == 0


def test_the_retract_pose_is_the_configured_yaw_pitch_roll(make_rig):
    """docs/mavlink.md: RETRACT goes to ``retract_ypr_deg`` (intrinsic ZYX, like home): with
    (30, 45, 20)° the joint target of the ZYX chain is those angles (SciPy), and the flags in
    effect say RETRACT."""
    ypr = np.radians([30.0, 45.0, 20.0])
    rig = make_rig(MavlinkConfig(retract=tuple(ypr)))
    assert rig.device.command_attitude([NAN] * 4, mav.GIMBAL_DEVICE_FLAGS_RETRACT, [NAN] * 3)
    (call,) = rig.live.calls
    want = Rotation.from_euler("ZYX", ypr).as_euler("ZYX")
    np.testing.assert_allclose(call[1], want, atol=1e-9)
    assert rig.device.current_flags() & mav.GIMBAL_DEVICE_FLAGS_RETRACT


def test_the_locks_are_not_claimed_once_the_vehicle_attitude_is_stale(make_rig):
    """A yaw lock with a vehicle attitude: the flags in effect hold the lock. 1.5 s later,
    with no new attitude (``attitude_timeout_s`` 1 s) and before any tick: the lock is not
    claimed, the yaw is reported in the vehicle frame."""
    rig = make_rig()
    device = rig.device
    rig.deliver(autopilot_state([1.0, 0.0, 0.0, 0.0]))
    lock = mav.GIMBAL_DEVICE_FLAGS_YAW_LOCK | mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
    assert device.command_attitude([1.0, 0.0, 0.0, 0.0], lock, [NAN] * 3)
    assert device.current_flags() & mav.GIMBAL_DEVICE_FLAGS_YAW_LOCK
    rig.clock.sleep(1.5)
    flags = device.current_flags()
    assert not flags & mav.GIMBAL_DEVICE_FLAGS_YAW_LOCK
    assert flags & mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME


@pytest.mark.parametrize(
    "fault, flag",
    [
        (BusError("no reply"), mav.GIMBAL_DEVICE_ERROR_FLAGS_COMMS_ERROR),
        (ServoError("overload", servo_id=1), mav.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR),
        (GimbalError("loop stopped"), mav.GIMBAL_DEVICE_ERROR_FLAGS_SOFTWARE_ERROR),
    ],
)
def test_a_fault_adds_its_flag_to_the_limits_and_no_manager(make_rig, fault, flag):
    """A joint at its range's end, nobody heard: the failure flags are that joint's limit
    flag and NO_MANAGER; with a fault kept, its flag (bus: COMMS, servo: MOTOR, any other:
    SOFTWARE) is added to them, none taken away."""
    rig = make_rig()
    rig.live.joints = np.array([0.0, float(rig.geometry.lower[1]), 0.0])
    device = rig.device
    before = device.failure_flags()
    assert before & LIMITS and before & mav.GIMBAL_DEVICE_ERROR_FLAGS_NO_MANAGER
    device.fault = fault
    assert device.failure_flags() == before | flag


def test_a_loop_that_stopped_on_a_fault_is_a_software_error(make_rig):
    """Live control's state carrying a fault (the loop stopped) while the device has none of
    its own: SOFTWARE_ERROR is reported."""
    rig = make_rig()
    rig.deliver(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    rig.live.fault = "the loop stopped"
    assert rig.device.failure_flags() == mav.GIMBAL_DEVICE_ERROR_FLAGS_SOFTWARE_ERROR


def test_no_manager_is_reported_three_seconds_after_the_last_message(make_rig):
    """docs/mavlink.md: NO_MANAGER when no accepted system was heard for 3 s. Heard at 1 s:
    not at 2.5 s nor 3.9 s, yes at 4.5 s."""
    rig = make_rig()
    rig.clock.sleep(1.0)
    rig.deliver(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    seen = []
    for t in (2.5, 3.9, 4.5):
        rig.clock.sleep(t - rig.clock.now())
        seen.append(bool(rig.device.failure_flags() & mav.GIMBAL_DEVICE_ERROR_FLAGS_NO_MANAGER))
    assert seen == [False, False, True]


def test_the_status_gives_the_vehicles_heading_and_counts_time_from_the_start(make_rig):
    """A device started 5 s into the clock, a vehicle at heading 30°, pitch 20°, roll 10°
    (NED, intrinsic ZYX, SciPy): 2.5 s later its status has time_boot_ms 2500 and delta_yaw
    the heading, 30° (the vehicle's yaw in its Tait-Bryan angles)."""
    rig = make_rig()
    rig.clock.sleep(5.0)
    device = GimbalDevice(
        rig.live,
        rig.geometry,
        MavlinkConfig(),
        servo_ids=rig.device.servo_ids,
        home=Quaternion.identity(),
        clock=rig.clock,
        send=rig.wire.send,
    )
    rig.clock.sleep(2.0)
    x, y, z, w = Rotation.from_euler("ZYX", [30, 20, 10], degrees=True).as_quat()
    device.handle(rig.wire.to_device(autopilot_state([w, x, y, z])))
    rig.clock.sleep(0.5)
    status = device.status()
    assert status.time_boot_ms == 2500
    assert status.delta_yaw == pytest.approx(math.radians(30.0), abs=1e-6)


def test_neutral_after_a_lock_in_fallback_ends_the_fallback(make_rig):
    """A yaw lock without a vehicle attitude (fallback on), then NEUTRAL: the fallback is off
    (NEUTRAL needs no vehicle attitude) and the flags in effect say NEUTRAL."""
    rig = make_rig()
    device = rig.device
    lock = mav.GIMBAL_DEVICE_FLAGS_YAW_LOCK | mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
    assert device.command_attitude([1.0, 0.0, 0.0, 0.0], lock, [NAN] * 3)
    assert device.fallback is True
    assert device.command_attitude([NAN] * 4, mav.GIMBAL_DEVICE_FLAGS_NEUTRAL, [NAN] * 3)
    assert device.fallback is False
    assert device.current_flags() & mav.GIMBAL_DEVICE_FLAGS_NEUTRAL


def test_with_a_primary_in_control_others_setpoints_are_counted_and_its_acks_carry_no_holder(
    make_rig,
):
    """docs/mavlink.md: with the built-in manager and a primary in control (QGroundControl,
    255/190), another system's GIMBAL_DEVICE_SET_ATTITUDE is dropped and counted
    ``not_in_control`` (twice: 2) and moves nothing; the primary's own accepted command is
    ACKed with result_param2 0 (the holder is named only in TEMPORARILY_REJECTED)."""
    rig = make_rig(MavlinkConfig(manager=True, accept_system_ids=(1, 255)))
    qgc = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    configure = mav.MAVLink_command_long_message(
        1, 154, mav.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, 0, 255, 190, -1, -1, 0, 0, 0
    )
    rig.deliver(configure, mav_from=qgc)
    assert rig.device.manager.primary == (255, 190)
    setpoint = mav.MAVLink_gimbal_device_set_attitude_message(
        1, 154, mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME, [1.0, 0.0, 0.0, 0.0], NAN, NAN, NAN
    )
    for _ in range(2):
        rig.deliver(setpoint)  # from the rig's ground station, 1/190: not in control
    assert rig.device.counters["not_in_control"] == 2 and rig.live.calls == []
    rig.deliver(request(STATUS_ID), mav_from=qgc)
    ack = rig.wire.of_type("COMMAND_ACK")[-1]
    assert (ack.command, ack.result, ack.result_param2) == (
        mav.MAV_CMD_REQUEST_MESSAGE,
        mav.MAV_RESULT_ACCEPTED,
        0,
    )
