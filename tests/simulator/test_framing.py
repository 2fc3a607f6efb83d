"""Framing edge cases: stuffing both ways, header resync, byte-to-byte timeout, odd lengths."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from simulator import framing
from simulator.checksum import crc16, crc16_bytewise


@settings(max_examples=200, deadline=None)
@given(body=st.binary(max_size=64).map(lambda b: b.replace(b"\xfd", b"\xfd\xff\xff\xfd")))
def test_stuffing_round_trip(body):
    stuffed = framing.stuff(body)
    assert framing.unstuff(stuffed) == body
    # after stuffing, every FF FF FD is followed by the FD the receiver removes
    i = stuffed.find(b"\xff\xff\xfd")
    while i >= 0:
        assert stuffed[i + 3:i + 4] == b"\xfd"
        i = stuffed.find(b"\xff\xff\xfd", i + 4)


@settings(max_examples=100, deadline=None)
@given(data=st.binary(max_size=300), crc=st.integers(0, 0xFFFF))
def test_two_byte_crc_equals_the_bytewise_algorithm(data, crc):
    assert crc16(data, crc) == crc16_bytewise(data, crc)


def test_stuffed_instruction_is_parsed_and_destuffed():
    params = bytes([20, 0, 0xFF, 0xFF, 0xFD, 0xFF])  # write FF FF FD FF to address 20
    pkt = framing.instruction2(1, 0x03, params)
    assert b"\xff\xff\xfd\xfd" in pkt and pkt[5] == len(params) + 4  # one stuffing byte
    (got,) = framing.Parser2().feed(pkt, 0.0, 0.0)
    assert got == framing.Packet(1, 0x03, params, True)


def test_garbage_and_false_headers_before_a_packet():
    ping = framing.instruction2(1, 0x01)
    junk = b"\x00\xff\xff\xfd\x01\xff\xff\xfd\x00\x01\xff\xff\x12"  # bad reserved, bogus LEN
    packets = framing.Parser2().feed(junk + ping, 0.0, 0.0)
    assert packets[-1] == framing.Packet(1, 0x01, b"", True)


def test_a_packet_split_across_writes_is_reassembled():
    pkt = framing.instruction2(2, 0x02, bytes([132, 0, 4, 0]))
    p = framing.Parser2()
    assert p.feed(pkt[:5], 0.0, 0.0) == []
    assert p.feed(pkt[5:], 0.0005, 0.0006) == [framing.Packet(2, 0x02, bytes([132, 0, 4, 0]),
                                                             True)]


def test_byte_to_byte_timeout_abandons_the_partial_packet():
    pkt = framing.instruction2(2, 0x02, bytes([132, 0, 4, 0]))
    p = framing.Parser2()
    assert p.feed(pkt[:5], 0.0, 0.0) == []
    assert p.feed(pkt[5:], 0.002, 0.002) == []  # 2 ms gap > 1.5 ms: the rest is no packet
    assert p.feed(pkt, 0.003, 0.003) == [framing.Packet(2, 0x02, bytes([132, 0, 4, 0]), True)]
    p1 = framing.Parser1()
    ping1 = framing.instruction1(1, 0x01)
    assert p1.feed(ping1[:3], 0.0, 0.0) == []
    assert p1.feed(ping1[3:], 0.05, 0.05) == [framing.Packet(1, 0x01, b"", True)]  # < 100 ms


def test_bad_crc_is_flagged_for_a_crc_error_reply():
    pkt = bytearray(framing.instruction2(3, 0x01))
    pkt[-1] ^= 0x01
    assert framing.Parser2().feed(bytes(pkt), 0.0, 0.0) == [framing.Packet(3, 0x01, b"", False)]


def test_fast_read_with_impossible_lengths_is_not_answered(bus):
    for length in (0, 0xFFFF):
        params = bytes([132, 0, length & 0xFF, length >> 8, 1, 2])
        assert bus.exchange(framing.instruction2(0xFE, 0x8A, params)) == b""
    ok = bus.exchange(framing.instruction2(0xFE, 0x8A, bytes([132, 0, 4, 0, 1, 2])))
    assert len(ok) == 8 + 2 * 8
