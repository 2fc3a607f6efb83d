"""The e-Manual's packet examples reproduced byte for byte (Protocol 2.0 and 1.0).

Source: ROBOTIS e-Manual, docs/en/dxl/protocol2.md (examples use XM430-W210, model 1030,
firmware 38; Fast Sync/Bulk Read examples XC330-T288) and docs/en/dxl/protocol1.md (RX-64).
The simulator's bytes must equal the manual's, including every CRC and checksum.
"""

from __future__ import annotations

import pytest

import simulator
from simulator import framing
from simulator.checksum import checksum1, crc16


def h(text: str) -> bytes:
    return bytes.fromhex(text.replace("0x", "").replace(",", " "))


OK_STATUS_ID1 = h("FF FF FD 00 01 04 00 55 00 A1 0C")


def w210_bus(ids=(1,), firmware=38, **kw) -> simulator.SimulatedBus:
    bus = simulator.SimulatedBus({i: "XM430-W210" for i in ids}, **kw)
    for i in ids:
        bus.servo(i).poke(6, 1, firmware)
    return bus


def test_crc_check_value():
    assert crc16(b"123456789") == 0xFEE8


@pytest.mark.parametrize("packet", [
    "FF FF FD 00 01 03 00 01 19 4E",  # ping
    "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D",  # ping status
    "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15",  # read
    "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89",  # write
    "FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87",  # sync write
    "FF FF FD 00 FE 0A 00 8A 84 00 04 00 03 07 04 20 F2",  # fast sync read
])
def test_emanual_crcs(packet):
    pkt = h(packet)
    assert crc16(pkt[:-2]) == pkt[-2] | (pkt[-1] << 8)


def test_ping():
    bus = w210_bus()
    assert bus.exchange(h("FF FF FD 00 01 03 00 01 19 4E")) == h(
        "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")


def test_broadcast_ping_answers_in_id_order():
    bus = w210_bus(ids=(2, 1))
    assert bus.exchange(h("FF FF FD 00 FE 03 00 01 31 42")) == (
        h("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")
        + h("FF FF FD 00 02 07 00 55 00 06 04 26 6F 6D"))


def test_read_present_position():
    bus = w210_bus(positions={1: 166})
    assert bus.exchange(h("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15")) == h(
        "FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0")


def test_write_goal_position():
    bus = w210_bus()
    assert bus.exchange(h("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89")) == OK_STATUS_ID1
    assert bus.servo(1).item_value("Goal Position") == 512


def test_reg_write_then_action():
    bus = w210_bus()
    bus.servo(1).poke(44, 4, 330)
    reg = h("FF FF FD 00 01 09 00 04 68 00 C8 00 00 00 AE 8E")
    assert bus.exchange(reg) == OK_STATUS_ID1
    servo = bus.servo(1)
    assert servo.item_value("Registered Instruction") == 1
    assert servo.item_value("Goal Velocity") == 0
    assert bus.exchange(h("FF FF FD 00 01 03 00 05 02 CE")) == OK_STATUS_ID1
    assert servo.item_value("Goal Velocity") == 200
    assert servo.item_value("Registered Instruction") == 0


def test_factory_reset_keeps_id():
    bus = w210_bus()
    servo = bus.servo(1)
    servo.poke(9, 1, 0)  # Return Delay Time
    assert bus.exchange(h("FF FF FD 00 01 04 00 06 01 A1 E6")) == OK_STATUS_ID1
    assert servo.item_value("Return Delay Time") == 250
    assert servo.id == 1


def test_reboot():
    assert w210_bus().exchange(h("FF FF FD 00 01 03 00 08 2F 4E")) == OK_STATUS_ID1


def test_clear_multiturn():
    bus = w210_bus(positions={1: 3 * 4096 + 100})
    bus.servo(1).poke(11, 1, 4)  # extended position mode keeps multi-turn counts
    assert bus.servo(1).present_position == 3 * 4096 + 100
    assert bus.exchange(h("FF FF FD 00 01 08 00 10 01 44 58 4C 22 B1 DC")) == OK_STATUS_ID1
    assert bus.servo(1).present_position == 100


def test_sync_read():
    bus = w210_bus(ids=(1, 2), positions={1: 166, 2: 2079})
    assert bus.exchange(h("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA")) == (
        h("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0")
        + h("FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE"))


def test_sync_write_is_silent_and_applies():
    bus = w210_bus(ids=(1, 2))
    pkt = h("FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87")
    assert bus.exchange(pkt) == b""
    assert [bus.servo(i).item_value("Goal Position") for i in (1, 2)] == [150, 170]
    assert [(g.servo_id, g.position) for g in bus.recorder.goals] == [(1, 150), (2, 170)]


def test_bulk_read():
    bus = w210_bus(ids=(1, 2))
    bus.servo(1).voltage = 11.9
    bus.servo(2).temperature = 36
    assert bus.exchange(h("FF FF FD 00 FE 0D 00 92 01 90 00 02 00 02 92 00 01 00 1A 05")) == (
        h("FF FF FD 00 01 06 00 55 00 77 00 C3 69") + h("FF FF FD 00 02 05 00 55 00 24 8B A9"))


def test_bulk_write():
    bus = w210_bus(ids=(1, 2))
    bus.servo(1).poke(32, 2, 140)
    pkt = h("FF FF FD 00 FE 10 00 93 01 20 00 02 00 A0 00 02 1F 00 01 00 50 B7 68")
    assert bus.exchange(pkt) == b""
    assert bus.servo(1).item_value("Max Voltage Limit") == 160
    assert bus.servo(2).item_value("Temperature Limit") == 80


def test_fast_sync_read():
    bus = w210_bus(ids=(3, 7, 4), firmware=46, positions={3: 166, 7: 2079, 4: 1023})
    reply = bus.exchange(h("FF FF FD 00 FE 0A 00 8A 84 00 04 00 03 07 04 20 F2"))
    assert reply == h("FF FF FD 00 FE 19 00 55 00 03 A6 00 00 00 84 08"
                      " 00 07 1F 08 00 00 16 CA 00 04 FF 03 00 00 D1 9E")


def test_fast_bulk_read():
    """The manual's instruction CRC (20 F2) is a copy-paste error: it must be refused, the
    corrected packet (CRC DA 2D) answered with the manual's status bytes."""
    bus = w210_bus(ids=(3, 7, 4), firmware=46, positions={3: 166})
    bus.servo(7).poke(124, 2, 421)  # Present PWM
    bus.servo(4).temperature = 31
    body = "FF FF FD 00 FE 12 00 9A 03 84 00 04 00 07 7C 00 02 00 04 92 00 01 00"
    assert bus.exchange(h(body + " 20 F2")) == b""
    assert crc16(h(body)) == 0x2DDA
    assert bus.exchange(h(body + " DA 2D")) == h(
        "FF FF FD 00 FE 14 00 55 00 03 A6 00 00 00 67 A4 00 07 A5 01 24 74 00 04 1F D9 C1")


def test_fast_sync_read_needs_firmware_45():
    bus = w210_bus(ids=(3,), firmware=38, positions={3: 166})
    pkt = framing.instruction2(0xFE, 0x8A, h("84 00 04 00 03"))
    assert bus.exchange(pkt) == b""


# ---------------------------------------------------------------- Protocol 1.0 (AX-12A)
def ax_bus(ids=(1,), **kw) -> simulator.SimulatedBus:
    return simulator.SimulatedBus({i: "AX-12A" for i in ids}, protocol=1.0, **kw)


def test_p1_checksum_examples():
    for pkt in ("FF FF 01 02 01 FB", "FF FF 01 02 00 FC", "FF FF 01 04 02 2B 01 CC",
                "FF FF 01 03 00 20 DB", "FF FF FE 04 03 03 01 F6", "FF FF 01 05 04 1E F4 01 E2",
                "FF FF FE 02 05 FA", "FF FF 00 02 06 F7", "FF FF 00 02 00 FD",
                "FF FF FE 0E 83 1E 04 00 10 00 50 01 01 20 02 60 03 67",
                "FF FF FE 09 92 00 02 01 1E 02 02 24 1D", "FF FF 01 04 00 00 80 7A"):
        b = h(pkt)
        assert checksum1(b[2:-1]) == b[-1], pkt


def test_p1_ping():
    assert ax_bus().exchange(h("FF FF 01 02 01 FB")) == h("FF FF 01 02 00 FC")


def test_p1_read_temperature():
    bus = ax_bus()
    bus.servo(1).temperature = 32
    assert bus.exchange(h("FF FF 01 04 02 2B 01 CC")) == h("FF FF 01 03 00 20 DB")


def test_p1_broadcast_write_id():
    bus = ax_bus(ids=(5,))
    assert bus.exchange(h("FF FF FE 04 03 03 01 F6")) == b""
    assert [s.id for s in bus.servos] == [1]


def test_p1_reg_write_and_broadcast_action():
    bus = ax_bus()
    assert bus.exchange(h("FF FF 01 05 04 1E F4 01 E2")) == h("FF FF 01 02 00 FC")
    assert bus.servo(1).item_value("Registered") == 1
    assert bus.exchange(h("FF FF FE 02 05 FA")) == b""
    assert bus.servo(1).item_value("Goal Position") == 500
    assert bus.servo(1).item_value("Registered") == 0


def test_p1_factory_reset():
    bus = ax_bus(ids=(0,))
    assert bus.exchange(h("FF FF 00 02 06 F7")) == h("FF FF 00 02 00 FD")


def test_p1_sync_write():
    bus = ax_bus(ids=(0, 1))
    assert bus.exchange(h("FF FF FE 0E 83 1E 04 00 10 00 50 01 01 20 02 60 03 67")) == b""
    assert [bus.servo(0).item_value(n) for n in ("Goal Position", "Moving Speed")] == [
        0x010, 0x150]
    assert [bus.servo(1).item_value(n) for n in ("Goal Position", "Moving Speed")] == [
        0x220, 0x360]


def test_p1_bulk_read_answers_in_order():
    bus = ax_bus(ids=(1, 2), positions={2: 128})
    bus.exchange(framing.instruction1(1, 3, h("1E 80 00")))  # Goal Position 128
    reply = bus.exchange(h("FF FF FE 09 92 00 02 01 1E 02 02 24 1D"))
    assert reply == framing.status1(1, 0, h("80 00")) + framing.status1(2, 0, h("80 00"))
    assert reply[:7] == h("FF FF 01 04 00 80 00")
