"""Edges of the packet codec and the servo map that the mutation run found untested.

Truth is the e-Manual's framing written out by hand (as in test_receive_side: header, LEN
after stuffing, CRC-16/UMTS bitwise; Protocol 1.0 ``FF FF ID LEN ERR PARAM CHKSUM``) and the
joint ranges of config/sim.toml through docs/conventions.md's tick formula.
"""

import dataclasses
import math
import struct
import tomllib
from pathlib import Path

import numpy as np
import pytest
from dynamixel_sdk import Protocol2PacketHandler
from dynamixel_sdk.robotis_def import COMM_RX_CORRUPT, COMM_RX_WAITING, COMM_SUCCESS

from gimbalctl.dynamixel import packets as P
from gimbalctl.errors import InputError, LimitError, PlanError
from gimbalctl.formats.config import parse_config
from gimbalctl.servo_map import ServoMap

ROOT = Path(__file__).resolve().parents[3]


def crc_bitwise(data: bytes) -> int:
    """CRC-16/UMTS by the stock SDK (its table-driven code, not ours; test_packets checks it
    against the definition, poly 0x8005, MSB first, init 0)."""
    return int(Protocol2PacketHandler().updateCRC(0, list(data), len(data)))


def frame2(servo_id: int, body: bytes) -> bytes:
    """A Protocol 2.0 packet around ``body`` (INST..PARAM, already stuffed), CRC by hand."""
    length = len(body) + 2
    pkt = b"\xff\xff\xfd\x00" + bytes((servo_id, length & 0xFF, length >> 8)) + body
    crc = crc_bitwise(pkt)
    return pkt + bytes((crc & 0xFF, crc >> 8))


def status1(servo_id: int, error: int, params: bytes) -> bytes:
    body = bytes((servo_id, len(params) + 2, error)) + params
    return b"\xff\xff" + body + bytes((~sum(body) & 0xFF,))


# --- parse_status: what a reply must be ---------------------------------------------------------


@pytest.mark.parametrize("n", range(0, 11))
def test_a_fragment_shorter_than_the_smallest_status_waits(n):
    full = frame2(1, b"\x55\x00")  # 11 bytes: the smallest status packet
    assert P.parse_status(bytearray(full[:n])) == (COMM_RX_WAITING, 0, None, None, b"")


def test_the_smallest_status_parses():
    full = frame2(1, b"\x55\x00")
    assert P.parse_status(bytearray(full)) == (COMM_SUCCESS, 11, 1, 0, b"")


def test_our_own_request_echoed_back_is_not_a_status():
    # half-duplex adapters can echo the request: a valid packet, but an instruction
    ping = frame2(1, b"\x01")
    assert ping == bytes.fromhex("FF FF FD 00 01 03 00 01 19 4E")  # e-Manual Ping
    read = frame2(1, b"\x02\x84\x00\x04\x00")
    for pkt in (read, frame2(1, b"\x03\x74\x00\x00\x02\x00\x00")):
        assert P.parse_status(bytearray(pkt)) == (COMM_RX_CORRUPT, 0, 1, None, b"")


@pytest.mark.parametrize("length", [0, 1, 2, 3])
def test_a_length_too_small_for_a_status_is_corrupt(length):
    pkt = b"\xff\xff\xfd\x00\x01" + bytes((length, 0)) + b"\x55\x00\x00\x00\x00"
    assert P.parse_status(bytearray(pkt)) == (COMM_RX_CORRUPT, 0, 1, None, b"")


def test_a_long_status_with_a_high_length_byte_parses():
    params = bytes(range(256)) + bytes(44)  # 300 bytes: LEN = 304 = 0x0130
    pkt = frame2(5, b"\x55\x00" + params)
    assert pkt[5:7] == b"\x30\x01"
    assert P.parse_status(bytearray(pkt)) == (COMM_SUCCESS, len(pkt), 5, 0, params)


def test_the_largest_packet_parses_and_one_byte_more_is_corrupt():
    biggest = frame2(5, b"\x55\x00" + bytes(P.MAX_PACKET - 11))
    assert len(biggest) == P.MAX_PACKET
    assert P.parse_status(bytearray(biggest))[0] == COMM_SUCCESS
    too_big = frame2(5, b"\x55\x00" + bytes(P.MAX_PACKET - 10))
    assert P.parse_status(bytearray(too_big)) == (COMM_RX_CORRUPT, 0, 5, None, b"")


def test_a_bad_crc_is_corrupt_and_skips_the_packet():
    pkt = bytearray(frame2(1, b"\x55\x00\x01\x02"))
    pkt[-1] ^= 0xFF
    assert P.parse_status(pkt) == (COMM_RX_CORRUPT, len(pkt), 1, None, b"")


def test_an_incomplete_status_waits_at_its_header():
    pkt = b"\x00\x00" + frame2(1, b"\x55\x00\x01\x02\x03\x04")
    assert P.parse_status(bytearray(pkt[:-1])) == (COMM_RX_WAITING, 2, 1, None, b"")


# --- SyncRead: lengths and the servo it names ---------------------------------------------------


def test_reply_lengths_are_the_emanual_packet_sizes():
    # status = header 4 + ID + LEN 2 + INST + ERR + data + CRC 2 = 11 + data
    assert P.SyncRead(132, [(4, True)], [1, 2], fast=False).reply_length == 2 * 15
    assert P.SyncRead(144, [(2, False), (1, False)], [1, 2, 3], fast=False).reply_length == 42
    # Fast: header 4 + ID + LEN 2 + INST + per servo (ERR ID data CRC)
    assert P.SyncRead(132, [(4, True)], [3, 7, 4], fast=True).reply_length == 8 + 3 * 8


def test_nothing_received_names_the_first_servo():
    for fast in (False, True):
        reader = P.SyncRead(132, [(4, True)], [4, 5, 6], fast=fast)
        assert reader.parse(bytearray())[:2] == (COMM_RX_WAITING, 4)


def fast_reply(ids, values):
    body = bytearray()
    pkt = bytearray(b"\xff\xff\xfd\x00\xfe\x00\x00\x55")
    for sid, v in zip(ids, values, strict=True):
        body = bytes((0, sid)) + struct.pack("<i", v)
        pkt += body
        crc = crc_bitwise(bytes(pkt))
        pkt += bytes((crc & 0xFF, crc >> 8))
    length = len(pkt) - 7
    pkt[5:7] = bytes((length & 0xFF, length >> 8))
    # recompute every cumulative CRC now that LEN is known
    out = bytearray(pkt[:8])
    for k in range(len(ids)):
        out += pkt[8 + 8 * k : 14 + 8 * k]
        crc = crc_bitwise(bytes(out))
        out += bytes((crc & 0xFF, crc >> 8))
    return bytes(out)


@pytest.mark.parametrize("garbage", [b"", b"\x00\x13\xff"])
def test_a_truncated_fast_reply_names_the_servo_whose_segment_is_missing(garbage):
    ids = [3, 7, 4, 9]
    reply = garbage + fast_reply(ids, [10, 20, 30, 40])
    reader = P.SyncRead(132, [(4, True)], ids, fast=True)
    head = len(garbage) + 8
    for whole, named in ((0, 3), (1, 7), (2, 4), (3, 9)):
        for extra in (0, 5):  # exactly `whole` segments, and part of the next
            cut = head + 8 * whole + extra
            assert reader.parse(bytearray(reply[:cut]))[:2] == (COMM_RX_WAITING, named)
    assert reader.parse(bytearray(reply))[:3] == (COMM_SUCCESS, None, [(10,), (20,), (30,), (40,)])


def test_a_fast_reply_longer_than_255_bytes_parses():
    ids = list(range(1, 41))  # LEN = 1 + 40 * 8 = 321: the high byte is 1
    values = [1000 + i for i in ids]
    reply = fast_reply(ids, values)
    assert reply[6] == 1
    code, _, got, errors = P.SyncRead(132, [(4, True)], ids, fast=True).parse(bytearray(reply))
    assert code == COMM_SUCCESS and got == [(v,) for v in values] and errors == [0] * 40


# --- Protocol 1.0 status ------------------------------------------------------------------------


@pytest.mark.parametrize("prefix", [b"", b"\xff", b"\xff\xff", b"\x00\x12", b"\x12\xff"])
def test_protocol1_status_after_extra_ffs_or_garbage_parses(prefix):
    status = status1(3, 0, b"\x00\x02")
    assert P.parse_status1(bytearray(prefix + status), 3, 2) == (COMM_SUCCESS, 0, b"\x00\x02")


def test_protocol1_status_whose_data_is_ff_ff_parses():
    status = status1(3, 0, b"\xff\xff")  # a value of 65535: a second FF FF inside the packet
    assert P.parse_status1(bytearray(status), 3, 2) == (COMM_SUCCESS, 0, b"\xff\xff")


def test_sync_read_keeps_its_address():
    assert P.SyncRead(132, [(4, True)], [1], fast=True).address == 132


def test_protocol1_status_waits_until_complete():
    status = status1(3, 0, b"\x00\x02")
    for n in range(len(status)):
        assert P.parse_status1(bytearray(status[:n]), 3, 2)[0] == COMM_RX_WAITING, n
    # a longer status (LEN 6) is waited for past the first 6 bytes
    long = status1(3, 0, b"\x01\x02\x03\x04")
    assert P.parse_status1(bytearray(long[:-1]), 3, 4)[0] == COMM_RX_WAITING
    assert P.parse_status1(bytearray(long), 3, 4) == (COMM_SUCCESS, 0, b"\x01\x02\x03\x04")


def test_protocol1_status_of_another_servo_or_length_is_corrupt():
    status = status1(3, 0, b"\x00\x02")
    assert P.parse_status1(bytearray(status), 4, 2)[0] == COMM_RX_CORRUPT
    assert P.parse_status1(bytearray(status), 3, 4)[0] == COMM_RX_CORRUPT
    assert P.parse_status1(bytearray(b"\xff\xff\x03\x01\x00\xfb"), 3, 2)[0] == COMM_RX_CORRUPT


# --- the servo map refuses ticks outside the joint's own range ---------------------------------


def sim_map():
    data = tomllib.loads((ROOT / "config" / "sim.toml").read_text())
    return ServoMap.from_joints(parse_config(data, source="sim.toml", env={}).joints)


@pytest.mark.parametrize(
    ("k", "name", "limit"),
    [(0, "yaw", 170), (1, "pitch", 100), (0, "yaw", -170), (1, "pitch", -100)],
)
def test_an_angle_past_the_joint_range_but_inside_the_servo_is_refused(k, name, limit):
    servo_map = sim_map()
    angles = np.zeros(3)
    angles[k] = math.radians(limit + math.copysign(1.0, limit))  # a tick the XM430 has
    assert 0 <= 2048 + angles[k] * 4096 / (2 * math.pi) <= 4095
    with pytest.raises(LimitError, match=rf"{name}") as info:
        servo_map.to_ticks(angles)
    assert info.value.joint == name
    angles[k] = math.radians(limit)
    assert servo_map.to_ticks(angles)[k] == round(2048 + math.radians(limit) * 4096 / (2 * math.pi))


# --- Trajectory.check: non-finite samples and repeated times -----------------------------------


def test_check_names_the_first_non_finite_sample_and_a_repeated_time(geom_sim):
    from scipy.spatial.transform import Rotation

    from gimbalctl.planning.trajectory import Trajectory

    n = 6
    t = np.arange(n) / 100.0
    joints = np.zeros((n, 3))
    quats = Rotation.from_euler("ZYX", joints).as_quat()
    vel = np.zeros((n, 3))
    wp = np.zeros(n, dtype=int)
    bad = joints.copy()
    bad[3, 1] = np.nan
    bad[5, 0] = np.inf
    with pytest.raises(PlanError, match=r"Trajectory\.joints: sample 3 is not finite"):
        Trajectory(geom_sim, t, quats, bad, vel, wp).check()
    same = t.copy()
    same[4] = same[3]
    with pytest.raises(PlanError, match="times not increasing at sample 4"):
        Trajectory(geom_sim, same, quats, joints, vel, wp).check()


@pytest.fixture
def geom_sim():
    from gimbalctl.gimbal import geometry_from_config

    data = tomllib.loads((ROOT / "config" / "sim.toml").read_text())
    return geometry_from_config(parse_config(data, source="sim.toml", env={}))


# --- the servo map's tick ranges: reversed and asymmetric, the servo's ends, slip rings ---------


def sim_joints(**yaw):
    """config/sim.toml's joints, the yaw joint's keys replaced by ``yaw`` (validated config)."""
    data = tomllib.loads((ROOT / "config" / "sim.toml").read_text())
    data["joint"][0].update(yaw)
    return parse_config(data, source="sim.toml", env={}).joints


def test_a_reversed_asymmetric_range_maps_by_the_design_formula():
    # tick = zero_tick + direction * angle * 4096 / 360 (XM430, degrees): -1 reverses the ends
    servo_map = ServoMap.from_joints(sim_joints(min_deg=-30.0, max_deg=90.0, direction=-1))
    ends = sorted(round(2048 - a * 4096 / 360) for a in (-30.0, 90.0))
    assert [servo_map.tick_min[0], servo_map.tick_max[0]] == ends == [1024, 2389]


def test_a_range_onto_the_servos_own_end_ticks_is_accepted():
    top = 2047 * 360 / 4096  # 179.91 deg: tick 4095 exactly
    servo_map = ServoMap.from_joints(sim_joints(min_deg=-180.0, max_deg=top))
    assert [servo_map.tick_min[0], servo_map.tick_max[0]] == [0, 4095]


def test_a_continuous_joint_spans_the_extended_position_range():
    servo_map = ServoMap.from_joints(sim_joints(continuous=True))
    # e-Manual, XM430 Extended Position Control Mode: -1,048,575 ~ 1,048,575 (±256 rev)
    assert [servo_map.tick_min[0], servo_map.tick_max[0]] == [-1_048_575, 1_048_575]
    assert servo_map.to_ticks([math.radians(3 * 360.0), 0, 0])[0] == 2048 + 3 * 4096


def assert_yaw_refused(match, **changes):
    """ServoMap.from_joints of sim.toml's joints with the yaw joint's fields ``changes`` (built
    in code, past the config's checks) raises LimitError matching ``match``, naming yaw."""
    yaw = dataclasses.replace(sim_joints()[0], **changes)
    with pytest.raises(LimitError, match=match) as info:
        ServoMap.from_joints([yaw, *sim_joints()[1:]])
    assert info.value.joint == "yaw"


@pytest.mark.parametrize(
    ("zero_tick", "ticks"), [(3000, r"\[1066, 4934\]"), (1000, r"\[-934, 2934\]")]
)
def test_a_joint_built_past_its_servos_ticks_on_one_side_is_refused(zero_tick, ticks):
    # the config refuses this already; joints built in code meet the servo map's own check
    assert_yaw_refused(
        rf"angle range \[-170\.0, 170\.0\] deg maps to ticks {ticks}, outside "
        rf"XM430-W350's \[0, 4095\] \(zero_tick {zero_tick}\)",
        zero_tick=zero_tick,
    )


def test_a_continuous_joint_on_a_servo_without_extended_position_is_refused():
    assert_yaw_refused(
        r"continuous = true needs a servo with Extended Position Mode \(X series\); "
        r"AX-12A has none",
        model="AX-12A",
        zero_tick=512,
        continuous=True,
    )


# --- the write side's bounds (e-Manual: Protocol 2.0 IDs 0..252, 253 reserved, 254 broadcast;
# --- Protocol 1.0 IDs 0..253; LEN is 2 bytes little-endian; the SDK's 1024-byte packet) ----------

PING, WRITE = 0x01, 0x03  # instruction codes (e-Manual)


@pytest.mark.parametrize("servo_id", [0, 1, 252, 254])
def test_protocol2_ids_that_may_be_addressed(servo_id):
    assert P.instruction_packet(servo_id, PING)[4] == servo_id


@pytest.mark.parametrize("servo_id", [-1, 253, 255])
def test_protocol2_ids_that_may_not(servo_id):
    with pytest.raises(
        InputError, match=rf"servo ID must be 0\.\.252 or 254 \(broadcast\), got {servo_id}"
    ):
        P.instruction_packet(servo_id, PING)


@pytest.mark.parametrize("servo_id", [0, 253, 254])
def test_protocol1_ids_that_may_be_addressed(servo_id):
    assert P.instruction_packet1(servo_id, PING)[2] == servo_id


@pytest.mark.parametrize("servo_id", [-1, 255])
def test_protocol1_ids_that_may_not(servo_id):
    with pytest.raises(
        InputError, match=rf"servo ID must be 0\.\.253 or 254 \(broadcast\), got {servo_id}"
    ):
        P.instruction_packet1(servo_id, PING)


def test_a_length_past_255_has_its_high_byte():
    pkt = P.instruction_packet(1, WRITE, bytes(300))  # INST + 300 params + CRC = 303
    assert (pkt[5], pkt[6]) == (303 & 0xFF, 303 >> 8) == (0x2F, 1)
    assert len(pkt) == 7 + 303


def test_the_largest_instruction_packets_and_one_byte_more():
    assert len(P.instruction_packet(1, WRITE, bytes(1014))) == 1024
    with pytest.raises(InputError, match=r"instruction packet of 1025 bytes exceeds 1024"):
        P.instruction_packet(1, WRITE, bytes(1015))
    assert len(P.instruction_packet1(1, WRITE, bytes(244))) == 250
    with pytest.raises(InputError, match=r"Protocol 1\.0 packet of 251 bytes exceeds 250"):
        P.instruction_packet1(1, WRITE, bytes(245))


def test_sync_write_ids_are_checked():
    with pytest.raises(InputError, match=r"at least one servo ID is needed"):
        P.SyncWrite(116, 4, [])
    assert P.SyncWrite(116, 4, [252]).ids == (252,)
    with pytest.raises(InputError, match=r"servo ID must be 0\.\.252, got 253"):
        P.SyncWrite(116, 4, [253])
    assert P.SyncWrite1(30, 2, [253]).ids == (253,)
    with pytest.raises(InputError, match=r"servo ID must be 0\.\.253, got 254"):
        P.SyncWrite1(30, 2, [254])


@pytest.mark.parametrize(
    ("size", "signed", "lo", "hi"),
    [
        (1, False, 0, 255),
        (2, False, 0, 65535),
        (4, False, 0, 2**32 - 1),
        (2, True, -(2**15), 2**15 - 1),
        (4, True, -(2**31), 2**31 - 1),
    ],
)
def test_sync_write_values_fit_their_item_to_the_last_value(size, signed, lo, hi):
    write = P.SyncWrite(116, size, [1, 2], signed=signed)
    pkt = write.build([lo, hi])
    fmt = "<" + {1: "b", 2: "h", 4: "i"}[size] if signed else "<" + {1: "B", 2: "H", 4: "I"}[size]
    data = pkt[12:-2]  # after header, ID, LEN, INST, address and size; before the CRC
    assert (data[0], struct.unpack(fmt, data[1 : 1 + size])[0]) == (1, lo)
    assert struct.unpack(fmt, data[2 + size : 2 + 2 * size])[0] == hi
    for bad in (lo - 1, hi + 1):
        with pytest.raises(
            InputError,
            match=rf"value {bad} for servo ID (1|2) does not fit a {size}-byte item "
            rf"\[{lo}, {hi}\] at address 116",
        ):
            write.build([bad, 0] if bad < lo else [0, bad])


def test_protocol1_sync_write_sizes_counts_and_values():
    with pytest.raises(InputError, match=r"Protocol 1\.0 item size must be 1 or 2 bytes, got 4"):
        P.SyncWrite1(30, 4, [1])
    write = P.SyncWrite1(30, 2, [1, 200])  # ID 200: an unsigned byte
    pkt = write.build([1023, 0])
    # FF FF FE LEN 83 30 2 | 1 FF 03 | C8 00 00 | checksum
    assert pkt[2:7] == bytes((0xFE, 4 + 2 * 3, 0x83, 30, 2))
    assert pkt[7:13] == bytes((1, 0xFF, 0x03, 200, 0, 0))
    assert pkt[-1] == ~sum(pkt[2:-1]) & 0xFF
    with pytest.raises(InputError, match=r"expected 2 values for IDs \[1, 200\], got 1"):
        write.build([5])
    with pytest.raises(
        InputError, match=r"values \[70000, 1\] do not fit a 2-byte unsigned item at address 30"
    ):
        write.build([70000, 1])
    assert P.SyncWrite1(25, 1, [3]).build([1])[7:9] == bytes((3, 1))


def test_a_sync_write_to_many_servos_has_its_length_high_byte():
    ids = list(range(60))  # LEN = INST + address 2 + size 2 + 60 * (ID + 4 bytes) + CRC 2 = 307
    pkt = P.SyncWrite(116, 4, ids, signed=True).build([1] * 60)
    assert (pkt[5], pkt[6]) == (307 & 0xFF, 307 >> 8) == (0x33, 1)
    assert len(pkt) == 7 + 307
    assert int.from_bytes(pkt[-2:], "little") == crc_bitwise(pkt[:-2])
