"""What differs between Dynamixel Protocol 1.0 and 2.0, chosen once per bus.

As the SDK has ``Protocol1PacketHandler`` and ``Protocol2PacketHandler``, the driver has
:class:`Protocol1` and :class:`Protocol2`; :func:`protocol_for` picks one from the version
number. Each carries the SDK packet handler of its version, the ID range, what the servos of
that protocol offer (Sync Read and Fast Sync Read, broadcast Ping, Reboot, Bus Watchdog,
Hardware Error Status), how a goal Sync Write is built, when a write needs byte stuffing, and
how the status packet's error byte is read (docs/dynamixel.md §2.3 and §2.6):

- 2.0: bit 7 is the hardware alert (details in Hardware Error Status), bits 0-6 an error number.
- 1.0: seven flag bits; input voltage, overheating and overload are alarms, the rest are
  errors about the instruction.

Everything else in the driver asks the protocol object instead of testing the version.
Imports only :mod:`.packets`, :mod:`.models`, :mod:`gimbalctl.errors` and the SDK; must not
import the link, the bus or anything that does traffic.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from dynamixel_sdk.packet_handler import PacketHandler

from gimbalctl.dynamixel import packets
from gimbalctl.dynamixel.models import ControlItem, ServoModel, get_model
from gimbalctl.errors import ServoAlarmError, ServoStatusError

__all__ = [
    "P1_ALARM_BITS",
    "P2_ALERT_BIT",
    "P2_STATUS_ERRORS",
    "GoalWriter",
    "Protocol",
    "Protocol1",
    "Protocol2",
    "protocol_for",
]

# Protocol 2.0 status error numbers (reference §2.3).
P2_STATUS_ERRORS = {
    1: "Result Fail (the instruction could not be processed)",
    2: "Instruction Error (undefined instruction, or Action without Reg Write)",
    3: "CRC Error (the servo received a corrupted packet)",
    4: "Data Range Error (value out of the item's range, or goals locked by the Bus Watchdog)",
    5: "Data Length Error (data shorter than the item)",
    6: "Data Limit Error (value outside the configured limit)",
    7: "Access Error (read-only/undefined address, or an EEPROM write with torque on)",
}
P2_ALERT_BIT = 0x80
P1_ALARM_BITS = 0x01 | 0x04 | 0x20  # input voltage, overheating, overload

GoalWriter = packets.SyncWrite | packets.SyncWrite1
"""A prepared Sync Write of one item to a fixed list of IDs (either protocol)."""


class Protocol:
    """The rules of one protocol version; use :class:`Protocol1` or :class:`Protocol2`.

    Attributes
    ----------
    version : float
        1.0 or 2.0, as the SDK's ``PacketHandler`` takes it.
    max_id : int
        Highest unicast servo ID.
    firmware_address : int
        Address of Firmware Version, for a servo of an unknown model.
    has_sync_read, has_fast_sync_read, has_broadcast_ping, has_reboot, has_bus_watchdog,
    has_hardware_error_status : bool
        What the protocol (and its servos) offer.
    packet_handler : PacketHandler
        The SDK's packet handler of this version (one per bus).
    """

    version: float
    max_id: int
    firmware_address: int
    has_sync_read = False
    has_fast_sync_read = False
    has_broadcast_ping = False
    has_reboot = False
    has_bus_watchdog = False
    has_hardware_error_status = False

    def __init__(self) -> None:
        self.packet_handler = PacketHandler(self.version)

    def goal_writer(self, item: ControlItem, ids: Sequence[int]) -> GoalWriter:
        """A Sync Write of ``item`` (e.g. Goal Position) to ``ids``."""
        raise NotImplementedError

    def needs_stuffing(self, address: int, data: bytes) -> bool:
        """Whether a Write of ``data`` at ``address`` must be byte-stuffed (the SDK does not)."""
        return False

    def raise_for_status(
        self,
        error: int,
        servo_id: int | None,
        action: str,
        *,
        alert_ok: bool,
        model: ServoModel | None,
        alarm_detail: Callable[[], str],
    ) -> None:
        """Raise the exception that a status packet's non-zero ``error`` byte means, or return.

        Parameters
        ----------
        error : int
            The status packet's error byte.
        servo_id : int or None
            The servo that sent it (named in the exception).
        action : str
            What was being done, e.g. ``"read present_position"``.
        alert_ok : bool
            Hardware alarms are expected (health reads, connect): do not raise them.
        model : ServoModel or None
            The servo's configured model, if it is configured.
        alarm_detail : callable
            Describes the hardware alarm (reads Hardware Error Status); called only to raise.
        """
        raise NotImplementedError


class Protocol2(Protocol):
    """Protocol 2.0 (X series): CRC-16, byte stuffing, Sync Read, Fast Sync Read, Reboot."""

    version = 2.0
    max_id = 0xFC
    firmware_address = 6
    has_sync_read = True
    has_fast_sync_read = True
    has_broadcast_ping = True
    has_reboot = True
    has_bus_watchdog = True
    has_hardware_error_status = True

    def goal_writer(self, item: ControlItem, ids: Sequence[int]) -> GoalWriter:
        """A Protocol 2.0 Sync Write of ``item`` to ``ids``."""
        return packets.SyncWrite(item.address, item.size, ids, signed=item.signed)

    def needs_stuffing(self, address: int, data: bytes) -> bool:
        """Whether INST..PARAM of the Write holds ``FF FF FD`` (reference §1.6 B1)."""
        body = bytes([packets.INST_WRITE, address & 0xFF, address >> 8, *data])
        return b"\xff\xff\xfd" in body

    def raise_for_status(
        self,
        error: int,
        servo_id: int | None,
        action: str,
        *,
        alert_ok: bool,
        model: ServoModel | None,
        alarm_detail: Callable[[], str],
    ) -> None:
        """Bit 7: hardware alert (ServoAlarmError); bits 0-6: error number (ServoStatusError)."""
        if error & P2_ALERT_BIT and not alert_ok:
            raise ServoAlarmError(f"{action}: hardware alert: {alarm_detail()}", servo_id=servo_id)
        number = error & 0x7F
        if number:
            name = P2_STATUS_ERRORS.get(number, f"unknown error number {number}")
            raise ServoStatusError(f"{action}: {name}", servo_id=servo_id)


class Protocol1(Protocol):
    """Protocol 1.0 (AX-12A): checksum, no Sync Read, no Reboot, no Bus Watchdog."""

    version = 1.0
    max_id = 0xFD
    firmware_address = 2

    def goal_writer(self, item: ControlItem, ids: Sequence[int]) -> GoalWriter:
        """A Protocol 1.0 Sync Write of ``item`` to ``ids``."""
        return packets.SyncWrite1(item.address, item.size, ids)

    def raise_for_status(
        self,
        error: int,
        servo_id: int | None,
        action: str,
        *,
        alert_ok: bool,
        model: ServoModel | None,
        alarm_detail: Callable[[], str],
    ) -> None:
        """Alarm bits (voltage, heat, overload): ServoAlarmError; the others: ServoStatusError."""
        model = model or get_model("AX-12A")
        alarm, other = error & P1_ALARM_BITS, error & ~P1_ALARM_BITS
        if alarm and not alert_ok:
            names = ", ".join(model.hardware_error_names(alarm))
            raise ServoAlarmError(f"{action}: {names}", servo_id=servo_id)
        if other:
            names = ", ".join(model.hardware_error_names(other))
            raise ServoStatusError(f"{action}: {names}", servo_id=servo_id)


def protocol_for(version: float) -> Protocol:
    """A new :class:`Protocol1` or :class:`Protocol2` for ``version`` (1.0 or 2.0)."""
    return Protocol2() if version == 2.0 else Protocol1()
