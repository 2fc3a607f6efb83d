"""One emulated servo: its identity and settings, host-side access for tests, and the
instructions it executes whole (Reg Write / Action, Reboot, Factory Reset, Clear, Backup).

The servo is evaluated lazily: every bus access first calls :meth:`EmulatedServo.sync` with the
bus time, which runs the Bus Watchdog and evaluates the (analytic) motion profile at that time,
so no per-tick simulation is needed and a 10 s move costs nothing until someone reads it.

Error numbers are Protocol 2.0's (``RESULT_FAIL`` … ``ACCESS``, :mod:`simulator.registers`); the
Protocol 1.0 packet layer maps them onto its bitmask. Host-side helpers (:meth:`read`,
:meth:`poke`, the ``temperature``, ``voltage`` and ``load`` properties) bypass the bus rules,
for tests.

The class is put together from three parts, each in its own module: :class:`ControlTable`
(bus reads and writes, :mod:`simulator.servo_table`), :class:`ServoMotion` (profiles,
:mod:`simulator.servo_motion`) and :class:`ServoAlarms` (environment, alarms, Bus Watchdog,
:mod:`simulator.servo_alarms`). This class holds every slot; the parts hold none (the slots'
types are declared once, for the type checker, in :class:`simulator.servo_state.ServoState`).
Owns :class:`EmulatedServo`; must not import the bus, its dispatch, faults or config.
"""

from __future__ import annotations

from collections.abc import Callable

from simulator import profile as prof
from simulator.errors import SimulatorConfigError
from simulator.models import ServoModel
from simulator.registers import (
    INSTRUCTION,
    OK,
    ONE_TURN,
    RANGE,
    RESULT_FAIL,
    X_BAUDS,
    to_signed,
    to_unsigned,
)
from simulator.servo_alarms import ServoAlarms
from simulator.servo_motion import ServoMotion
from simulator.servo_table import ControlTable

__all__ = ["EmulatedServo"]


class EmulatedServo(ControlTable, ServoMotion, ServoAlarms):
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
        "_injected_hw", "_item_at", "_load", "_m", "_on_id_change", "_pos", "_profile", "_starts",
        "_step_goal", "_temperature", "_torque_addr", "_valid", "_vel", "_voltage", "boot_time",
        "goal_limit", "hw_error", "is_x", "last_heard", "mem", "model", "on_goal", "registered",
        "return_delay_addr", "status_level_addr", "t", "watchdog_trip_time", "watchdog_tripped",
    )

    def __init__(self, model: ServoModel, servo_id: int, *, baudrate: int,
                 position: float | None = None, goal_limit: str = "error",
                 on_id_change: Callable[[], None] | None = None) -> None:
        self.model = model
        self.is_x = model.protocol == 2.0
        self._on_id_change = on_id_change
        self.on_goal = None  # called with each accepted goal
        self.goal_limit = goal_limit
        size = model.table_size
        self.mem = bytearray(size)
        valid = bytearray(size)
        starts = bytearray(size)
        ends = bytearray(size + 1)
        self._item_at = [None] * size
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
        # where Return Delay Time and Status Return Level sit in ``mem`` (the bus reads them there)
        self.return_delay_addr = model.item("Return Delay Time").addr
        self.status_level_addr = model.item("Status Return Level").addr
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
        self.last_heard = 0.0  # bus time (s) of the last instruction heard (the watchdog's start)
        self.hw_error = 0
        self.watchdog_tripped = False
        self.watchdog_trip_time = None  # bus time (s) of the last trip
        self.registered = None  # REG WRITE awaiting ACTION: addr, data
        self._backup = None
        self._step_goal = None  # trajectory register value during a step move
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
        return self.mem[self.return_delay_addr] * 2e-6

    @property
    def status_return_level(self) -> int:
        """Status Return Level (0 ping only, 1 ping + read, 2 all)."""
        return self.mem[self.status_level_addr]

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
        return to_signed(raw, size) if signed else raw

    def poke(self, addr: int, size: int, value: int) -> None:
        """Store ``value`` at ``addr`` (``size`` bytes) without rules or side effects.

        Values of computed items (present position, moving, …) are overwritten on the next read.
        """
        self._check_span(addr, size)
        lo, hi = -(1 << (8 * size - 1)), (1 << (8 * size)) - 1
        if not lo <= value <= hi:
            raise SimulatorConfigError(f"poke value {value} does not fit in {size} bytes")
        self.mem[addr:addr + size] = to_unsigned(value, size).to_bytes(size, "little")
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


    # ------------------------------------------------------------------ instructions
    def reg_write(self, addr: int, data: bytes) -> int:
        """REG WRITE: validate now, store for ACTION -> error number."""
        err = self.check_write(addr, data)
        if err:
            return err
        self.registered = (addr, bytes(data))
        return OK

    def action(self) -> int:
        """ACTION: apply the registered write -> error number (Instruction Error if none)."""
        if self.registered is None:
            return INSTRUCTION
        addr, data = self.registered
        self.registered = None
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
        self.registered = None
        self.boot_time = self.t
        self.last_heard = self.t
        self._step_goal = None
        if self.is_x:
            self.mem[70] = 0
            self._reset_turn(always=True)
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
        self._m = self._dir() * (raw % ONE_TURN)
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
