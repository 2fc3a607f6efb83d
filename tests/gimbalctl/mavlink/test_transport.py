"""The device on a real UDP link of 127.0.0.1 (fake live control, virtual clock): discovery,
10,000 fuzzed frames and datagrams, MAVLink 2 signing.

Every wait is bounded (``select`` with a timeout, never a sleep); the device side is polled
with a zero timeout, since a datagram sent on loopback is queued before ``sendto`` returns.
"""

import math
import random
import socket

import pytest
from pymavlink.dialects.v20 import common as mav

from gimbalctl.errors import InputError, PortInUseError
from gimbalctl.mavlink import MavlinkLink

from .conftest import KEY, linked, pump

NAN = math.nan


def request_info(gcs):
    gcs.send(mav.MAVLink_command_long_message(1, 154, 512, 0, 283, 0, 0, 0, 0, 0, 0))


def test_discovery_over_udp(make_rig, udp_gcs):
    rig = make_rig()
    link, port = linked(rig)
    try:
        gcs = udp_gcs(port)
        gcs.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))  # udpin learns our address
        pump(rig, link, 0.05)
        beats = [m for m in gcs.receive(1.5) if m.get_type() == "HEARTBEAT"]
        assert beats and beats[0].type == mav.MAV_TYPE_GIMBAL
        request_info(gcs)
        pump(rig, link, 0.02)
        gcs.receive(1.0)
        assert gcs.of_type("GIMBAL_DEVICE_INFORMATION")[0].vendor_name == "gimbalctl"
    finally:
        link.close()


def valid_frames(rng):
    """A stream of well-formed messages from system 1 (and some from others), with wild values."""
    wild = [NAN, math.inf, -math.inf, 1e38, -1e38, 0.0, 1.0, -1.0, 1e-40, 0.5]
    while True:
        pick = rng.randrange(5)
        v = lambda: rng.choice(wild) if rng.random() < 0.5 else rng.uniform(-4, 4)  # noqa: E731
        if pick == 0:
            yield mav.MAVLink_gimbal_device_set_attitude_message(
                rng.choice([0, 1, 2]),
                rng.choice([0, 154, 1]),
                rng.randrange(1 << 16),
                [v(), v(), v(), v()],
                v(),
                v(),
                v(),
            )
        elif pick == 1:
            yield mav.MAVLink_command_long_message(
                1,
                154,
                rng.choice([510, 511, 512, 205, rng.randrange(1 << 16)]),
                0,
                v(),
                v(),
                v(),
                v(),
                v(),
                v(),
                v(),
            )
        elif pick == 2:
            yield mav.MAVLink_autopilot_state_for_gimbal_device_message(
                1, 154, 0, [v(), v(), v(), v()], 0, v(), v(), v(), 0, v(), 0, 0, v()
            )
        elif pick == 3:
            yield mav.MAVLink_command_int_message(
                1,
                154,
                0,
                rng.choice([511, 512, 1000]),
                0,
                0,
                v(),
                v(),
                v(),
                v(),
                rng.randrange(-(1 << 31), 1 << 31),
                0,
                v(),
            )
        else:
            yield mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)


def test_ten_thousand_fuzzed_frames_no_crash_still_answering(make_rig, udp_gcs):
    rig = make_rig()
    link, port = linked(rig)
    rng = random.Random(1212)
    try:
        gcs = udp_gcs(port)
        frames = valid_frames(rng)
        kinds = {"valid": 0, "mutated": 0, "truncated": 0, "random": 0}
        for i in range(10_000):
            buf = next(frames).pack(gcs.mav)
            gcs.mav.seq = (gcs.mav.seq + 1) % 256
            kind = rng.choice(list(kinds))
            if kind == "mutated":
                data = bytearray(buf)
                for _ in range(rng.randint(1, 4)):
                    data[rng.randrange(len(data))] = rng.randrange(256)
                buf = bytes(data)
            elif kind == "truncated":
                buf = buf[: rng.randrange(1, len(buf))]
            elif kind == "random":
                buf = bytes(rng.randrange(256) for _ in range(rng.randint(1, 300)))
            kinds[kind] += 1
            gcs.send_raw(buf)
            if i % 20 == 0:
                pump(rig, link, 0.01)
        pump(rig, link, 0.05)
        gcs.receive(0.5)
        gcs.received.clear()
        request_info(gcs)  # still answering
        pump(rig, link, 0.02)
        gcs.receive(1.0)
        assert gcs.of_type("GIMBAL_DEVICE_INFORMATION")
        counters = rig.device.counters
        assert counters["bad_data"] > 1000 and counters["handled"] > 1000, counters
        assert link.parser_errors == 0
        for _, joints in (c for c in rig.live.calls if c[0] == "set_joint_target"):
            assert all(
                lo - 1e-9 <= j <= hi + 1e-9
                for j, lo, hi in zip(joints, rig.geometry.lower, rig.geometry.upper, strict=True)
            )
    finally:
        link.close()


def test_with_signing_unsigned_setpoints_move_nothing(make_rig, udp_gcs):
    rig = make_rig()
    link, port = linked(rig, key=KEY)
    try:
        unsigned = udp_gcs(port)
        wrong = udp_gcs(port, key=bytes(32 * [7]))
        stale = udp_gcs(port, key=KEY, timestamp=1)  # the right key, a timestamp from 2015
        setpoint = mav.MAVLink_gimbal_device_set_attitude_message(
            1, 154, 32, [0.92388, 0.0, 0.0, 0.38268], NAN, NAN, NAN
        )  # 45° right
        unsigned.send(setpoint)
        wrong.send(setpoint)
        stale.send(setpoint)  # a replay: refused by the timestamp rule
        pump(rig, link, 0.05)
        assert rig.live.calls == []
        assert rig.device.counters["bad_data"] == 3  # dropped by the parser: BAD_DATA
        assert link.mav.signing.badsig_count == 2  # the wrong key's and the replay
        signed = udp_gcs(port, key=KEY)
        signed.send(setpoint)
        pump(rig, link, 0.05)
        assert [c[0] for c in rig.live.calls] == ["set_joint_target"]
        out = signed.receive(1.0)
        assert out and all(m.get_signed() for m in out)
        assert signed.mav.signing.goodsig_count == len(out)
    finally:
        link.close()


def test_a_bad_url_is_refused_before_anything_moves():
    with pytest.raises(InputError, match="--url 'foo:bar'"):
        MavlinkLink("foo:bar", system_id=1, component_id=154)
    with pytest.raises(InputError, match=r"udpin:127\.0\.0\.1.*host:port"):
        MavlinkLink("udpin:127.0.0.1", system_id=1, component_id=154)


def test_a_busy_address_is_reported():
    holder = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        with pytest.raises(PortInUseError, match=f"tcpin:127.0.0.1:{port}.*in use"):
            MavlinkLink(f"tcpin:127.0.0.1:{port}", system_id=1, component_id=154)
    finally:
        holder.close()


def test_no_other_socket_can_share_a_udpin_port():
    """pymavlink binds udpin with SO_REUSEADDR, which would let another local socket bind the
    same port and take our datagrams (and a second device start silently); cleared after bind."""
    link = MavlinkLink("udpin:127.0.0.1:0", system_id=1, component_id=154)
    port = link.conn.port.getsockname()[1]
    thief = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        thief.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        with pytest.raises(OSError, match="in use"):
            thief.bind(("127.0.0.1", port))
        with pytest.raises(PortInUseError, match="in use"):
            MavlinkLink(f"udpin:127.0.0.1:{port}", system_id=1, component_id=154)
    finally:
        thief.close()
        link.close()
