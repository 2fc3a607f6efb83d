"""Signing and telemetry, attacked from outside on UDP 127.0.0.1 (fake live control, virtual
clock): the three ways in that worked before (issue 23), each refused now.

1. One frame with a junk signature and timestamp 2⁴⁸-1 on the ground station's stream must
   not lock that stream out (pymavlink records the timestamp before checking the signature).
2. A signed setpoint captured before a restart must not be accepted by the new process (the
   timestamps persist, :mod:`gimbalctl.mavlink.signing`).
3. A local socket that sends one datagram must not start receiving telemetry (udpin answers
   only peers that passed acceptance, signed when signing is on).

Truth: the MAVLink 2 signing rules (signature = first 6 bytes of SHA-256(key + frame), a
stream's timestamp must grow) through pymavlink's own signer, and the fake's record of what
moved. Every wait is bounded (select with a timeout).
"""

import json
import math
import socket
import struct
import time

from pymavlink.dialects.v20 import common as mav

from gimbalctl.mavlink.signing import RESERVE, signing_timestamp

from .conftest import KEY, linked, pump

NAN = math.nan
SETPOINT = mav.MAVLink_gimbal_device_set_attitude_message(
    1, 154, 32, [0.92388, 0.0, 0.0, 0.38268], NAN, NAN, NAN
)  # 45° right


def moved(rig):
    return [c[0] for c in rig.live.calls if c[0] == "set_joint_target"]


def test_a_junk_signed_frame_with_the_last_timestamp_does_not_lock_the_stream(make_rig, udp_gcs):
    rig = make_rig()
    link, port = linked(rig, key=KEY)
    try:
        gcs = udp_gcs(port, key=KEY)  # link id 0, system 1, component 190
        forger = mav.MAVLink(None, srcSystem=1, srcComponent=190)
        forger.signing.secret_key = bytes(32 * [9])  # not the key
        forger.signing.sign_outgoing = True
        forger.signing.timestamp = 2**48 - 1
        gcs.send_raw(SETPOINT.pack(forger))
        pump(rig, link, 0.05)
        assert moved(rig) == [] and rig.device.counters["bad_data"] == 1
        gcs.send(SETPOINT)  # the real ground station, on the same stream
        pump(rig, link, 0.05)
        assert moved(rig) == ["set_joint_target"]
    finally:
        link.close()


def test_a_setpoint_captured_before_a_restart_is_refused_after_it(make_rig, udp_gcs, tmp_path):
    state = tmp_path / "gimbal.key.timestamps"
    rig = make_rig()
    link, port = linked(rig, key=KEY, state=state)
    gcs = udp_gcs(port, key=KEY)
    captured = SETPOINT.pack(gcs.mav)  # what an eavesdropper records
    gcs.mav.seq += 1
    gcs.send_raw(captured)
    pump(rig, link, 0.05)
    assert moved(rig) == ["set_joint_target"]
    sent_ts = link.mav.signing.timestamp
    link.close()  # the process ends (or crashes: the reservation was written before)
    saved = json.loads(state.read_text())
    assert saved["streams"]["0/1/190"] > struct.unpack("<Q", captured[-13 + 1 : -6] + b"\0\0")[0]
    again = make_rig()  # a new process: same config, same state file
    link2, port2 = linked(again, key=KEY, state=state)
    try:
        assert link2.mav.signing.timestamp > sent_ts  # our own timestamps never go back
        attacker = udp_gcs(port2)
        attacker.send_raw(captured)  # the replay, less than a minute later
        pump(again, link2, 0.05)
        assert moved(again) == [] and again.device.counters["bad_data"] == 1
        fresh = udp_gcs(port2, key=KEY, timestamp=signing_timestamp(time.time()) + RESERVE)
        fresh.send(SETPOINT)  # the ground station, a moment later on its own clock
        pump(again, link2, 0.05)
        assert moved(again) == ["set_joint_target"]
    finally:
        link2.close()


def test_the_state_file_is_written_atomically_and_rarely(make_rig, udp_gcs, tmp_path):
    state = tmp_path / "ts.json"
    rig = make_rig()
    link, port = linked(rig, key=KEY, state=state)
    try:
        gcs = udp_gcs(port, key=KEY)
        for _ in range(200):  # 200 signed frames, timestamps 1 apart: one reservation
            gcs.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
        pump(rig, link, 0.05)
        assert rig.device.counters["handled"] == 200
        assert link.state.writes <= 3
        assert sorted(p.name for p in tmp_path.iterdir()) == ["ts.json"]  # no temporaries
    finally:
        link.close()


def heard_anything(sock, seconds):
    sock.settimeout(seconds)
    try:
        sock.recvfrom(65536)
    except TimeoutError:
        return False
    return True


def test_one_datagram_from_any_local_socket_gets_no_telemetry(make_rig, udp_gcs):
    rig = make_rig()
    link, port = linked(rig, key=KEY)
    probes = []
    try:
        unsigned, foreign = udp_gcs(port), udp_gcs(port, system=42, key=KEY)
        unsigned.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
        foreign.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
        junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probes.append(junk)
        junk.sendto(b"\xfd hello", ("127.0.0.1", port))
        pump(rig, link, 2.1)  # heartbeats and 40 statuses fall due meanwhile
        assert not heard_anything(junk, 0.3)
        assert unsigned.receive(0.3) == [] and foreign.receive(0.3) == []
        friend = udp_gcs(port, key=KEY)
        friend.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
        pump(rig, link, 1.1)
        heard = friend.receive(1.0)
        assert heard and all(m.get_signed() for m in heard)
        assert list(link.peers) == [("127.0.0.1", friend.sock.getsockname()[1])]
    finally:
        for sock in probes:
            sock.close()
        link.close()


def test_an_unreadable_or_unwritable_state_file_is_refused_at_start(make_rig, tmp_path):
    import pytest

    from gimbalctl.errors import ConfigError, InputError

    bad = tmp_path / "ts.json"
    bad.write_text("{not json")
    with pytest.raises(ConfigError, match=r"signing_state_file .*ts\.json.*delete it"):
        linked(make_rig(), key=KEY, state=bad)
    with pytest.raises(InputError, match=r"signing_state_file .*cannot write"):
        linked(make_rig(), key=KEY, state=tmp_path / "no-such-folder" / "ts.json")
