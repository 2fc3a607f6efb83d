"""One emulated servo: its control table, the e-Manual's access rules, alarms and motion.

The servo is evaluated lazily: every bus access first calls :meth:`EmulatedServo.sync` with the
bus time, which runs the Bus Watchdog and evaluates the (analytic) motion profile at that time,
so no per-tick simulation is needed and a 10 s move costs nothing until someone reads it.

Error numbers are Protocol 2.0's (``RESULT_FAIL`` … ``ACCESS``); the Protocol 1.0 packet layer
maps them onto its bitmask. Host-side helpers (:meth:`read`, :meth:`poke`, the ``temperature``,
``voltage`` and ``load`` properties) bypass the bus rules, for tests.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable

from simulator import profile as prof
from simulator.errors import SimulatorConfigError
from simulator.models import Item, ServoModel

__all__ = [
    "ACCESS",
    "CRC",
    "INSTRUCTION",
    "LENGTH",
    "LIMIT",
    "OK",
    "RANGE",
    "RESULT_FAIL",
    "EmulatedServo",
]

OK, RESULT_FAIL, INSTRUCTION, CRC, RANGE, LENGTH, LIMIT, ACCESS = 0, 1, 2, 3, 4, 5, 6, 7

# Shutdown / Hardware Error Status bits (X series)
HW_VOLTAGE, HW_OVERHEAT, HW_ENCODER, HW_SHOCK, HW_OVERLOAD = 0x01, 0x04, 0x08, 0x10, 0x20
# Protocol 1.0 alarm bits (AX-12A Shutdown / Alarm LED / status ERR)
AX_VOLTAGE, AX_ANGLE, AX_OVERHEAT, AX_RANGE, AX_CHECKSUM, AX_OVERLOAD, AX_INSTRUCTION = (
    0x01, 0x02, 0x04, 0x08, 0x10, 0x20, 0x40)

X_BAUDS = {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000,
           6: 4_000_000, 7: 4_500_000}

_POS_MODES = (3, 4, 5)
_I32 = struct.Struct("<i")
_U32 = struct.Struct("<I")
_U32_2 = struct.Struct("<II")
# from address 10: Drive Mode, Operating Mode, Homing Offset (20), Velocity Limit (44), Torque
# Enable (64), Profile Acceleration (108), Profile Velocity (112): what a new goal depends on
_GOAL_REGS = struct.Struct("<BB8xi20xI16xB43xII")
# the same and Max / Min Position Limit (48, 52): what a goal write checks too
_GOAL_WRITE_REGS = struct.Struct("<BB8xi20xIii8xB43xII")
_X_HEAD = struct.Struct("<HBB")  # Realtime Tick, Moving, Moving Status (120-123)
_X_TAIL = struct.Struct("<hiiiiHBB")  # Present Load/Current … Backup Ready (126-147)
_ONE_TURN = 4096


def _to_unsigned(value: int, size: int) -> int:
    return value & ((1 << (8 * size)) - 1)


def _to_signed(raw: int, size: int) -> int:
    bits = 8 * size
    return raw - (1 << bits) if raw >> (bits - 1) else raw


class EmulatedServo:
    """A servo of ``model`` on the simulated bus.

    Parameters
    ----------
    model : ServoModel
        The model (control table, protocol).
    servo_id : int
        Initial ID (EEPROM 7 on X series, 3 on AX-12A).
    baudrate : int
        Initial baud rate, bps; must be one the model can be set to.
    position : float or None
        Initial Present Position, ticks (without Homing Offset); default mid-range.
    goal_limit : str
        ``"error"``: a Goal Position outside the position limits is refused with Data Limit
        Error (the assumed firmware behaviour); ``"clamp"``: it is clamped to the limit.
    on_id_change : callable or None
        Called with no argument after the ID changed, so the bus can re-index.
    """

    __slots__ = (
        "_backup", "_baud_addr", "_cache_t", "_done", "_dyn_hi", "_dyn_lo", "_ends", "_id_addr",
        "_injected_hw",
        "_item_at", "_last_comm", "_load", "_m", "_on_id_change", "_pos", "_profile",
        "_rdt_addr", "_registered", "_srl_addr", "_starts", "_step_goal", "_temperature",
        "_torque_addr", "_valid", "_vel", "_voltage", "boot_time", "goal_limit", "hw_error",
        "is_x", "mem", "model", "on_goal", "t", "watchdog_trip_time", "watchdog_tripped",
    )

    def __init__(self, model: ServoModel, servo_id: int, *, baudrate: int,
                 position: float | None = None, goal_limit: str = "error",
                 on_id_change: Callable[[], None] | None = None) -> None:
        self.model = model
        self.is_x = model.protocol == 2.0
        self._on_id_change = on_id_change
        self.on_goal: Callable[[EmulatedServo, int], None] | None = None  # accepted goals
        self.goal_limit = goal_limit
        size = model.table_size
        self.mem = bytearray(size)
        valid = bytearray(size)
        starts = bytearray(size)
        ends = bytearray(size + 1)
        self._item_at: list[Item | None] = [None] * size
        for it in model.items:
            for a in range(it.addr, it.addr + it.size):
                valid[a] = 1
                self._item_at[a] = it
            starts[it.addr] = 1
            ends[it.addr + it.size] = 1
        self._valid = bytes(valid)
        self._starts = bytes(starts)
        self._ends = bytes(ends)
        if self.is_x:
            self._dyn_lo, self._dyn_hi = 120, 148
        else:
            self._dyn_lo, self._dyn_hi = 36, 47
        self._id_addr = model.item("ID").addr
        self._baud_addr = model.item("Baud Rate").addr
        self._rdt_addr = model.item("Return Delay Time").addr
        self._srl_addr = model.item("Status Return Level").addr
        self._torque_addr = model.item("Torque Enable").addr
        self._load_defaults(eeprom=True)
        self.mem[self._id_addr] = servo_id
        code = self.baud_code_for(baudrate)
        if code is None:
            raise SimulatorConfigError(
                f"baud rate {baudrate} bps is not one a {model.name} can be set to")
        self.mem[self._baud_addr] = code
        # environment (host-settable)
        self._temperature = 30.0  # °C
        self._voltage = 12.0  # V
        self._load = 0.0  # % of max torque, signed
        self._injected_hw = 0  # Hardware Error bits forced by fault injection
        # state
        self.t = 0.0  # last sync time, s
        self.boot_time = 0.0
        self._last_comm = 0.0
        self.hw_error = 0
        self.watchdog_tripped = False
        self.watchdog_trip_time: float | None = None  # bus time (s) of the last trip
        self._registered: tuple[int, bytes] | None = None
        self._backup: bytes | None = None
        self._step_goal: float | None = None  # trajectory register value during a step move
        pos = (2048.0 if self.is_x else 512.0) if position is None else float(position)
        self._m = pos  # physical position, ticks (X: before Drive Mode and Homing Offset)
        self._profile = prof.still(0.0, pos)
        self._cache_t = -1.0
        self._pos = pos
        self._vel = 0.0
        self._done = True
        self._check_alarms()

    # ------------------------------------------------------------------ identity and settings
    @property
    def id(self) -> int:
        """Current ID (from the control table)."""
        return self.mem[self._id_addr]

    @property
    def baudrate(self) -> int:
        """Current baud rate, bps (from the Baud Rate register)."""
        code = self.mem[self._baud_addr]
        if self.is_x:
            return X_BAUDS.get(code, 0)
        return round(2_000_000 / (code + 1))

    def baud_code_for(self, baudrate: int) -> int | None:
        """The Baud Rate register value for ``baudrate`` (bps), or None if not settable."""
        if self.is_x:
            for code, bps in X_BAUDS.items():
                if bps == baudrate:
                    return code
            return None
        for code in range(255):
            if abs(2_000_000 / (code + 1) - baudrate) <= 0.03 * baudrate:
                return code
        return None

    def hears(self, baudrate: float) -> bool:
        """Whether this servo understands bytes sent at ``baudrate`` (bps, within 3 %)."""
        mine = self.baudrate
        return mine > 0 and abs(baudrate - mine) <= 0.03 * mine

    @property
    def return_delay(self) -> float:
        """Return Delay Time, seconds (register × 2 µs)."""
        return self.mem[self._rdt_addr] * 2e-6

    @property
    def status_return_level(self) -> int:
        """Status Return Level (0 ping only, 1 ping + read, 2 all)."""
        return self.mem[self._srl_addr]

    @property
    def torque_enabled(self) -> bool:
        """Whether Torque Enable is 1."""
        return self.mem[self._torque_addr] == 1

    @property
    def protocol_type(self) -> float:
        """Protocol the servo speaks (X series: Protocol Type register)."""
        if self.is_x:
            return 2.0 if self.mem[13] == 2 else 1.0
        return 1.0

    # ------------------------------------------------------------------ host-side access
    def read(self, addr: int, size: int, *, signed: bool = False) -> int:
        """Control-table value at ``addr`` (``size`` bytes, little-endian), without access rules.

        Evaluates the servo at its last sync time (the bus syncs it to ``bus.clock`` first).
        """
        self._check_span(addr, size)
        self._refresh(addr, addr + size)
        raw = int.from_bytes(self.mem[addr:addr + size], "little")
        return _to_signed(raw, size) if signed else raw

    def poke(self, addr: int, size: int, value: int) -> None:
        """Store ``value`` at ``addr`` (``size`` bytes) without rules or side effects.

        Values of computed items (present position, moving, …) are overwritten on the next read.
        """
        self._check_span(addr, size)
        lo, hi = -(1 << (8 * size - 1)), (1 << (8 * size)) - 1
        if not lo <= value <= hi:
            raise SimulatorConfigError(f"poke value {value} does not fit in {size} bytes")
        self.mem[addr:addr + size] = _to_unsigned(value, size).to_bytes(size, "little")
        self._cache_t = -1.0

    def _check_span(self, addr: int, size: int) -> None:
        if size not in (1, 2, 4) or addr < 0 or addr + size > self.model.table_size:
            raise SimulatorConfigError(
                f"address {addr} size {size} is outside the {self.model.name} control table")

    def item_value(self, name: str) -> int:
        """Value of the item called ``name`` (e-Manual name), signed where the item is."""
        it = self.model.item(name)
        return self.read(it.addr, it.size, signed=it.signed)

    @property
    def present_position(self) -> int:
        """Present Position, ticks (as the servo would report it now)."""
        return self.item_value("Present Position")

    @property
    def motor_position(self) -> float:
        """Where the motor really is, ticks (before Drive Mode reverse and Homing Offset)."""
        self._eval()
        return self._pos

    @property
    def present_velocity(self) -> int:
        """Present Velocity (X: 0.229 rev/min units, signed; AX: raw Present Speed)."""
        return self.item_value("Present Velocity" if self.is_x else "Present Speed")

    @property
    def moving(self) -> bool:
        """Whether the servo reports Moving = 1."""
        return self.item_value("Moving") == 1

    @property
    def temperature(self) -> float:
        """Present Temperature, °C (settable, for overheating tests)."""
        return self._temperature

    @temperature.setter
    def temperature(self, celsius: float) -> None:
        if not -40.0 <= celsius <= 255.0:
            raise SimulatorConfigError(f"temperature {celsius} °C is not plausible")
        self._temperature = float(celsius)
        self._check_alarms()

    @property
    def voltage(self) -> float:
        """Present Input Voltage, volts (settable, for voltage alarms)."""
        return self._voltage

    @voltage.setter
    def voltage(self, volts: float) -> None:
        if not 0.0 <= volts <= 25.5:
            raise SimulatorConfigError(f"voltage {volts} V is not plausible")
        self._voltage = float(volts)
        self._check_alarms()

    @property
    def load(self) -> float:
        """Present Load, percent of maximum torque, signed (settable; reported, no dynamics)."""
        return self._load

    @load.setter
    def load(self, percent: float) -> None:
        if not -100.0 <= percent <= 100.0:
            raise SimulatorConfigError(f"load {percent} % is outside -100..100")
        self._load = float(percent)

    def inject_hardware_error(self, bits: int) -> None:
        """Force Hardware Error Status ``bits`` (X: Shutdown layout; AX: P1.0 ERR layout).

        The alarm latches (and shuts the servo down) only for bits enabled in Shutdown; it
        stays injected until :meth:`clear_injected_errors`; on X series only Reboot clears the
        latched status.
        """
        self._injected_hw |= bits
        self._check_alarms()

    def clear_injected_errors(self) -> None:
        """Withdraw every injected hardware condition (latched status stays until Reboot)."""
        self._injected_hw = 0
        self._check_alarms()

    # ------------------------------------------------------------------ time
    def sync(self, t: float) -> None:
        """Bring the servo to bus time ``t`` (s): Bus Watchdog, then motion is evaluated there."""
        if t > self.t:
            self.t = t
        mem = self.mem
        if self.is_x and mem[98] and not self.watchdog_tripped and mem[64] == 1:
            t_trip = self._last_comm + self.mem[98] * 0.020
            if self.t > t_trip:
                self._trip_watchdog(t_trip)

    @property
    def last_heard(self) -> float:
        """Bus time (s) of the last instruction this servo heard (what the watchdog times)."""
        return self._last_comm

    def heard(self, t: float) -> None:
        """An instruction for this servo arrived at ``t`` (s): restart the Bus Watchdog."""
        self._last_comm = t

    def _trip_watchdog(self, t_trip: float) -> None:
        p, _v, _done = self._profile.at(t_trip * 1000.0)
        self._m = p
        self._profile = prof.still(t_trip * 1000.0, p)
        self._step_goal = None
        self.watchdog_tripped = True
        self.watchdog_trip_time = t_trip
        self.mem[98] = 0xFF  # reads -1
        self._cache_t = -1.0

    # ------------------------------------------------------------------ alarms
    def _conditions(self) -> int:
        """Hardware conditions present now (X: Shutdown bit layout; AX: P1.0 ERR layout)."""
        if self.is_x:
            bits = self._injected_hw
            vmax, vmin = self._u(32, 2), self._u(34, 2)
            v10 = round(self._voltage * 10)
            if v10 > vmax or v10 < vmin:
                bits |= HW_VOLTAGE
            if self._temperature > self.mem[31]:
                bits |= HW_OVERHEAT
            return bits
        bits = self._injected_hw
        v10 = round(self._voltage * 10)
        if v10 > self.mem[13] or v10 < self.mem[12]:
            bits |= AX_VOLTAGE
        if self._temperature > self.mem[11]:
            bits |= AX_OVERHEAT
        return bits

    def _check_alarms(self) -> None:
        cond = self._conditions()
        if self.is_x:
            new = cond & self.mem[63] & ~self.hw_error
            if new:
                self.hw_error |= new
                self.mem[70] = self.hw_error
                self._torque_off()
        else:
            self.hw_error = cond
            if cond & self.mem[18] and self.mem[24]:
                self._torque_off()

    def alert(self) -> bool:
        """Whether status packets carry the Alert bit (X series: a latched hardware error)."""
        return self.is_x and self.hw_error != 0

    def p1_alarm_bits(self) -> int:
        """Protocol 1.0 ERR bits for the conditions present now."""
        if self.is_x:
            c = self._conditions()
            return ((AX_VOLTAGE if c & HW_VOLTAGE else 0) | (AX_OVERHEAT if c & HW_OVERHEAT else 0)
                    | (AX_OVERLOAD if c & HW_OVERLOAD else 0))
        return self.hw_error & 0x7F

    # ------------------------------------------------------------------ memory helpers
    def _u(self, addr: int, size: int) -> int:
        return int.from_bytes(self.mem[addr:addr + size], "little")

    def _s(self, addr: int, size: int) -> int:
        return _to_signed(self._u(addr, size), size)

    def _set(self, addr: int, size: int, value: int) -> None:
        self.mem[addr:addr + size] = _to_unsigned(int(value), size).to_bytes(size, "little")

    def _load_defaults(self, *, eeprom: bool, keep: tuple[int, ...] = ()) -> None:
        saved = {a: self.mem[a] for a in keep}
        for it in self.model.items:
            if it.addr < self.model.eeprom_end and not eeprom:
                continue
            self._set(it.addr, it.size, it.default)
        for a, v in saved.items():
            self.mem[a] = v

    # ------------------------------------------------------------------ motion state
    def _dir(self) -> int:
        return -1 if self.is_x and self.mem[10] & 1 else 1

    def _offset(self) -> int:
        """Homing Offset in effect: in Position Control Mode only -1024..1024 count, any other
        value is ignored (e-Manual, Homing Offset note)."""
        if not self.is_x:
            return 0
        off = _I32.unpack_from(self.mem, 20)[0]
        if self.mem[11] == 3 and not -1024 <= off <= 1024:
            return 0
        return off

    def _eval(self) -> None:
        t = self.t
        if self._cache_t == t:
            return
        profile = self._profile
        t_ms = t * 1000.0
        if t_ms >= profile.t_end:  # arrived (the common case between goals)
            self._pos, self._vel, self._done = profile.goal, 0.0, True
            self._step_goal = None
        else:
            # inside the first segment (the common case mid-move): Profile.at's sums, inline
            tau = t_ms - profile.t0
            dur, v0, a = profile.segments[0]
            if 0.0 < tau < dur:
                self._pos = profile.p0 + v0 * tau + 0.5 * a * tau * tau
                self._vel = v0 + a * tau
                self._done = False
            else:
                self._pos, self._vel, self._done = profile.at(t_ms)
        self._cache_t = t

    def _freeze(self) -> None:
        """Stop the motor where it is now (torque off, watchdog, mode change)."""
        self._eval()
        self._m = self._pos
        self._profile = prof.still(self.t * 1000.0, self._pos)
        self._step_goal = None
        self._cache_t = -1.0

    def _torque_off(self) -> None:
        if self.mem[self._torque_addr]:
            self._freeze()
            self.mem[self._torque_addr] = 0

    def _phys_from_present(self, present: float) -> float:
        return self._dir() * (present - self._offset())

    def _present_from_phys(self, m: float) -> float:
        return self._dir() * m + self._offset()

    def _reset_turn(self) -> None:
        """Reduce Present Position (without Homing Offset) into one rotation [0, 4096)."""
        if not self.is_x or self.mem[11] != 3:
            return
        self._freeze()
        raw = self._dir() * self._m
        self._m = self._dir() * (raw % _ONE_TURN)
        self._profile = prof.still(self.t * 1000.0, self._m)
        self._cache_t = -1.0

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
            self.mem[69] = 1 if self._registered else 0
        if not self.is_x and lo <= 44 < hi:
            self.mem[44] = 1 if self._registered else 0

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
            status = 1 if (mem[64] and mem[11] in _POS_MODES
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

    # ------------------------------------------------------------------ bus access
    def _present_position_bytes(self) -> bytes:
        """``bus_read(132, 4)``'s data on an X servo (never an error): Present Position at the
        last sync time, also stored in ``mem`` (the Sync Read hot path, without the checks;
        the profile evaluated inline as in :meth:`_eval`, without storing the evaluation)."""
        t = self.t
        if self._cache_t == t:
            pos = self._pos
        else:
            profile = self._profile
            t_ms = t * 1000.0
            if t_ms >= profile.t_end:
                pos = profile.goal
            else:
                tau = t_ms - profile.t0
                dur, v, a = profile.segments[0]
                if 0.0 < tau < dur:
                    pos = profile.p0 + v * tau + 0.5 * a * tau * tau
                else:
                    pos = profile.at(t_ms)[0]
        mem = self.mem
        off = _I32.unpack_from(mem, 20)[0]
        if off and mem[11] == 3 and not -1024 <= off <= 1024:
            off = 0  # ignored in Position Control Mode (see _offset)
        data = _I32.pack(round((-pos if mem[10] & 1 else pos) + off))
        mem[132:136] = data
        return data

    def bus_read(self, addr: int, length: int) -> tuple[int, bytes]:
        """READ of ``length`` bytes at ``addr`` at the last sync time -> (error, data).

        Every byte must belong to a defined item (else Access Error, no data).
        """
        end = addr + length
        if self.is_x and addr >= 120 and end <= 148 and length > 0:  # hot path: present values
            if addr >= 132 and end <= 136:  # Present Position alone
                data = self._present_position_bytes()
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
            for it, raw in items:
                err = self._check_item(it, raw)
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
        value = _to_signed(raw, it.size) if it.signed else raw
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

    def bus_write(self, addr: int, data: bytes) -> int:
        """Validate and apply a WRITE (all or nothing) -> error number."""
        if addr == 116 and len(data) == 4 and self.is_x:
            err = self._write_goal(_I32.unpack(data)[0])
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
            for it, raw in items:
                self._apply_item(it, raw)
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

    def _apply_x(self, addr: int, size: int, raw: int, it: Item) -> None:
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
            self._last_comm = self.t
        elif addr == 116:
            value = _to_signed(raw, 4)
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
            self._goal_velocity(_to_signed(raw, 4))
        elif addr == 7:
            self._set(addr, size, raw)
            if raw != old and self._on_id_change:
                self._on_id_change()
        else:
            self._set(addr, size, raw)
            if addr in (31, 32, 34, 63):
                self._check_alarms()

    def _write_goal(self, value: int) -> int:
        """The hot path: a 4-byte WRITE of Goal Position (same rules as the general path;
        the caller reports the accepted goal to ``on_goal``). Every Sync Write re-plans each
        servo here, so the common re-plan (torque on, a position mode, velocity-based
        rectangular profile: Profile Velocity set, Profile Acceleration 0) is done inline, as
        :meth:`_goal_position` would do it: one register unpack, the profile evaluated as in
        :meth:`_eval` without storing the evaluation."""
        if self.watchdog_tripped:
            return RANGE
        mem = self.mem
        (drive, mode, off, vlimit, pmax, pmin, torque, areg,
         vreg) = _GOAL_WRITE_REGS.unpack_from(mem, 10)
        if mode == 3:
            if not pmin <= value <= pmax:
                if self.goal_limit != "clamp":
                    return LIMIT
                value = pmin if value < pmin else pmax
        elif not -1048575 <= value <= 1048575:
            return RANGE
        _I32.pack_into(mem, 116, value)
        if not torque or areg or not vreg or drive & 0x04 or mode not in _POS_MODES:
            if not torque and drive & 0x08:
                mem[64] = 1
                self._freeze()
            self._goal_position(value)  # the general re-plan
            return OK
        t = self.t
        t_ms = t * 1000.0
        if self._cache_t == t:
            p0 = self._pos
        else:
            profile = self._profile
            if t_ms >= profile.t_end:
                p0 = profile.goal
            else:
                tau = t_ms - profile.t0
                dur, v, a = profile.segments[0]
                if 0.0 < tau < dur:
                    p0 = profile.p0 + v * tau + 0.5 * a * tau * tau
                else:
                    p0 = profile.at(t_ms)[0]
        if off and mode == 3 and not -1024 <= off <= 1024:
            off = 0  # ignored in Position Control Mode (see _offset)
        goal = -(value - off) if drive & 1 else value - off
        self._step_goal = None
        self._cache_t = -1.0
        if vlimit and vreg > vlimit:
            vreg = vlimit
        vmax = vreg * prof.VELOCITY_UNIT
        d = goal - p0
        if d:  # rectangular: constant velocity, no planning
            self._profile = prof.rectangular(t_ms, p0, abs(d) / vmax, vmax if d > 0 else -vmax,
                                             goal)
        else:
            self._profile = prof.still(t_ms, goal)
        return OK

    def _mode_reset(self) -> None:
        """Operating Mode changed: profiles to 0, goals to their limits (e-Manual)."""
        self._set(108, 4, 0)
        self._set(112, 4, 0)
        self._set(100, 2, self._u(36, 2))
        if "Goal Current" in self.model.by_name:
            self._set(102, 2, self._u(38, 2))
        self._set(104, 4, 0)

    def _goal_position(self, goal_present: int) -> None:
        """Re-plan for a new Goal Position (ticks, Present Position frame) from where the motor
        is now and how fast it moves (the hot path of every Sync Write: one register unpack, the
        profile evaluated inline as in :meth:`_eval`, without storing the evaluation)."""
        drive, mode, off, vlimit, torque, areg, vreg = _GOAL_REGS.unpack_from(self.mem, 10)
        if not torque or mode not in _POS_MODES:
            return
        t = self.t
        t_ms = t * 1000.0
        if self._cache_t == t:
            p0, v0 = self._pos, self._vel
        else:
            profile = self._profile
            if t_ms >= profile.t_end:
                p0, v0 = profile.goal, 0.0
            else:
                tau = t_ms - profile.t0
                dur, v, a = profile.segments[0]
                if 0.0 < tau < dur:
                    p0, v0 = profile.p0 + v * tau + 0.5 * a * tau * tau, v + a * tau
                else:
                    p0, v0, _done = profile.at(t_ms)
        if off and mode == 3 and not -1024 <= off <= 1024:
            off = 0  # ignored in Position Control Mode (see _offset)
        goal = -(goal_present - off) if drive & 1 else goal_present - off
        self._step_goal = None
        self._cache_t = -1.0
        if vreg == 0:
            self._step(t_ms, p0, goal, vlimit)
        elif drive & 0x04:  # time-based
            self._profile = prof.plan_time_based(t_ms, p0, v0, goal, float(vreg), float(areg))
        else:
            if vlimit and vreg > vlimit:
                vreg = vlimit
            if areg == 0 and goal != p0:  # rectangular: constant velocity, no planning
                vmax = vreg * prof.VELOCITY_UNIT
                d = goal - p0
                self._profile = prof.rectangular(t_ms, p0, abs(d) / vmax,
                                                 vmax if d > 0 else -vmax, goal)
            else:
                self._profile = prof.plan_velocity_based(
                    t_ms, p0, v0, goal, vreg * prof.VELOCITY_UNIT, areg * prof.ACCEL_UNIT)

    def _step(self, t_ms: float, p0: float, goal: float, vlimit: int) -> None:
        """Profile Velocity 0: the trajectory steps to the goal; the motor follows at the
        Velocity Limit (instantly when the limit is 0)."""
        if vlimit == 0 or goal == p0:
            self._m = goal
            self._profile = prof.still(t_ms, goal)
        else:
            p = prof.plan_velocity_based(t_ms, p0, 0.0, goal, vlimit * prof.VELOCITY_UNIT, 0.0)
            self._profile = prof.Profile(p.t0, p.p0, p.segments, p.goal, prof.NONE)
            self._step_goal = goal
        self._cache_t = -1.0

    def _goal_velocity(self, goal_vel: int) -> None:
        if not self.mem[64] or self.mem[11] != 1:
            return
        self._eval()
        t_ms = self.t * 1000.0
        v_target = self._dir() * goal_vel * prof.VELOCITY_UNIT
        acc = self._u(108, 4) * prof.ACCEL_UNIT
        v0 = self._vel
        segs: list[tuple[float, float, float]] = []
        if acc > 0.0 and v_target != v0:
            dur = abs(v_target - v0) / acc
            segs.append((dur, v0, math.copysign(acc, v_target - v0)))
        segs.append((math.inf, v_target, 0.0))
        self._profile = prof.Profile(t_ms, self._pos, tuple(segs), math.nan, prof.NONE)
        self._cache_t = -1.0

    def _apply_ax(self, addr: int, size: int, raw: int) -> None:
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

    def _ax_move(self) -> None:
        if not self.mem[24]:
            return
        self._eval()
        t_ms = self.t * 1000.0
        goal = float(self._u(30, 2))
        speed = self._u(32, 2) & 0x3FF
        v = (speed if speed else 1023) * AX_SPEED_UNIT
        if goal == self._pos:
            self._profile = prof.still(t_ms, goal)
        else:
            self._profile = prof.plan_velocity_based(t_ms, self._pos, 0.0, goal, v, 0.0)
        self._cache_t = -1.0

    # ------------------------------------------------------------------ instructions
    def reg_write(self, addr: int, data: bytes) -> int:
        """REG WRITE: validate now, store for ACTION -> error number."""
        err = self.check_write(addr, data)
        if err:
            return err
        self._registered = (addr, bytes(data))
        return OK

    def action(self) -> int:
        """ACTION: apply the registered write -> error number (Instruction Error if none)."""
        if self._registered is None:
            return INSTRUCTION
        addr, data = self._registered
        self._registered = None
        err = self.check_write(addr, data)
        if err:
            return err
        self.apply_write(addr, data)
        return OK

    def reboot(self) -> None:
        """REBOOT: RAM back to defaults, latched errors cleared, position into one turn."""
        self._freeze()
        self.mem[self._torque_addr] = 0
        self._load_defaults(eeprom=False)
        self.hw_error = 0
        self.watchdog_tripped = False
        self._registered = None
        self.boot_time = self.t
        self._last_comm = self.t
        self._step_goal = None
        if self.is_x:
            self.mem[70] = 0
            self._reset_turn()
            startup = self.mem[60]
            if startup & 0x02 and self._backup is not None:
                self.mem[64:] = self._backup[64:]
                self.mem[64] = 0
            self._check_alarms()
            if startup & 0x01 and not self.hw_error:
                self._apply_x(64, 1, 1, self.model.item("Torque Enable"))
        else:
            self._check_alarms()
        self._cache_t = -1.0

    def factory_reset(self, option: int) -> int:
        """FACTORY RESET (0xFF all, 0x01 all but ID, 0x02 all but ID and baud) -> error."""
        if self.is_x and self.mem[64]:
            return RESULT_FAIL
        keep: tuple[int, ...]
        if option == 0xFF:
            keep = ()
        elif option == 0x01:
            keep = (self._id_addr,)
        elif option == 0x02:
            keep = (self._id_addr, self._baud_addr)
        else:
            return RANGE
        old_id = self.id
        self._load_defaults(eeprom=True, keep=keep)
        self.reboot()
        if self.id != old_id and self._on_id_change:
            self._on_id_change()
        return OK

    def clear_multiturn(self) -> int:
        """CLEAR (multi-turn): Present Position back into one turn; Result Fail if moving."""
        self._eval()
        if not self._done or abs(self._vel) > 0.0:
            return RESULT_FAIL
        self._freeze()
        raw = self._dir() * self._m
        self._m = self._dir() * (raw % _ONE_TURN)
        self._profile = prof.still(self.t * 1000.0, self._m)
        self._cache_t = -1.0
        return OK

    def backup(self, restore: bool) -> int:
        """CONTROL TABLE BACKUP store / restore -> error (Result Fail with torque on)."""
        if self.mem[64]:
            return RESULT_FAIL
        if not restore:
            self._backup = bytes(self.mem)
            return OK
        if self._backup is None:
            return RESULT_FAIL
        old_id = self.id
        self.mem[:] = self._backup
        self.mem[64] = 0
        self._cache_t = -1.0
        if self.id != old_id and self._on_id_change:
            self._on_id_change()
        return OK

    def __repr__(self) -> str:
        return f"EmulatedServo({self.model.name}, id={self.id})"


AX_SPEED_UNIT = 0.111 * 1228.8 / 60000.0  # ticks/ms per Moving Speed unit (0.111 rev/min)
