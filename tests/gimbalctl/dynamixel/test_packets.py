"""Our Protocol 2.0 / 1.0 packets against the e-Manual's byte vectors and the real dynamixel-sdk."""

import random
import struct

import pytest
from dynamixel_sdk import GroupSyncRead, GroupSyncWrite, Protocol2PacketHandler
from dynamixel_sdk.robotis_def import COMM_RX_CORRUPT, COMM_RX_WAITING, COMM_SUCCESS
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalctl.dynamixel import packets as P
from gimbalctl.errors import InputError
from simulator import framing  # the simulator's codec, written from the e-Manual
from simulator.framing import status2


def hx(text: str) -> bytes:
    return bytes.fromhex(text.replace("0x", "").replace(",", " "))


def crc_bitwise(data: bytes) -> int:
    """CRC-16/UMTS written from its definition (poly 0x8005, MSB first, init 0)."""
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


# --- CRC -------------------------------------------------------------------------------------


def test_crc_check_value_of_crc16_umts():
    assert P.crc16(b"123456789") == 0xFEE8


@settings(max_examples=200)
@given(st.binary(max_size=64), st.binary(max_size=16))
def test_crc_matches_definition_sdk_and_chains(data, more):
    sdk = Protocol2PacketHandler()
    assert P.crc16(data) == crc_bitwise(data) == sdk.updateCRC(0, list(data), len(data))
    assert P.crc16(more, P.crc16(data)) == P.crc16(data + more)


def test_crc_table_matches_the_sdk_table():
    sdk = Protocol2PacketHandler()
    assert len(P.CRC_TABLE) == 256
    for i in range(256):
        # crc16 of the single byte i from state 0 is table[i] (index (0 >> 8) ^ i).
        assert P.CRC_TABLE[i] == sdk.updateCRC(0, [i], 1)


# --- e-Manual instruction vectors ------------------------------------------------------------


def test_ping_instruction_matches_emanual():
    assert P.instruction_packet(1, P.INST_PING) == hx("FF FF FD 00 01 03 00 01 19 4E")
    assert P.instruction_packet(0xFE, P.INST_PING) == hx("FF FF FD 00 FE 03 00 01 31 42")


def test_read_and_write_instructions_match_emanual():
    read = P.instruction_packet(1, P.INST_READ, struct.pack("<HH", 132, 4))
    assert read == hx("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15")
    write = P.instruction_packet(1, P.INST_WRITE, struct.pack("<Hi", 116, 512))
    assert write == hx("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89")


def test_sync_write_matches_emanual_and_sdk_capture():
    two = P.SyncWrite(116, 4, [1, 2], signed=True)
    assert two.build([150, 170]) == hx(
        "FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87"
    )
    three = P.SyncWrite(116, 4, [1, 2, 3], signed=True)
    # Captured from dynamixel-sdk 4.1.0 (docs/dynamixel.md §4.1).
    assert three.build([1001, 1002, 1003]) == hx(
        "ff ff fd 00 fe 16 00 83 74 00 04 00 01 e9 03 00 00 02 ea 03 00 00 03 eb 03 00 00 5f 29"
    )


def test_sync_read_requests_match_emanual():
    plain = P.SyncRead(132, [(4, True)], [1, 2], fast=False)
    assert plain.request == hx("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA")
    fast = P.SyncRead(132, [(4, True)], [3, 7, 4], fast=True)
    assert fast.request == hx("FF FF FD 00 FE 0A 00 8A 84 00 04 00 03 07 04 20 F2")


# --- e-Manual status vectors -----------------------------------------------------------------

EMANUAL_FAST_REPLY = hx(
    "FF FF FD 00 FE 19 00 55 00 03 A6 00 00 00 84 08"
    " 00 07 1F 08 00 00 16 CA"
    " 00 04 FF 03 00 00 D1 9E"
)
EMANUAL_SYNC_REPLIES = hx(
    "FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0 FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE"
)


def test_fast_sync_read_reply_from_emanual_parses():
    reader = P.SyncRead(132, [(4, True)], [3, 7, 4], fast=True)
    assert reader.reply_length == len(EMANUAL_FAST_REPLY) == 32
    code, bad, values, errors = reader.parse(bytearray(EMANUAL_FAST_REPLY))
    assert (code, bad) == (COMM_SUCCESS, None)
    assert values == [(166,), (2079,), (1023,)]
    assert errors == [0, 0, 0]


def test_fast_sync_read_segment_crcs_are_cumulative():
    # Each segment's CRC is the CRC of the whole packet up to that segment (e-Manual example).
    assert P.crc16(EMANUAL_FAST_REPLY[:14]) == 0x0884
    assert P.crc16(EMANUAL_FAST_REPLY[:22]) == 0xCA16


def test_sync_read_replies_from_emanual_parse():
    reader = P.SyncRead(132, [(4, True)], [1, 2], fast=False)
    code, _, values, errors = reader.parse(bytearray(EMANUAL_SYNC_REPLIES))
    assert (code, values, errors) == (COMM_SUCCESS, [(166,), (2079,)], [0, 0])


def test_ping_status_from_emanual_parses():
    status = hx("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")
    code, end, sid, error, params = P.parse_status(bytearray(status))
    assert (code, end, sid, error) == (COMM_SUCCESS, len(status), 1, 0)
    assert struct.unpack("<HB", params) == (1030, 38)


def test_bulk_read_status_with_two_fields_parses_as_voltage_and_temperature():
    # e-Manual Bulk Read example: ID 1 voltage 119 (2 bytes); used here as a plain status.
    status = hx("FF FF FD 00 01 06 00 55 00 77 00 C3 69")
    code, _, sid, error, params = P.parse_status(bytearray(status))
    assert (code, sid, error, struct.unpack("<H", params)) == (COMM_SUCCESS, 1, 0, (119,))


# --- robustness ------------------------------------------------------------------------------


def test_truncated_fast_reply_waits_and_names_first_missing_segment():
    reader = P.SyncRead(132, [(4, True)], [3, 7, 4], fast=True)
    code, bad, _, _ = reader.parse(bytearray(EMANUAL_FAST_REPLY[:20]))
    assert (code, bad) == (COMM_RX_WAITING, 7)


@pytest.mark.parametrize("index", [9, 12, 20, 27, 31])
def test_any_flipped_byte_in_fast_reply_is_detected(index):
    reader = P.SyncRead(132, [(4, True)], [3, 7, 4], fast=True)
    bad = bytearray(EMANUAL_FAST_REPLY)
    bad[index] ^= 0x10
    assert reader.parse(bad)[0] == COMM_RX_CORRUPT


def test_garbage_before_the_reply_is_skipped():
    reader = P.SyncRead(132, [(4, True)], [1, 2], fast=False)
    code, _, values, _ = reader.parse(bytearray(b"\x00\xff\x12" + EMANUAL_SYNC_REPLIES))
    assert code == COMM_SUCCESS and values == [(166,), (2079,)]


def test_replies_out_of_instruction_order_are_corrupt_naming_the_expected_id():
    reader = P.SyncRead(132, [(4, True)], [2, 1], fast=False)
    code, bad, _, _ = reader.parse(bytearray(EMANUAL_SYNC_REPLIES))
    assert (code, bad) == (COMM_RX_CORRUPT, 2)


def test_error_status_without_data_is_kept_with_its_error_byte():
    # A servo answering Access Error (7) with no params: the SDK's IndexError case (B3).
    err_only = status2(1, 7)
    ok = hx("FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE")
    reader = P.SyncRead(132, [(4, True)], [1, 2], fast=False)
    code, _, values, errors = reader.parse(bytearray(err_only + ok))
    assert code == COMM_SUCCESS
    assert values == [None, (2079,)] and errors == [7, 0]


def test_alert_bit_survives_in_the_error_byte():
    reply = bytearray(EMANUAL_FAST_REPLY)
    reply[16] = 0x80  # ID 7's ERR
    crc = P.crc16(reply[:-2])
    reply[-2:] = bytes((crc & 0xFF, crc >> 8))
    reader = P.SyncRead(132, [(4, True)], [3, 7, 4], fast=True)
    code, _, _, errors = reader.parse(reply)
    assert code == COMM_SUCCESS and errors == [0, 0x80, 0]


def test_negative_positions_are_sign_converted():
    data = struct.pack("<i", -5)
    status = status2(1, 0, data)
    reader = P.SyncRead(132, [(4, True)], [1], fast=False)
    assert reader.parse(bytearray(status))[2] == [(-5,)]


# --- byte stuffing ---------------------------------------------------------------------------


def test_stuffing_inserts_fd_after_each_header_pattern():
    assert P.stuff(b"\x03\xff\xff\xfd\x01") == b"\x03\xff\xff\xfd\xfd\x01"
    assert P.unstuff(b"\xff\xff\xfd\xfd\xff\xff\xfd\xfd") == b"\xff\xff\xfd\xff\xff\xfd"


def test_two_reserved_runs_unstuff_whole_unlike_the_sdk_bug_b2():
    raw = bytes.fromhex("ff ff fd ff fd fd")
    assert P.unstuff(P.stuff(raw)) == raw


@settings(max_examples=200)
@given(st.lists(st.sampled_from([0x00, 0xFD, 0xFF, 0x12]), max_size=40).map(bytes))
def test_stuffing_round_trips_and_leaves_no_false_header(body):
    stuffed = P.stuff(body)
    assert P.unstuff(stuffed) == body
    for i in range(len(stuffed) - 3):
        if stuffed[i : i + 3] == b"\xff\xff\xfd":
            assert stuffed[i + 3] == 0xFD


@settings(max_examples=100)
@given(st.lists(st.sampled_from([0x00, 0xFD, 0xFF, 0x05]), min_size=1, max_size=30).map(bytes))
def test_instruction_packet_equals_the_sdk_stuffed_packet(params):
    # The SDK's addStuffing returns the right packet (it is txPacket that ignores it, B1).
    sdk = Protocol2PacketHandler()
    pkt = [0xFF, 0xFF, 0xFD, 0x00, 1, 0, 0, P.INST_WRITE, *params]
    length = len(params) + 3
    pkt[5], pkt[6] = length & 0xFF, length >> 8
    stuffed = sdk.addStuffing([*pkt, 0, 0])
    total = (stuffed[5] | (stuffed[6] << 8)) + 7
    crc = sdk.updateCRC(0, stuffed, total - 2)
    expected = bytes(stuffed[: total - 2]) + bytes((crc & 0xFF, crc >> 8))
    assert P.instruction_packet(1, P.INST_WRITE, params) == expected


def test_sync_write_that_needs_stuffing_is_stuffed():
    writer = P.SyncWrite(116, 4, [1], signed=True)
    value = struct.unpack("<i", b"\xff\xff\xfd\xff")[0]  # -131073, extended-position range
    pkt = writer.build([value])
    # e-Manual: FD added after FF FF FD, LEN counted after stuffing (11 body bytes + CRC = 0x0D)
    head = hx("FF FF FD 00 FE 0D 00 83 74 00 04 00 01 ff ff fd fd ff")
    crc = crc_bitwise(head)
    assert pkt == head + bytes((crc & 0xFF, crc >> 8))
    assert b"\xff\xff\xfd\xfd" in pkt


# --- against the SDK's own group classes -----------------------------------------------------




@settings(max_examples=50)
@given(st.lists(st.integers(0, 4095), min_size=3, max_size=3))
def test_sync_write_equals_group_sync_write_bytes(capture_port, goals):
    port, ph = capture_port(), Protocol2PacketHandler()
    group = GroupSyncWrite(port, ph, 116, 4)
    for sid, goal in zip((1, 2, 3), goals, strict=True):
        group.addParam(sid, list(struct.pack("<I", goal)))
    group.txPacket()
    assert P.SyncWrite(116, 4, [1, 2, 3], signed=True).build(goals) == bytes(port.written)


@pytest.mark.parametrize("fast", [False, True])
def test_sync_read_request_equals_group_sync_read_bytes(capture_port, fast):
    port, ph = capture_port(), Protocol2PacketHandler()
    group = GroupSyncRead(port, ph, 132, 4)
    for sid in (1, 2, 3):
        group.addParam(sid)
    group.fastSyncReadTxPacket() if fast else group.txPacket()
    assert P.SyncRead(132, [(4, True)], [1, 2, 3], fast=fast).request == bytes(port.written)


# --- bad input -------------------------------------------------------------------------------


def test_sync_write_refuses_values_that_do_not_fit_naming_them():
    writer = P.SyncWrite(116, 4, [1, 2], signed=True)
    with pytest.raises(InputError, match=r"value 2\.5 for servo ID 2"):
        writer.build([1, 2.5])
    with pytest.raises(InputError, match="expected 2 values"):
        writer.build([1])
    small = P.SyncWrite(9, 1, [4])
    with pytest.raises(InputError, match="value 256 for servo ID 4"):
        small.build([256])


def test_bad_ids_are_refused():
    with pytest.raises(InputError, match="duplicate"):
        P.SyncRead(132, [(4, True)], [1, 1], fast=True)
    with pytest.raises(InputError, match="253"):
        P.instruction_packet(253, P.INST_PING)


# --- Protocol 1.0 ----------------------------------------------------------------------------


def test_protocol1_write_packet_matches_emanual():
    pkt = P.instruction_packet1(1, P.INST_WRITE, bytes((0x0C, 0x64, 0xAA)))
    assert pkt == hx("FF FF 01 05 03 0C 64 AA DC")


def test_protocol1_read_request_equals_the_sdk_bytes(capture_port):
    from dynamixel_sdk import Protocol1PacketHandler

    port, ph = capture_port(), Protocol1PacketHandler()
    ph.readTx(port, 3, 36, 2)
    assert P.read_request1(3, 36, 2) == bytes(port.written)


def test_protocol1_sync_write_equals_group_sync_write_bytes(capture_port):
    from dynamixel_sdk import Protocol1PacketHandler

    port, ph = capture_port(), Protocol1PacketHandler()
    group = GroupSyncWrite(port, ph, 30, 2)
    for sid, goal in ((1, 512), (2, 1023)):
        group.addParam(sid, list(struct.pack("<H", goal)))
    group.txPacket()
    assert P.SyncWrite1(30, 2, [1, 2]).build([512, 1023]) == bytes(port.written)


def test_protocol1_status_parses_and_checks_checksum():
    status = bytes((0xFF, 0xFF, 3, 4, 0x00, 0x00, 0x02)) + bytes((~(3 + 4 + 2) & 0xFF,))
    assert P.parse_status1(bytearray(status), 3, 2) == (COMM_SUCCESS, 0, b"\x00\x02")
    bad = bytearray(status)
    bad[-1] ^= 1
    assert P.parse_status1(bad, 3, 2)[0] == COMM_RX_CORRUPT
    assert P.parse_status1(bytearray(status[:5]), 3, 2)[0] == COMM_RX_WAITING
    ping_status = bytes.fromhex("FF FF 01 02 00 FC")  # e-Manual Protocol 1.0 ping status
    assert P.parse_status1(bytearray(ping_status), 1, 0) == (COMM_SUCCESS, 0, None)


def test_random_sync_replies_round_trip():
    rng = random.Random(5)
    ids = [1, 2, 3]
    vals = [rng.randrange(-(2**31), 2**31) for _ in ids]
    replies = b"".join(
        status2(i, 0, struct.pack("<i", v))
        for i, v in zip(ids, vals, strict=True)
    )
    code, _, values, _ = P.SyncRead(132, [(4, True)], ids, fast=False).parse(bytearray(replies))
    assert code == COMM_SUCCESS and [v[0] for v in values] == vals


def test_a_stale_packet_before_the_reply_is_skipped():
    stale_ping = hx("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")
    fast = P.SyncRead(132, [(4, True)], [3, 7, 4], fast=True)
    code, _, values, _ = fast.parse(bytearray(stale_ping + EMANUAL_FAST_REPLY))
    assert code == COMM_SUCCESS and values == [(166,), (2079,), (1023,)]
    plain = P.SyncRead(132, [(4, True)], [1, 2], fast=False)
    stray = status2(9, 0, b"\x01")  # not a listed ID
    code, _, values, _ = plain.parse(bytearray(stale_ping + stray + EMANUAL_SYNC_REPLIES))
    assert code == COMM_SUCCESS and values == [(166,), (2079,)]
    # Only the stale packets arrived: keep waiting for the real replies.
    assert plain.parse(bytearray(stale_ping + stray))[:2] == (COMM_RX_WAITING, 1)


@settings(max_examples=60)
@given(
    st.sampled_from([1, 2, 4]),
    st.lists(st.integers(0, 252), min_size=1, max_size=6, unique=True),
    st.data(),
)
def test_sync_write_of_any_size_and_ids_equals_the_sdk_bytes(capture_port, size, ids, data):
    values = [data.draw(st.integers(0, 2 ** (8 * size) - 1)) for _ in ids]
    port, ph = capture_port(), Protocol2PacketHandler()
    group = GroupSyncWrite(port, ph, 100, size)
    for sid, v in zip(ids, values, strict=True):
        group.addParam(sid, list(v.to_bytes(size, "little")))
    group.txPacket()
    sdk_bytes = bytes(port.written)
    ours = P.SyncWrite(100, size, ids).build(values)
    if b"\xff\xff\xfd" in sdk_bytes[7:-2]:
        # The SDK sends such a packet unstuffed (B1); ours is stuffed and self-consistent.
        assert framing.unstuff(ours[7:-2]) == sdk_bytes[7:-2]
        assert crc_bitwise(ours[:-2]) == int.from_bytes(ours[-2:], "little")
    else:
        assert ours == sdk_bytes
