"""An emulated servo's control table as the bus sees it: reads that refresh the computed items,
the e-Manual's write rules (read-only and undefined items, EEPROM lock, whole items, ranges and
limits, Indirect Address / Data) and each item's side effects when a write is applied.

Owns: :class:`ControlTable`, a part of :class:`simulator.servo.EmulatedServo` (a mixin without
state of its own; the servo holds every slot and ``mem``). Must not import the servo, the bus
or anything above them: it imports only the shared numbers and the models.
"""

from __future__ import annotations

import struct
from typing import TYPE_CHECKING, Self

from simulator.models import Item
from simulator.registers import (
    ACCESS,
    AX_SPEED_UNIT,
    LENGTH,
    LIMIT,
    OK,
    POSITION_MODES,
    RANGE,
    RESULT_FAIL,
    to_signed,
    to_unsigned,
)

__all__ = ["ControlTable"]

# Struct layouts are module-local, never imported: Python 3.11 compiles a method call on an
# imported name (I32.pack) without LOAD_METHOD, which costs ~80 ns per call on the hot path.
_I32 = struct.Struct("<i")  # a 4-byte signed register
_U32 = struct.Struct("<I")  # a 4-byte unsigned register
_X_HEAD = struct.Struct("<HBB")  # Realtime Tick, Moving, Moving Status (120-123)
_X_TAIL = struct.Struct("<hiiiiHBB")  # Present Load/Current … Backup Ready (126-147)


if TYPE_CHECKING:
    from simulator.servo_state import ServoState
else:
    ServoState = object  # typing only: the servo's slots and the other parts' methods


class ControlTable(ServoState):
    """Bus access to the control table of :class:`simulator.servo.EmulatedServo`."""

    __slots__ = ()

    def _u(self, addr: int, size: int) -> int:
        return int.from_bytes(self.mem[addr:addr + size], "little")

    def _s(self, addr: int, size: int) -> int:
        return to_signed(self._u(addr, size), size)

    def _set(self, addr: int, size: int, value: int) -> None:
        self.mem[addr:addr + size] = to_unsigned(int(value), size).to_bytes(size, "little")

    def _load_defaults(self, *, eeprom: bool, keep: tuple[int, ...] = ()) -> None:
        saved = {a: self.mem[a] for a in keep}
        for it in self.model.items:
            if it.addr < self.model.eeprom_end and not eeprom:
                continue
            self._set(it.addr, it.size, it.default)
        for a, v in saved.items():
            self.mem[a] = v

    def _refresh(self, lo: int, hi: int) -> None:
        """Write the computed items overlapping [lo, hi) into ``mem``."""
        if hi > self._dyn_lo and lo < self._dyn_hi:
            if self.is_x:
                self._refresh_x()
            else:
                self._refresh_ax()
        if self.is_x and ((hi > 224 and lo < 252) or (hi > 634 and lo < 662)):
            self._refresh_indirect(lo, hi)
        if lo <= 69 < hi and self.is_x:
            self.mem[69] = 1 if self.registered else 0
        if not self.is_x and lo <= 44 < hi:
            self.mem[44] = 1 if self.registered else 0

    def _refresh_x(self) -> None:
        self._eval()
        mem = self.mem
        d = -1 if mem[10] & 1 else 1
        off = self._offset()
        pos = round(d * self._pos + off)
        vel_units = int(d * self._vel * 64.0)
        traj = pos if self._step_goal is None else round(d * self._step_goal + off)
        tick = int((self.t - self.boot_time) * 1000.0) % 32768
        profiled = not self._done
        if profiled:
            moving = 1
            status = self._profile.kind | 2
        else:
            moving = 1 if abs(vel_units) > _U32.unpack_from(mem, 24)[0] else 0
            status = 1 if (mem[64] and mem[11] in POSITION_MODES
                           and abs(_I32.unpack_from(mem, 116)[0] - pos) <= 1) else 0
        _X_HEAD.pack_into(mem, 120, tick, moving, status)
        _X_TAIL.pack_into(mem, 126, round(self._load * 10), vel_units, pos, vel_units, traj,
                          round(self._voltage * 10), max(0, min(255, round(self._temperature))),
                          1 if self._backup is not None else 0)

    def _refresh_ax(self) -> None:
        self._eval()
        mem = self.mem
        pos = max(0, min(1023, round(self._pos)))
        speed = abs(self._vel) / AX_SPEED_UNIT
        # bit 10: CW (decreasing position); 0..1023 CCW (e-Manual AX-12A Present Speed / Load)
        speed_reg = min(1023, round(speed)) | (1024 if self._vel < 0 else 0)
        load = min(1023, round(abs(self._load) * 10.23)) | (1024 if self._load < 0 else 0)
        mem[36:38] = pos.to_bytes(2, "little")
        mem[38:40] = speed_reg.to_bytes(2, "little")
        mem[40:42] = load.to_bytes(2, "little")
        mem[42] = max(0, min(255, round(self._voltage * 10)))
        mem[43] = max(0, min(255, round(self._temperature)))
        mem[46] = 0 if self._done else 1

    def _refresh_indirect(self, lo: int, hi: int) -> None:
        for base_data, base_addr, n in ((224, 168, 28), (634, 578, 28)):
            for k in range(n):
                a = base_data + k
                if lo <= a < hi:
                    target = self._u(base_addr + 2 * k, 2)
                    if target < self.model.table_size and not (
                            224 <= target < 252 or 634 <= target < 662):
                        self._refresh(target, target + 1)
                        self.mem[a] = self.mem[target]

    def bus_read(self, addr: int, length: int) -> tuple[int, bytes]:
        """READ of ``length`` bytes at ``addr`` at the last sync time -> (error, data).

        Every byte must belong to a defined item (else Access Error, no data).
        """
        end = addr + length
        if self.is_x and addr >= 120 and end <= 148 and length > 0:  # hot path: present values
            if addr >= 132 and end <= 136:  # Present Position alone
                data = self.present_position_bytes()
                return OK, data if length == 4 else data[addr - 132:end - 132]
            self._refresh_x()
            return OK, bytes(self.mem[addr:end])
        if length <= 0 or end > self.model.table_size or 0 in self._valid[addr:end]:
            return ACCESS, b""
        self._refresh(addr, end)
        return OK, bytes(self.mem[addr:end])

    def check_write(self, addr: int, data: bytes) -> int:
        """Validate a WRITE of ``data`` at ``addr`` (error number, 0 = acceptable)."""
        n = len(data)
        end = addr + n
        if n == 0 or addr < 0 or end > self.model.table_size:
            return ACCESS if n else LENGTH
        if 0 in self._valid[addr:end]:
            return ACCESS
        if not self._starts[addr] or not self._ends[end]:
            return LENGTH
        if self.is_x and ((addr < 252 and end > 224) or (addr < 662 and end > 634)):
            items = self._indirect_items(addr, data)
            if isinstance(items, int):
                return items
            for item, raw in items:
                err = self._check_item(item, raw)
                if err:
                    return err
            return OK
        a = addr
        while a < end:
            it = self._item_at[a]
            assert it is not None
            err = self._check_item(it, int.from_bytes(data[a - addr:a - addr + it.size], "little"))
            if err:
                return err
            a += it.size
        return OK

    def _indirect_items(self, addr: int, data: bytes) -> list[tuple[Item, int]] | int:
        """The items a WRITE through Indirect Data reaches -> [(item, raw value)] or an error.

        Each Indirect Data byte stands for the byte at its Indirect Address; every item reached
        must be written whole in the same packet (else Data Length Error).
        """
        targets: dict[int, int] = {}
        for k, b in enumerate(data):
            a = addr + k
            if 224 <= a < 252:
                a = self._u(168 + 2 * (a - 224), 2)
            elif 634 <= a < 662:
                a = self._u(578 + 2 * (a - 634), 2)
            targets[a] = b
        out: list[tuple[Item, int]] = []
        seen: set[int] = set()
        for a in targets:
            it = self._item_at[a] if a < self.model.table_size else None
            if it is None or 224 <= a < 252 or 634 <= a < 662:
                return ACCESS
            if it.addr in seen:
                continue
            seen.add(it.addr)
            if any(b not in targets for b in range(it.addr, it.addr + it.size)):
                return LENGTH
            raw = int.from_bytes(bytes(targets[b] for b in range(it.addr, it.addr + it.size)),
                                 "little")
            out.append((it, raw))
        return out

    def _check_item(self, it: Item, raw: int) -> int:
        if it.access != "RW":
            return ACCESS
        value = to_signed(raw, it.size) if it.signed else raw
        if self.is_x:
            if it.addr < 64 and self.mem[64]:
                return ACCESS
            if self.watchdog_tripped and it.addr in (100, 102, 104, 116):
                return RANGE
            if it.addr == 11:
                return OK if value in self.model.operating_modes else RANGE
            if it.addr == 116:
                return self._check_goal_position(value)
            if it.addr == 104:
                return OK if abs(value) <= self._u(44, 4) else RANGE
            if it.addr == 100:
                return OK if abs(value) <= self._u(36, 2) else RANGE
            if it.addr == 102:
                return OK if abs(value) <= self._u(38, 2) else RANGE
            if it.addr == 64 and value == 1 and self.hw_error:
                return RESULT_FAIL
        else:
            if it.addr < 24 and self.mem[47]:
                return ACCESS
            if it.addr == 30 and 0 <= value <= 1023:
                cw, ccw = self._u(6, 2), self._u(8, 2)
                if (cw or ccw) and not cw <= value <= ccw:
                    return LIMIT
        if it.lo is not None and value < it.lo:
            return RANGE
        if it.hi is not None and value > it.hi:
            return RANGE
        return OK

    def _check_goal_position(self, value: int) -> int:
        mode = self.mem[11]
        if mode == 3:
            if not self._s(52, 4) <= value <= self._s(48, 4):
                return OK if self.goal_limit == "clamp" else LIMIT
            return OK
        return OK if -1048575 <= value <= 1048575 else RANGE

    def bus_write(self: Self, addr: int, data: bytes) -> int:
        """Validate and apply a WRITE (all or nothing) -> error number."""
        if addr == 116 and len(data) == 4 and self.is_x:
            err = self.write_goal(_I32.unpack(data)[0])
            if err == OK and self.on_goal is not None:
                self.on_goal(self, _I32.unpack_from(self.mem, 116)[0])
            return err
        err = self.check_write(addr, data)
        if err:
            return err
        self.apply_write(addr, data)
        return OK

    def apply_write(self, addr: int, data: bytes) -> None:
        """Apply an already validated WRITE, with each item's side effects, in address order."""
        end = addr + len(data)
        if self.is_x and ((addr < 252 and end > 224) or (addr < 662 and end > 634)):
            items = self._indirect_items(addr, data)
            assert not isinstance(items, int)
            for item, raw in items:
                self._apply_item(item, raw)
            return
        a = addr
        while a < end:
            it = self._item_at[a]
            assert it is not None
            raw = int.from_bytes(data[a - addr:a - addr + it.size], "little")
            self._apply_item(it, raw)
            a += it.size

    def _apply_item(self, it: Item, raw: int) -> None:
        addr, size = it.addr, it.size
        if self.is_x:
            self._apply_x(addr, size, raw, it)
        else:
            self._apply_ax(addr, size, raw)

    def _apply_x(self: Self, addr: int, size: int, raw: int, it: Item) -> None:
        old = self._u(addr, size)
        if addr in (10, 20):
            # the present frame changes; the motor stays where it is (torque is off here)
            self._freeze()
            self._set(addr, size, raw)
            self._cache_t = -1.0
        elif addr == 11:
            self._freeze()
            self._set(addr, size, raw)
            if raw != old:
                self._mode_reset()
            self._reset_turn()
        elif addr == 64:
            if raw and not old:
                self._freeze()
                self._set(addr, size, raw)
                self._reset_turn()
                # the servo holds where it is: Goal Position follows Present Position
                self._eval()
                self._set(116, 4, round(self._present_from_phys(self._pos)))
            elif not raw and old:
                self._torque_off()
            self._set(addr, size, raw)
        elif addr == 98:
            self._set(addr, size, raw)
            if raw == 0:
                self.watchdog_tripped = False
            self.last_heard = self.t
        elif addr == 116:
            value = to_signed(raw, 4)
            if self.mem[11] == 3 and self.goal_limit == "clamp":
                value = max(self._s(52, 4), min(self._s(48, 4), value))
            self._set(116, 4, value)
            if self.on_goal is not None:
                self.on_goal(self, value)
            if not self.mem[64] and self.mem[10] & 0x08:
                self.mem[64] = 1
                self._freeze()
            self._goal_position(value)
        elif addr == 104:
            self._set(addr, size, raw)
            self._goal_velocity(to_signed(raw, 4))
        elif addr == 7:
            self._set(addr, size, raw)
            if raw != old and self._on_id_change:
                self._on_id_change()
        else:
            self._set(addr, size, raw)
            if addr in (31, 32, 34, 63):
                self._check_alarms()

    def _apply_ax(self: Self, addr: int, size: int, raw: int) -> None:
        old = self._u(addr, size)
        if addr == 24:
            if raw and not old:
                self._set(addr, size, raw)
                self._freeze()
                self._check_alarms()
                self._eval()
                self._set(30, 2, round(self._pos))
                return
            if not raw and old:
                self._torque_off()
        self._set(addr, size, raw)
        if addr == 30 and self.on_goal is not None:
            self.on_goal(self, raw)
        if addr == 30 or (addr == 32 and not self._done):
            self._ax_move()
        elif addr == 3 and raw != old and self._on_id_change:
            self._on_id_change()
        elif addr in (11, 12, 13, 18):
            self._check_alarms()
