"""The EEPROM lock, probed in-process at every item below address 64 of an XM430-W350.

Truth is the e-Manual's control table, written out here (address, size, access) rather than
taken from the simulator or from ``gimbalctl.dynamixel.models``: EEPROM items (addresses 0..63)
can be written only while Torque Enable (64) is 0; with torque on a write is refused with the
Access Error (error field 7) and the item keeps its value. Read-only items always refuse. The
client is the stock dynamixel-sdk (``PacketHandler``), so neither the driver's packets nor its
error mapping is involved; one test then checks that the driver names the servo and the cause.
"""

import pytest
from dynamixel_sdk import PacketHandler
from dynamixel_sdk.robotis_def import COMM_SUCCESS

import simulator
from gimbalctl.errors import ServoError

XM = "XM430-W350"
TORQUE_ENABLE, LED = 64, 65
ACCESS_ERROR = 7  # Protocol 2.0 status error field (e-Manual)

# XM430-W350 control table, EEPROM area (e-Manual): address -> (size, access, name)
EEPROM_ITEMS = {
    0: (2, "R", "Model Number"),
    2: (4, "R", "Model Information"),
    6: (1, "R", "Firmware Version"),
    7: (1, "RW", "ID"),
    8: (1, "RW", "Baud Rate"),
    9: (1, "RW", "Return Delay Time"),
    10: (1, "RW", "Drive Mode"),
    11: (1, "RW", "Operating Mode"),
    12: (1, "RW", "Secondary(Shadow) ID"),
    13: (1, "RW", "Protocol Type"),
    20: (4, "RW", "Homing Offset"),
    24: (4, "RW", "Moving Threshold"),
    31: (1, "RW", "Temperature Limit"),
    32: (2, "RW", "Max Voltage Limit"),
    34: (2, "RW", "Min Voltage Limit"),
    36: (2, "RW", "PWM Limit"),
    38: (2, "RW", "Current Limit"),
    44: (4, "RW", "Velocity Limit"),
    48: (4, "RW", "Max Position Limit"),
    52: (4, "RW", "Min Position Limit"),
    60: (1, "RW", "Startup Configuration"),
    63: (1, "RW", "Shutdown"),
}
WRITABLE = [a for a, (_, access, _) in EEPROM_ITEMS.items() if access == "RW"]
READ_ONLY = [a for a, (_, access, _) in EEPROM_ITEMS.items() if access == "R"]


@pytest.fixture
def sdk():
    """(bus, port, packet handler): one XM430-W350, ID 1, the stock SDK on the in-process port."""
    bus = simulator.SimulatedBus({1: XM})
    port = simulator.InProcessPort(bus)
    assert port.openPort()
    return bus, port, PacketHandler(2.0)


def read(ph, port, addr):
    size = EEPROM_ITEMS[addr][0] if addr in EEPROM_ITEMS else 1
    fn = {1: ph.read1ByteTxRx, 2: ph.read2ByteTxRx, 4: ph.read4ByteTxRx}[size]
    value, result, error = fn(port, 1, addr)
    assert (result, error) == (COMM_SUCCESS, 0), (addr, result, error)
    return value


def write(ph, port, addr, value):
    size = EEPROM_ITEMS[addr][0] if addr in EEPROM_ITEMS else 1
    fn = {1: ph.write1ByteTxRx, 2: ph.write2ByteTxRx, 4: ph.write4ByteTxRx}[size]
    result, error = fn(port, 1, addr, value)
    assert result == COMM_SUCCESS, (addr, result)
    return error


def torque(ph, port, on):
    assert write(ph, port, TORQUE_ENABLE, int(on)) == 0
    assert read(ph, port, TORQUE_ENABLE) == int(on)


def test_the_table_below_64_is_the_emanual_one(sdk):
    bus, _, _ = sdk
    model = bus.servo(1).model
    below = {it.addr: (it.size, it.access) for it in model.items if it.addr < 64}
    assert below == {a: (size, access) for a, (size, access, _) in EEPROM_ITEMS.items()}


@pytest.mark.parametrize("addr", WRITABLE)
def test_with_torque_on_every_eeprom_item_refuses_a_write_and_keeps_its_value(sdk, addr):
    _, port, ph = sdk
    before = read(ph, port, addr)
    torque(ph, port, True)
    assert write(ph, port, addr, before) == ACCESS_ERROR  # even its own value
    assert read(ph, port, addr) == before
    torque(ph, port, False)
    assert write(ph, port, addr, before) == 0  # the same write passes once torque is off
    assert read(ph, port, addr) == before


@pytest.mark.parametrize(
    ("addr", "value"),
    [
        (9, 0),
        (10, 1),
        (11, 4),
        (20, -100),
        (24, 20),
        (31, 70),
        (36, 500),
        (44, 150),
        (48, 3000),
        (52, 1000),
        (60, 1),
        (63, 20),
    ],
)
def test_with_torque_off_an_eeprom_item_takes_a_new_value_and_with_torque_on_not(sdk, addr, value):
    _, port, ph = sdk
    size = EEPROM_ITEMS[addr][0]
    raw = value & ((1 << (8 * size)) - 1)
    before = read(ph, port, addr)
    assert before != raw
    torque(ph, port, True)
    assert write(ph, port, addr, raw) == ACCESS_ERROR
    assert read(ph, port, addr) == before
    torque(ph, port, False)
    assert write(ph, port, addr, raw) == 0
    assert read(ph, port, addr) == raw


@pytest.mark.parametrize("on", [False, True])
@pytest.mark.parametrize("addr", READ_ONLY)
def test_read_only_eeprom_items_always_refuse(sdk, addr, on):
    _, port, ph = sdk
    torque(ph, port, on)
    before = read(ph, port, addr)
    assert write(ph, port, addr, (before + 1) & 0xFF) == ACCESS_ERROR
    assert read(ph, port, addr) == before


def test_the_ram_items_at_the_boundary_stay_writable_with_torque_on(sdk):
    _, port, ph = sdk
    torque(ph, port, True)
    assert write(ph, port, LED, 1) == 0
    assert read(ph, port, LED) == 1
    torque(ph, port, False)  # address 64 itself is RAM: writable while it is 1


def test_the_driver_names_the_servo_and_the_lock(make_bus):
    dxl = make_bus()
    dxl.connect()  # torque on
    with pytest.raises(ServoError, match=r"servo ID 2: .*Access Error.*EEPROM write with torque"):
        dxl.write(2, "return_delay_time", 10)
