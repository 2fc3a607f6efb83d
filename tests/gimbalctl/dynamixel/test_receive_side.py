"""The receive side of the wire: stuffed status packets and Fast Sync Read segments with wrong IDs.

Truth is the e-Manual's packet rules written out here (header, LEN counted after stuffing,
an ``FD`` after every ``FF FF FD`` in INST..PARAM, CRC-16/UMTS over the stuffed packet, Fast
Sync Read segments ``ERR ID DATA CRC`` with cumulative CRCs, never stuffed), a reply captured
from the stock dynamixel-sdk talking to the simulator, and the simulator's own control table.
None of it uses ``gimbalctl.dynamixel.packets`` to build what it then checks.
"""

import struct

import pytest
from dynamixel_sdk import Protocol2PacketHandler
from dynamixel_sdk.robotis_def import COMM_RX_CORRUPT, COMM_SUCCESS
from hypothesis import given, settings
from hypothesis import strategies as st

import simulator
from gimbalctl.dynamixel import packets as P
from gimbalctl.errors import CorruptReplyError

XM = "XM430-W350"
OPERATING_MODE, HOMING_OFFSET, PRESENT_POSITION = 11, 20, 132  # XM430-W350 control table
EXTENDED_POSITION = 4
# -131073 ticks is FF FF FD FF little-endian: a header pattern inside the data
STUFFED_VALUE = -131073

# The stock SDK's read4ByteTxRx(port, 1, 132) against the simulator with servo 1 in Extended
# Position mode at -131073 ticks (Homing Offset -133121): the request the SDK sent, and the
# status the simulator answered (captured with dynamixel-sdk 4.x, this repository's simulator).
SDK_READ_REQUEST = bytes.fromhex("ff ff fd 00 01 07 00 02 84 00 04 00 1d 15")
CAPTURED_STUFFED_STATUS = bytes.fromhex("ff ff fd 00 01 09 00 55 00 ff ff fd fd ff da 9e")


def crc_bitwise(data: bytes) -> int:
    """CRC-16/UMTS by the stock SDK (its table-driven code, not ours; test_packets checks it
    against the definition, poly 0x8005, MSB first, init 0)."""
    return int(Protocol2PacketHandler().updateCRC(0, list(data), len(data)))


def stuff_rule(body: bytes) -> bytes:
    """e-Manual: add ``FD`` after each ``FF FF FD`` (scanning the unstuffed input)."""
    out, i = bytearray(), 0
    while i < len(body):
        if body[i : i + 3] == b"\xff\xff\xfd":
            out += b"\xff\xff\xfd\xfd"
            i += 3
        else:
            out.append(body[i])
            i += 1
    return bytes(out)


def status_by_hand(servo_id: int, error: int, params: bytes) -> bytes:
    """A Protocol 2.0 status packet from the e-Manual rule."""
    body = stuff_rule(bytes((0x55, error)) + params)
    length = len(body) + 2
    pkt = b"\xff\xff\xfd\x00" + bytes((servo_id, length & 0xFF, length >> 8)) + body
    crc = crc_bitwise(pkt)
    return pkt + bytes((crc & 0xFF, crc >> 8))


def fast_reply_by_hand(segments: list[tuple[int, int, bytes]]) -> bytes:
    """A Fast Sync Read reply: one packet, ID 0xFE, segments ``(error, id, data)``, each closed
    by the CRC of the whole packet up to it (e-Manual example), not stuffed."""
    seg_len = sum(4 + len(d) for _, _, d in segments)
    length = 1 + seg_len  # INST + segments (the last segment's CRC is the packet CRC)
    pkt = bytearray(b"\xff\xff\xfd\x00\xfe" + bytes((length & 0xFF, length >> 8, 0x55)))
    for error, sid, data in segments:
        pkt += bytes((error, sid)) + data
        crc = crc_bitwise(bytes(pkt))
        pkt += bytes((crc & 0xFF, crc >> 8))
    return bytes(pkt)


def le32(value: int) -> bytes:
    return struct.pack("<i", value)


# --- stuffed status packets --------------------------------------------------------------------


def test_the_hand_built_stuffed_status_is_what_the_simulator_answered_the_stock_sdk():
    assert status_by_hand(1, 0, le32(STUFFED_VALUE)) == CAPTURED_STUFFED_STATUS
    sim = simulator.SimulatedBus({1: XM})
    servo = sim.servo(1)
    servo.poke(OPERATING_MODE, 1, EXTENDED_POSITION)
    servo.poke(HOMING_OFFSET, 4, STUFFED_VALUE - servo.present_position)
    assert servo.present_position == STUFFED_VALUE
    assert sim.exchange(SDK_READ_REQUEST) == CAPTURED_STUFFED_STATUS


def test_parse_status_unstuffs_the_captured_reply():
    code, end, sid, error, params = P.parse_status(bytearray(CAPTURED_STUFFED_STATUS))
    assert (code, end, sid, error) == (COMM_SUCCESS, len(CAPTURED_STUFFED_STATUS), 1, 0)
    assert params == b"\xff\xff\xfd\xff"
    assert struct.unpack("<i", params) == (STUFFED_VALUE,)


def test_a_plain_sync_read_with_a_stuffed_reply_in_the_middle_completes():
    replies = b"".join(
        status_by_hand(sid, 0, le32(v)) for sid, v in ((1, 100), (2, STUFFED_VALUE), (3, -5))
    )
    reader = P.SyncRead(PRESENT_POSITION, [(4, True)], [1, 2, 3], fast=False)
    code, bad, values, errors = reader.parse(bytearray(replies))
    assert (code, bad) == (COMM_SUCCESS, None)
    assert values == [(100,), (STUFFED_VALUE,), (-5,)]
    assert errors == [0, 0, 0]


def test_two_stuffed_runs_in_one_status_come_out_whole():
    # voltage+temperature style two-field read whose 8 data bytes hold the pattern twice
    data = b"\xff\xff\xfd\xff\xff\xfd\x01\x02"
    pkt = status_by_hand(7, 0, data)
    assert pkt.count(b"\xff\xff\xfd\xfd") == 2
    reader = P.SyncRead(100, [(4, False), (4, False)], [7], fast=False)
    code, _, values, _ = reader.parse(bytearray(pkt))
    assert code == COMM_SUCCESS
    assert values == [struct.unpack("<II", data)]


pattern_bytes = st.lists(st.sampled_from([0x00, 0xFD, 0xFF, 0x12]), min_size=4, max_size=4)


@settings(max_examples=150, deadline=None)
@given(st.lists(pattern_bytes.map(bytes), min_size=1, max_size=4), st.integers(0, 0x7F))
def test_any_stuffed_sync_read_reply_parses_to_the_unstuffed_values(datas, error):
    ids = list(range(1, len(datas) + 1))
    replies = b"".join(status_by_hand(sid, error, d) for sid, d in zip(ids, datas, strict=True))
    reader = P.SyncRead(PRESENT_POSITION, [(4, True)], ids, fast=False)
    code, _, values, errors = reader.parse(bytearray(replies))
    assert code == COMM_SUCCESS
    assert values == [struct.unpack("<i", d) for d in datas]
    assert errors == [error] * len(ids)


# --- Fast Sync Read segments -------------------------------------------------------------------

EMANUAL_FAST_REPLY = bytes.fromhex(
    "FF FF FD 00 FE 19 00 55 00 03 A6 00 00 00 84 08"
    " 00 07 1F 08 00 00 16 CA"
    " 00 04 FF 03 00 00 D1 9E"
)


def test_the_fast_reply_builder_reproduces_the_emanual_example():
    built = fast_reply_by_hand([(0, 3, le32(166)), (0, 7, le32(2079)), (0, 4, le32(1023))])
    assert built == EMANUAL_FAST_REPLY


@pytest.mark.parametrize(
    ("reply_ids", "named"),
    [((3, 4, 7), 7), ((7, 3, 4), 3), ((3, 7, 9), 4), ((3, 3, 4), 7), ((0, 7, 4), 3)],
)
def test_a_segment_with_a_valid_crc_but_the_wrong_id_is_refused(reply_ids, named):
    values = (166, 2079, 1023)
    reply = fast_reply_by_hand(
        [(0, sid, le32(v)) for sid, v in zip(reply_ids, values, strict=True)]
    )
    reader = P.SyncRead(PRESENT_POSITION, [(4, True)], [3, 7, 4], fast=True)
    code, bad, got, _ = reader.parse(bytearray(reply))
    assert (code, bad) == (COMM_RX_CORRUPT, named)
    assert None in got  # nothing is handed out as a position for the wrong servo


@settings(max_examples=150, deadline=None)
@given(
    st.permutations([1, 2, 3]), st.lists(st.integers(-(2**31), 2**31 - 1), min_size=3, max_size=3)
)
def test_fast_replies_are_accepted_exactly_when_every_segment_id_is_right(order, values):
    reply = fast_reply_by_hand([(0, sid, le32(v)) for sid, v in zip(order, values, strict=True)])
    code, _, got, _ = P.SyncRead(PRESENT_POSITION, [(4, True)], [1, 2, 3], fast=True).parse(
        bytearray(reply)
    )
    if list(order) == [1, 2, 3]:
        assert (code, got) == (COMM_SUCCESS, [(v,) for v in values])
    else:
        assert code == COMM_RX_CORRUPT


# --- through the driver ------------------------------------------------------------------------


@pytest.mark.parametrize("fast", [False, True])
def test_the_driver_reads_a_position_whose_bytes_hold_the_header(make_bus, sim, fast):
    dxl = make_bus([(1, XM), (2, XM), (3, XM)], fast_sync_read=fast)
    dxl.connect()
    assert dxl.fast is fast
    servo = sim.servo(1)
    servo.poke(OPERATING_MODE, 1, EXTENDED_POSITION)
    servo.poke(HOMING_OFFSET, 4, STUFFED_VALUE - servo.present_position)
    truth = [sim.servo(i).present_position for i in (1, 2, 3)]
    assert truth[0] == STUFFED_VALUE
    assert dxl.read_positions().tolist() == truth


def swap_fast_segments(reply: bytes) -> bytes:
    """A Fast Sync Read reply of 3 x 4-byte segments with segments 1 and 2 swapped, CRCs valid."""
    segs = [reply[8 + 8 * k : 8 + 8 * k + 6] for k in range(3)]  # ERR ID DATA4 (CRC dropped)
    segs[0], segs[1] = segs[1], segs[0]
    return fast_reply_by_hand([(s[0], s[1], s[2:6]) for s in segs])


def test_the_driver_refuses_a_well_framed_fast_reply_with_swapped_segments(make_bus, sim):
    dxl = make_bus([(1, XM), (2, XM), (3, XM)], fast_sync_read=True)
    dxl.connect()
    dxl.write_goals([1500, 2048, 2600])
    sim.clock.advance(2.0)
    truth = [sim.servo(i).present_position for i in (1, 2, 3)]
    assert dxl.read_positions().tolist() == truth == [1500, 2048, 2600]
    receive = sim.receive

    def lying(data, t0, t1, baudrate=None):
        out = receive(data, t0, t1, baudrate)
        if data[7:8] == bytes((P.INST_FAST_SYNC_READ,)):
            out = [(t, swap_fast_segments(pkt)) for t, pkt in out]
        return out

    sim.receive = lying
    with pytest.raises(
        CorruptReplyError, match=r"servo ID 1: read Present Position .*incorrect status packet"
    ):
        dxl.read_positions()
