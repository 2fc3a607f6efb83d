"""Extended Position Mode (Operating Mode 4, multi-turn) for continuous joints: the simulator
against the e-Manual's rules through the real dynamixel-sdk, the byte stuffing of positions
beyond one turn on the wire, the driver's configuration, and a 3-turn yaw tour.

e-Manual facts used (docs/dynamixel.md §3.1): in mode 4 Goal Position spans ±1,048,575
ticks and the Min/Max Position Limits are unused; Homing Offset (±1,044,479) counts in full
(in mode 3 only -1024..1024); Present Position is a signed 32-bit multi-turn count, reset into
one turn by a change to mode 3 and at reboot; stuffing adds FD after every FF FF FD.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from dynamixel_sdk import PacketHandler

import gimbalctl
import simulator
from gimbalctl.dynamixel.bus import DynamixelBus, ServoSpec
from gimbalctl.errors import InputError, LimitError
from gimbalctl.formats.config import parse_config
from gimbalctl.formats.tomlreader import read_toml
from gimbalctl.planning.waypoint import Waypoint
from gimbalctl.rotation.quaternion import Quaternion
from simulator.checksum import crc16

XM = "XM430-W350"
MODE, HOMING, MAX_LIM, MIN_LIM, TORQUE, GOAL, PRESENT = 11, 20, 48, 52, 64, 116, 132
TURN = 4096


class TappedPort(simulator.InProcessPort):
    """An InProcessPort that keeps every byte written and read (the wire, both ways)."""

    def __init__(self, bus: simulator.SimulatedBus) -> None:
        super().__init__(bus)
        self.tx: list[bytes] = []
        self.rx = bytearray()

    def writePort(self, packet):
        self.tx.append(bytes(packet))
        return super().writePort(packet)

    def readPort(self, length):
        data = super().readPort(length)
        self.rx += data
        return data


def sdk_bus(positions=None):
    sim = simulator.SimulatedBus({1: XM}, baudrate=1_000_000, positions=positions)
    port = simulator.InProcessPort(sim)
    assert port.openPort()
    return sim, port, PacketHandler(2.0)


def settle(sim, seconds=60.0):
    sim.clock.advance(seconds)


def signed(value):
    return struct.unpack("<i", struct.pack("<I", value))[0]


# --- the simulator, by the e-Manual, through the SDK ---------------------------------------------


def test_goal_beyond_one_turn_is_reached_and_read_back_multi_turn():
    sim, port, ph = sdk_bus()
    assert ph.write1ByteTxRx(port, 1, MODE, 4) == (0, 0)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (0, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL, 3 * TURN + 100) == (0, 0)
    settle(sim)
    value, result, error = ph.read4ByteTxRx(port, 1, PRESENT)
    assert (result, error, signed(value)) == (0, 0, 3 * TURN + 100)


def test_position_limits_do_not_apply_in_mode_4_but_do_in_mode_3():
    _sim, port, ph = sdk_bus()
    ph.write4ByteTxRx(port, 1, MAX_LIM, 3000)
    ph.write4ByteTxRx(port, 1, MIN_LIM, 1000)
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    assert ph.write4ByteTxRx(port, 1, GOAL, 5000) == (0, 6)  # mode 3: Data Limit Error
    ph.write1ByteTxRx(port, 1, TORQUE, 0)
    ph.write1ByteTxRx(port, 1, MODE, 4)
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    assert ph.write4ByteTxRx(port, 1, GOAL, 5000) == (0, 0)
    # ±1,048,575 is the mode's range: one tick more is a Data Range Error
    assert ph.write4ByteTxRx(port, 1, GOAL, 1_048_576) == (0, 4)


def test_homing_offset_counts_in_full_in_mode_4_and_is_ignored_past_1024_in_mode_3():
    _sim, port, ph = sdk_bus(positions={1: 2048})
    ph.write4ByteTxRx(port, 1, HOMING, 10 * TURN)
    value, _, _ = ph.read4ByteTxRx(port, 1, PRESENT)
    assert signed(value) == 2048  # mode 3: an offset outside -1024..1024 is ignored
    ph.write1ByteTxRx(port, 1, MODE, 4)
    value, _, _ = ph.read4ByteTxRx(port, 1, PRESENT)
    assert signed(value) == 2048 + 10 * TURN


def test_multi_turn_count_kept_by_torque_on_lost_at_reboot_and_by_mode_3():
    sim, port, ph = sdk_bus()
    ph.write1ByteTxRx(port, 1, MODE, 4)
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    ph.write4ByteTxRx(port, 1, GOAL, 2 * TURN + 500)
    settle(sim)
    ph.write1ByteTxRx(port, 1, TORQUE, 0)
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    assert signed(ph.read4ByteTxRx(port, 1, PRESENT)[0]) == 2 * TURN + 500
    assert ph.reboot(port, 1) == (0, 0)
    settle(sim, 1.0)
    assert sim.servo(1).item_value("Operating Mode") == 4  # EEPROM survives
    assert signed(ph.read4ByteTxRx(port, 1, PRESENT)[0]) == 500
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    ph.write4ByteTxRx(port, 1, GOAL, -TURN - 7)
    settle(sim)
    assert signed(ph.read4ByteTxRx(port, 1, PRESENT)[0]) == -TURN - 7
    ph.write1ByteTxRx(port, 1, TORQUE, 0)
    ph.write1ByteTxRx(port, 1, MODE, 3)
    assert signed(ph.read4ByteTxRx(port, 1, PRESENT)[0]) == (-TURN - 7) % TURN


# --- byte stuffing of multi-turn positions on the wire ---------------------------------------


def packet(servo_id: int, body: bytes) -> bytes:
    """A Protocol 2.0 packet from the e-Manual's rules: header, ID, LEN, stuffed body, CRC."""
    stuffed = body.replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")
    head = b"\xff\xff\xfd\x00" + bytes([servo_id]) + struct.pack("<H", len(stuffed) + 2)
    return head + stuffed + struct.pack("<H", crc16(head + stuffed))


def test_a_goal_of_minus_131073_ticks_is_stuffed_on_the_wire_and_read_back_stuffed():
    # -131073 = 0xFFFDFFFF: little-endian FF FF FD FF holds the header pattern
    goal = -131073
    assert struct.pack("<i", goal) == b"\xff\xff\xfd\xff"
    sim = simulator.SimulatedBus({1: XM}, baudrate=1_000_000, positions={1: 2048})
    port = TappedPort(sim)
    with DynamixelBus(port, [ServoSpec(1, XM, multi_turn=True)], latency_ms=1) as dxl:
        port.tx.clear()
        dxl.write(1, "goal_position", goal)
        expected = packet(1, b"\x03" + struct.pack("<H", GOAL) + struct.pack("<i", goal))
        assert port.tx == [expected]
        assert b"\xff\xff\xfd\xfd\xff" in expected
        assert sim.servo(1).item_value("Goal Position") == goal  # the servo de-stuffed it
        settle(sim, 60.0)
        port.rx.clear()
        assert dxl.read(1, "present_position") == goal
        status = packet(1, b"\x55\x00" + struct.pack("<i", goal))
        assert bytes(port.rx) == status
        assert dxl.read_positions().tolist() == [goal]


# --- the driver ----------------------------------------------------------------------------------


def test_connect_sets_extended_position_mode_and_leaves_the_limits_alone():
    sim = simulator.SimulatedBus({1: XM, 2: XM}, baudrate=1_000_000)
    specs = [ServoSpec(1, XM, multi_turn=True), ServoSpec(2, XM, 1000, 3000)]
    with DynamixelBus(simulator.InProcessPort(sim), specs, latency_ms=1) as dxl:
        assert dxl.report.written[1] == ["operating_mode 3 -> 4"]
        assert sim.servo(1).item_value("Operating Mode") == 4
        assert sim.servo(2).item_value("Operating Mode") == 3
        assert (
            sim.servo(1).item_value("Min Position Limit"),
            sim.servo(1).item_value("Max Position Limit"),
        ) == (0, 4095)
        dxl.write_goals([5 * TURN, 2048])
        settle(sim)
        assert dxl.read_positions().tolist() == [5 * TURN, 2048]
        with pytest.raises(LimitError, match=r"goal tick 1048576 for servo ID 1 outside"):
            dxl.write_goals([1_048_576, 2048])


def test_multi_turn_refused_for_a_servo_without_extended_position_mode():
    with pytest.raises(InputError, match=r"servo ID 4: AX-12A has no Extended Position Mode"):
        ServoSpec(4, "AX-12A", multi_turn=True)
    with pytest.raises(InputError, match=r"tick limits \[-2000000, 0\] must satisfy"):
        ServoSpec(1, XM, -2_000_000, 0, multi_turn=True)


# --- a slip-ring yaw on the simulated gimbal --------------------------------------------------


@pytest.fixture
def slip_ring_gimbal():
    data = read_toml(gimbalctl.formats.config.default_config_path())
    data["joint"][0]["continuous"] = True
    config = parse_config(data, source="slip-ring")
    with gimbalctl.open(config, clock=simulator.VirtualClock()) as g:
        yield g


def test_three_turn_yaw_tour_goes_round_without_a_goal_jumping_a_turn(slip_ring_gimbal):
    g = slip_ring_gimbal
    yaw = g.simulator.servo(1)
    assert yaw.item_value("Operating Mode") == 4
    seen: list[int] = []
    stops = [
        Waypoint(Quaternion.from_euler("ZYX", [a, 0, 0], degrees=True))
        for a in range(120, 3 * 360 + 1, 120)
    ]
    g.follow(stops, on_step=lambda _k, _t, ticks: seen.append(int(ticks[0])), step_ticks=True)
    goals = np.array([p for sid, p in g.simulated_goals() if sid == 1])
    assert goals[0] >= 2048 and goals[-1] == 2048 + 3 * TURN
    step = np.diff(goals)
    assert np.all(step >= 0)  # always forward: the shortest way to each stop
    # the biggest step is one control period at full speed (180 deg/s at 100 Hz = 20 ticks)
    assert step.max() <= round(np.radians(180) / 100 * TURN / (2 * np.pi)) + 1
    present = np.array(seen)
    assert present.max() > 2048 + 2 * TURN + TURN // 2  # multi-turn present positions
    assert abs(yaw.present_position - (2048 + 3 * TURN)) <= 1
    np.testing.assert_allclose(g.joints()[0], 6 * np.pi, atol=np.radians(0.5))


def test_look_at_behind_the_camera_after_turns_takes_the_shortest_way(slip_ring_gimbal):
    g = slip_ring_gimbal
    g.follow(
        [
            Waypoint(Quaternion.from_euler("ZYX", [a, 0, 0], degrees=True))
            for a in (120, 240, 360, 480, 600, 720, 750)
        ]
    )
    start = g.joints()[0]
    np.testing.assert_allclose(start, np.radians(750), atol=np.radians(0.5))
    # a point 150 deg round from where the camera looks (bearing 30 deg): behind it
    bearing = np.radians(-120.0)
    g.look_at([np.cos(bearing), np.sin(bearing), 0.0])
    candidates = bearing + 2 * np.pi * np.arange(-4, 5)
    nearest = candidates[np.argmin(np.abs(candidates - start))]
    np.testing.assert_allclose(np.degrees(nearest), 600.0)  # 150 deg back, not 210 on
    np.testing.assert_allclose(g.joints()[0], nearest, atol=np.radians(0.5))
    assert g.simulator.servo(1).present_position > 2048 + TURN  # still beyond one turn
