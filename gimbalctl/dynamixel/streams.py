"""The streaming transactions: goals out in one Sync Write, one item back from every servo.

- :class:`GroupRead` (Protocol 2.0): one (Fast) Sync Read of the same item(s) from every servo,
  built once with :class:`.packets.SyncRead`; the per-servo error byte (and its alert bit) is
  kept (B6), each ID's presence and length checked, replies checked in instruction order (B8).
  After the retries a timeout is pinned on the servo that does not answer a Ping.
- :class:`EachRead` (Protocol 1.0, which has no Sync Read): one Read per servo, in order.
- :class:`Streams`: the prepared goal Sync Write and the Present Position, Hardware Error
  Status and voltage/temperature reads of one bus, rebuilt when Fast Sync Read is chosen.

Both readers return ``(values, error bytes)``: a value per servo (a tuple when the read has more
than one field). Imports the link, protocol, packets and models; must not import the bus or the
connect steps.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

from dynamixel_sdk.robotis_def import COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS

from gimbalctl.dynamixel import packets
from gimbalctl.dynamixel.link import Link
from gimbalctl.dynamixel.models import ServoModel
from gimbalctl.dynamixel.protocol import GoalWriter

__all__ = ["EachRead", "GroupRead", "Streams", "group_read"]

Fields = Sequence[tuple[int, bool]]
"""The items of one read, each ``(size in bytes, signed)``, at consecutive addresses."""


class GroupRead:
    """A Protocol 2.0 (Fast) Sync Read of ``fields`` at ``address`` from ``ids``, with retries.

    Parameters
    ----------
    link : Link
        The bus's link.
    ids : sequence of int
        Servo IDs, in the order of the returned values.
    address : int
        Address of the first field.
    fields : sequence of (int, bool)
        ``(size in bytes, signed)`` of each consecutive field.
    fast : bool
        Fast Sync Read (0x8A) instead of Sync Read (0x82).
    """

    def __init__(
        self, link: Link, ids: Sequence[int], address: int, fields: Fields, *, fast: bool
    ) -> None:
        self.link = link
        self.ids = tuple(ids)
        self.packet = packets.SyncRead(address, list(fields), self.ids, fast=fast)
        self.drain = (len(self.packet.request), self.packet.reply_length)

    def read(
        self, action: str, *, alert_ok: bool, isolate: bool = True
    ) -> tuple[list[Any], list[int]]:
        """One group read, retried; values (a scalar per servo if one field) and error bytes.

        ``isolate``: after a timeout, ping each servo to name the one that is silent.
        """
        link, packet = self.link, self.packet
        with link.lock:
            code, bad, values, errors = link.retry(
                link.exchange,
                packet.request,
                packet.parse,
                packet.reply_length,
                packet.reply_length,
                drain=self.drain,
            )
            if code != COMM_SUCCESS:
                if isolate and code == COMM_RX_TIMEOUT:
                    bad = link.find_silent(self.ids, bad)
                got = f"{action} (got {link.rx_bytes} of {packet.reply_length} reply bytes)"
                link.raise_for(code, 0, bad, got)
            for sid, err, val in zip(self.ids, errors, values, strict=True):
                if err:
                    link.raise_for(COMM_SUCCESS, err, sid, action, alert_ok=alert_ok)
                if val is None:
                    link.raise_for(COMM_RX_CORRUPT, 0, sid, f"{action}: status without data")
            if packet.nfields == 1:
                return [v[0] for v in values], errors
            return values, errors


_UNSIGNED = {1: "B", 2: "H", 4: "I"}


class EachRead:
    """A Protocol 1.0 Read of ``fields`` at ``address`` from each of ``ids`` in turn, retried.

    Parameters as :class:`GroupRead` (without ``fast``). Protocol 1.0 fields are read unsigned.
    """

    def __init__(self, link: Link, ids: Sequence[int], address: int, fields: Fields) -> None:
        self.link = link
        self.ids = tuple(ids)
        self.address = address
        self.format = "<" + "".join(_UNSIGNED[size] for size, _signed in fields)
        self.size = struct.calcsize(self.format)

    def read(
        self, action: str, *, alert_ok: bool, isolate: bool = True
    ) -> tuple[list[Any], list[int]]:
        """A Read per servo; values (a scalar per servo if one field) and error bytes.

        ``isolate`` is not needed: each Read already names its servo.
        """
        values: list[Any] = []
        errors: list[int] = []
        with self.link.lock:
            for sid in self.ids:
                value, error = self.read_one(sid, action, alert_ok=alert_ok)
                values.append(value[0] if len(value) == 1 else value)
                errors.append(error)
        return values, errors

    def read_one(
        self, servo_id: int, action: str, *, alert_ok: bool
    ) -> tuple[tuple[int, ...], int]:
        """One Read from ``servo_id``: the unpacked fields and the status error byte."""
        link, size = self.link, self.size
        request = packets.read_request1(servo_id, self.address, size)

        def parse(buf: bytearray) -> tuple[int, int | None, Any, Any]:
            code, error, data = packets.parse_status1(buf, servo_id, size)
            return code, servo_id, data, error

        code, _, data, error = link.retry(
            link.exchange, request, parse, 6 + size, 6 + size, drain=(len(request), 6 + size)
        )
        link.raise_for(code, error or 0, servo_id, action, alert_ok=alert_ok)
        if data is None:
            link.raise_for(COMM_RX_CORRUPT, 0, servo_id, f"{action}: status without data")
        return struct.unpack(self.format, data), error or 0


def group_read(
    link: Link, ids: Sequence[int], address: int, fields: Fields, *, fast: bool
) -> GroupRead | EachRead:
    """The read of ``fields`` from every servo that the link's protocol offers."""
    if link.protocol.has_sync_read:
        return GroupRead(link, ids, address, fields, fast=fast)
    return EachRead(link, ids, address, fields)


class Streams:
    """The prepared transactions of one bus (all servos share the first one's addresses).

    Attributes
    ----------
    goals : GoalWriter
        Sync Write of Goal Position.
    positions : GroupRead or EachRead
        Present Position.
    hardware_errors : GroupRead or None
        Hardware Error Status (None where the protocol has none: the status byte carries it).
    environment : GroupRead or EachRead
        Present Input Voltage and Present Temperature.
    """

    def __init__(self, link: Link, model: ServoModel, ids: Sequence[int], *, fast: bool) -> None:
        protocol = link.protocol
        goal, present = model.item("goal_position"), model.item("present_position")
        self.goals: GoalWriter = protocol.goal_writer(goal, ids)
        self.positions = group_read(
            link, ids, present.address, [(present.size, present.signed)], fast=fast
        )
        self.hardware_errors: GroupRead | EachRead | None = None
        if protocol.has_hardware_error_status:
            hw = model.item("hardware_error_status")
            self.hardware_errors = group_read(link, ids, hw.address, [(1, False)], fast=fast)
        volt, temp = model.item("present_input_voltage"), model.item("present_temperature")
        assert temp.address == volt.address + volt.size
        self.environment = group_read(
            link, ids, volt.address, [(volt.size, False), (temp.size, False)], fast=fast
        )
