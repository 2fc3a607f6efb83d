"""Servo models as data: control tables written from the ROBOTIS e-Manual.

Sources (see docs/dynamixel.md §3): e-Manual pages ``docs/en/dxl/x/xm430-w350.md``
(XM430-W210 shares its table; the e-Manual's packet examples use it),
``docs/kr/dxl/x/xl430-w250.md`` and ``docs/en/dxl/ax/ax-12a.md``. Every item has its address, size
(bytes), access (``"R"`` or ``"RW"``), default, and the range a write must respect. A range of
``None`` means the range depends on other items (e.g. Goal Position vs the position limits) and the
servo checks it (:mod:`simulator.servo_table`). Addresses below ``eeprom_end`` are EEPROM.

Owns: :class:`Item`, :class:`ServoModel` and the ``MODELS`` table. Imports nothing of the
simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["MODELS", "Item", "ServoModel", "model_by_name"]


@dataclass(frozen=True, slots=True)
class Item:
    """One control-table item.

    Parameters
    ----------
    addr : int
        Address, bytes from the start of the table.
    size : int
        Size, bytes (1, 2 or 4), little-endian.
    name : str
        The e-Manual's name.
    access : str
        ``"R"`` (read-only) or ``"RW"``.
    default : int
        Value after power-on / factory reset (in register units).
    lo, hi : int or None
        Inclusive range a write must respect (register units); ``None``: checked by the servo.
    signed : bool
        Whether the register holds a two's-complement value.
    """

    addr: int
    size: int
    name: str
    access: str
    default: int = 0
    lo: int | None = 0
    hi: int | None = None
    signed: bool = False


@dataclass(frozen=True)
class ServoModel:
    """A servo model: its identity, protocol and control table.

    Parameters
    ----------
    name : str
        e.g. ``"XM430-W350"``.
    number : int
        Model Number (control table address 0).
    firmware : int
        Firmware Version reported by Ping.
    protocol : float
        1.0 or 2.0.
    items : tuple of Item
        The control table.
    eeprom_end : int
        First RAM address (EEPROM is ``[0, eeprom_end)``).
    ticks_per_turn : int
        Position resolution, ticks per 360° (AX-12A: 1024 over 300° → 1228.8).
    operating_modes : frozenset of int
        Values accepted by Operating Mode (X series only).
    """

    name: str
    number: int
    firmware: int
    protocol: float
    items: tuple[Item, ...]
    eeprom_end: int
    ticks_per_turn: float
    operating_modes: frozenset[int] = frozenset()
    by_name: dict[str, Item] = field(init=False, repr=False, compare=False)
    by_addr: dict[int, Item] = field(init=False, repr=False, compare=False)
    table_size: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "by_name", {it.name: it for it in self.items})
        object.__setattr__(self, "by_addr", {it.addr: it for it in self.items})
        object.__setattr__(self, "table_size", max(it.addr + it.size for it in self.items))

    def item(self, name: str) -> Item:
        """The item called ``name`` (KeyError if the model has none)."""
        return self.by_name[name]


def _x_series(name: str, number: int, d: dict[str, int], modes: frozenset[int],
              current: bool) -> ServoModel:
    """The X430 control table (XM430-W350 and XL430-W250 share addresses); ``d``: defaults."""
    items = [
        Item(0, 2, "Model Number", "R", number),
        Item(2, 4, "Model Information", "R", 0),
        Item(6, 1, "Firmware Version", "R", 48),
        Item(7, 1, "ID", "RW", 1, 0, 252),
        Item(8, 1, "Baud Rate", "RW", 1, 0, 7),
        Item(9, 1, "Return Delay Time", "RW", 250, 0, 254),
        Item(10, 1, "Drive Mode", "RW", 0, 0, 13),
        Item(11, 1, "Operating Mode", "RW", 3, None, None),
        Item(12, 1, "Secondary(Shadow) ID", "RW", 255, 0, 255),
        Item(13, 1, "Protocol Type", "RW", 2, 1, 2),
        Item(20, 4, "Homing Offset", "RW", 0, -1044479, 1044479, signed=True),
        Item(24, 4, "Moving Threshold", "RW", 10, 0, 1023),
        Item(31, 1, "Temperature Limit", "RW", d["temp"], 0, 100),
        Item(32, 2, "Max Voltage Limit", "RW", d["vmax"], d["vlo"], d["vhi"]),
        Item(34, 2, "Min Voltage Limit", "RW", d["vmin"], d["vlo"], d["vhi"]),
        Item(36, 2, "PWM Limit", "RW", 885, 0, 885),
        *([Item(38, 2, "Current Limit", "RW", 1193, 0, 1193)] if current else []),
        Item(44, 4, "Velocity Limit", "RW", d["vel"], 0, 1023),
        Item(48, 4, "Max Position Limit", "RW", 4095, 0, 4095),
        Item(52, 4, "Min Position Limit", "RW", 0, 0, 4095),
        Item(60, 1, "Startup Configuration", "RW", 0, 0, 3),
        Item(63, 1, "Shutdown", "RW", 52, 0, 255),
        Item(64, 1, "Torque Enable", "RW", 0, 0, 1),
        Item(65, 1, "LED", "RW", 0, 0, 1),
        Item(68, 1, "Status Return Level", "RW", 2, 0, 2),
        Item(69, 1, "Registered Instruction", "R", 0),
        Item(70, 1, "Hardware Error Status", "R", 0),
        Item(76, 2, "Velocity I Gain", "RW", d["vi"], 0, 16383),
        Item(78, 2, "Velocity P Gain", "RW", 100, 0, 16383),
        Item(80, 2, "Position D Gain", "RW", d["pd"], 0, 16383),
        Item(82, 2, "Position I Gain", "RW", 0, 0, 16383),
        Item(84, 2, "Position P Gain", "RW", d["pp"], 0, 16383),
        Item(88, 2, "Feedforward 2nd Gain", "RW", 0, 0, 16383),
        Item(90, 2, "Feedforward 1st Gain", "RW", 0, 0, 16383),
        Item(98, 1, "Bus Watchdog", "RW", 0, 0, 127, signed=True),
        Item(100, 2, "Goal PWM", "RW", 885, None, None, signed=True),
        *([Item(102, 2, "Goal Current", "RW", 1193, None, None, signed=True)] if current else []),
        Item(104, 4, "Goal Velocity", "RW", 0, None, None, signed=True),
        Item(108, 4, "Profile Acceleration", "RW", 0, 0, 32767),
        Item(112, 4, "Profile Velocity", "RW", 0, 0, 32767),
        Item(116, 4, "Goal Position", "RW", 0, None, None, signed=True),
        Item(120, 2, "Realtime Tick", "R", 0),
        Item(122, 1, "Moving", "R", 0),
        Item(123, 1, "Moving Status", "R", 0),
        Item(124, 2, "Present PWM", "R", 0, signed=True),
        Item(126, 2, "Present Current" if current else "Present Load", "R", 0, signed=True),
        Item(128, 4, "Present Velocity", "R", 0, signed=True),
        Item(132, 4, "Present Position", "R", 0, signed=True),
        Item(136, 4, "Velocity Trajectory", "R", 0, signed=True),
        Item(140, 4, "Position Trajectory", "R", 0, signed=True),
        Item(144, 2, "Present Input Voltage", "R", 120),
        Item(146, 1, "Present Temperature", "R", 30),
        Item(147, 1, "Backup Ready", "R", 0),
    ]
    for n in range(28):
        items.append(Item(168 + 2 * n, 2, f"Indirect Address {n + 1}", "RW", 224 + n, 64, 661))
        items.append(Item(224 + n, 1, f"Indirect Data {n + 1}", "RW", 0, 0, 255))
    for n in range(28):
        items.append(Item(578 + 2 * n, 2, f"Indirect Address {n + 29}", "RW", 634 + n, 64, 661))
        items.append(Item(634 + n, 1, f"Indirect Data {n + 29}", "RW", 0, 0, 255))
    return ServoModel(name, number, 48, 2.0, tuple(items), 64, 4096.0, modes)


XM430_W350 = _x_series(
    "XM430-W350", 1020,
    {"temp": 80, "vmax": 160, "vmin": 95, "vlo": 95, "vhi": 160, "vel": 200,
     "vi": 1920, "pd": 0, "pp": 800},
    frozenset({0, 1, 3, 4, 5, 16}), current=True,
)

XM430_W210 = _x_series(
    "XM430-W210", 1030,
    {"temp": 80, "vmax": 160, "vmin": 95, "vlo": 95, "vhi": 160, "vel": 330,
     "vi": 1920, "pd": 0, "pp": 800},
    frozenset({0, 1, 3, 4, 5, 16}), current=True,
)

XL430_W250 = _x_series(
    "XL430-W250", 1060,
    {"temp": 72, "vmax": 140, "vmin": 60, "vlo": 60, "vhi": 140, "vel": 265,
     "vi": 1000, "pd": 4000, "pp": 640},
    frozenset({1, 3, 4, 16}), current=False,
)

AX_12A = ServoModel(
    "AX-12A", 12, 24, 1.0,
    (
        Item(0, 2, "Model Number", "R", 12),
        Item(2, 1, "Firmware Version", "R", 24),
        Item(3, 1, "ID", "RW", 1, 0, 253),
        Item(4, 1, "Baud Rate", "RW", 1, 0, 254),
        Item(5, 1, "Return Delay Time", "RW", 250, 0, 254),
        Item(6, 2, "CW Angle Limit", "RW", 0, 0, 1023),
        Item(8, 2, "CCW Angle Limit", "RW", 1023, 0, 1023),
        Item(11, 1, "Temperature Limit", "RW", 70, 0, 99),
        Item(12, 1, "Min Voltage Limit", "RW", 60, 50, 160),
        Item(13, 1, "Max Voltage Limit", "RW", 140, 50, 160),
        Item(14, 2, "Max Torque", "RW", 1023, 0, 1023),
        Item(16, 1, "Status Return Level", "RW", 2, 0, 2),
        Item(17, 1, "Alarm LED", "RW", 36, 0, 127),
        Item(18, 1, "Shutdown", "RW", 36, 0, 127),
        Item(24, 1, "Torque Enable", "RW", 0, 0, 1),
        Item(25, 1, "LED", "RW", 0, 0, 1),
        Item(26, 1, "CW Compliance Margin", "RW", 1, 0, 255),
        Item(27, 1, "CCW Compliance Margin", "RW", 1, 0, 255),
        Item(28, 1, "CW Compliance Slope", "RW", 32, 0, 254),
        Item(29, 1, "CCW Compliance Slope", "RW", 32, 0, 254),
        Item(30, 2, "Goal Position", "RW", 0, 0, 1023),
        Item(32, 2, "Moving Speed", "RW", 0, 0, 2047),
        Item(34, 2, "Torque Limit", "RW", 1023, 0, 1023),
        Item(36, 2, "Present Position", "R", 0),
        Item(38, 2, "Present Speed", "R", 0),
        Item(40, 2, "Present Load", "R", 0),
        Item(42, 1, "Present Voltage", "R", 120),
        Item(43, 1, "Present Temperature", "R", 30),
        Item(44, 1, "Registered", "R", 0),
        Item(46, 1, "Moving", "R", 0),
        Item(47, 1, "Lock", "RW", 0, 0, 1),
        Item(48, 2, "Punch", "RW", 32, 0, 1023),
    ),
    24, 1228.8,
)

MODELS: dict[str, ServoModel] = {
    m.name: m for m in (XM430_W350, XM430_W210, XL430_W250, AX_12A)}


def model_by_name(name: str) -> ServoModel:
    """The model called ``name`` (case-insensitive); KeyError listing the known names."""
    for key, model in MODELS.items():
        if key.lower() == name.lower():
            return model
    raise KeyError(f"unknown servo model {name!r}; known: {', '.join(MODELS)}")
