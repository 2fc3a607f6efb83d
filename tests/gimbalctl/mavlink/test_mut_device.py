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

from pymavlink.dialects.v20 import common as mav

import simulator
from gimbalctl.errors import ServoError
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
    """Live control raising a ServoError at the first state asked for (no state has been
    read yet), a ground station heard: the status is the identity attitude at rest and its
    failure flags are exactly MOTOR_ERROR (no limit, no NO_MANAGER), the HEARTBEAT CRITICAL.
    Catches an initial state that is not None, failure flags not starting from 0, or a
    missing-attribute read of the state's fault."""
    rig = make_rig()
    rig.deliver(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    rig.live.raise_next = ServoError("overload", servo_id=2)
    status = rig.device.status()
    assert rig.device.fault is not None
    assert list(status.q) == [1.0, 0.0, 0.0, 0.0]
    assert [status.angular_velocity_x, status.angular_velocity_y, status.angular_velocity_z] == [
        0.0
    ] * 3
    assert status.failure_flags == mav.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR
    assert rig.device.heartbeat().system_status == mav.MAV_STATE_CRITICAL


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
