"""The simulated Dynamixel bus: emulated servos behind one byte stream, on an injected clock.

A transport hands the bus the bytes it received and when (:meth:`SimulatedBus.receive`); the bus
parses them (Protocol 2.0 or 1.0), lets each addressed servo execute the instruction as the
e-Manual says, and returns the status packets with the time each one starts on the wire:
Return Delay Time after the end of the instruction (or of the previous servo's status packet),
plus injected delays. Nothing here sleeps; transports decide how to honour the times.
"""

from __future__ import annotations

import struct
import tomllib
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from simulator import framing
from simulator.checksum import _TABLE as _CRC_TABLE
from simulator.checksum import crc16, position_tables, register_tables, zero_run
from simulator.clock import VirtualClock
from simulator.errors import SimulatorConfigError
from simulator.faults import Faults
from simulator.models import model_by_name
from simulator.recorder import GoalRecord, InstructionRecord, Recorder
from simulator.servo import (
    ACCESS,
    CRC,
    INSTRUCTION,
    LENGTH,
    LIMIT,
    OK,
    RANGE,
    RESULT_FAIL,
    EmulatedServo,
)

__all__ = ["SimulatedBus"]

_I32 = struct.Struct("<i")
_GOAL_PAIRS: dict[int, struct.Struct] = {}  # Sync Write params length -> "<4xBiBi…"
_GOAL_HEAD = b"\x74\x00\x04\x00"  # Sync Write params: Goal Position (116), 4 bytes
# Fast Sync Read segments of 4 data bytes (ERR ID D0-D3, then their CRC): see checksum.py
_SEG4 = struct.Struct("<BB4sH").pack
_SEG4_P = position_tables(6)
_SEG4_RUN = register_tables(lambda r: zero_run(r, 6))
_CRC_FEEDBACK = register_tables(lambda r: crc16(bytes((r & 0xFF, r >> 8)), r))
# a segment's CRC fed back, then the next segment's six bytes as zeros: what the running CRC
# does between two Present Position segments, one (hi, lo) table pair
_SEG4_NEXT = register_tables(lambda r: zero_run(crc16(bytes((r & 0xFF, r >> 8)), r), 6))
_POSITION_HEAD = b"\x84\x00\x04\x00"  # Sync Read params: Present Position (132), 4 bytes

BROADCAST = 0xFE
# Protocol 2.0 instructions
PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET, REBOOT, CLEAR, BACKUP = (
    0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08, 0x10, 0x20)
STATUS = 0x55
SYNC_READ, SYNC_WRITE, FAST_SYNC_READ = 0x82, 0x83, 0x8A
BULK_READ, BULK_WRITE, FAST_BULK_READ = 0x92, 0x93, 0x9A
FAST_MIN_FW = 45  # X430/540 firmware that knows Fast Sync/Bulk Read (e-Manual)
_READ_KIND = frozenset({READ, SYNC_READ, FAST_SYNC_READ, BULK_READ, FAST_BULK_READ})
_CLEAR_KEY = b"\x01\x44\x58\x4c\x22"
_BACKUP_KEY = b"\x43\x54\x52\x4c"
# Protocol 1.0 ERR bits for the 2.0 error numbers
_P1_ERR = {OK: 0, RESULT_FAIL: 0x08, INSTRUCTION: 0x40, CRC: 0x10, RANGE: 0x08,
           LENGTH: 0x08, LIMIT: 0x02, ACCESS: 0x08}


def _replies(servo: EmulatedServo, inst: int) -> bool:
    """Status Return Level: 0 = Ping only, 1 = Ping and reads, 2 = everything."""
    if inst == PING:
        return True
    level = servo.status_return_level
    return level >= 2 or (level == 1 and inst in _READ_KIND)


class SimulatedBus:
    """Emulated servos on one bus.

    Parameters
    ----------
    servos : mapping or iterable of (id, model name)
        The servos on the bus, e.g. ``{1: "XM430-W350", 2: "XM430-W350"}``.
    baudrate : int
        Baud rate the servos are set to, bps (their Baud Rate register).
    protocol : float
        1.0 or 2.0: the protocol every servo speaks.
    clock : object or None
        Any clock with ``now() -> s``; default a fresh :class:`simulator.VirtualClock`.
    goal_limit : str
        ``"error"`` (Goal Position outside the limits → Data Limit Error) or ``"clamp"``.
    fast_read_missing : str
        What a Fast Sync/Bulk Read reply looks like when a listed servo is absent:
        ``"truncate"`` (the packet stops before its segment) or ``"silent"`` (nothing at all).
    positions : mapping of id -> ticks, or None
        Initial Present Position per ID (default: mid-range).
    wire_timing : bool
        For wall-clock servers: whether replies wait for their wire time + Return Delay Time.
    seed : int
        Seed of the fault injector's random generator.
    unstuffed : str
        An instruction with an unstuffed ``FF FF FD`` in its parameters (what the Python SDK
        sends, reference §1.6 B1): ``"resync"`` — the servos take it for a new header and the
        packet is lost, as a real servo would — or ``"accept"`` it by its LEN.
    """

    def __init__(self, servos: Mapping[int, str] | Iterable[tuple[int, str]], *,
                 baudrate: int = 1_000_000, protocol: float = 2.0, clock: Any = None,
                 goal_limit: str = "error", fast_read_missing: str = "truncate",
                 positions: Mapping[int, float] | None = None, wire_timing: bool = True,
                 seed: int = 0, unstuffed: str = "resync") -> None:
        if protocol not in (1.0, 2.0):
            raise SimulatorConfigError(f"protocol {protocol!r} must be 1.0 or 2.0")
        if goal_limit not in ("error", "clamp"):
            raise SimulatorConfigError(f"goal_limit {goal_limit!r} must be 'error' or 'clamp'")
        if unstuffed not in ("resync", "accept"):
            raise SimulatorConfigError(f"unstuffed {unstuffed!r} must be 'resync' or 'accept'")
        if fast_read_missing not in ("truncate", "silent"):
            raise SimulatorConfigError(
                f"fast_read_missing {fast_read_missing!r} must be 'truncate' or 'silent'")
        self.protocol = float(protocol)
        self.baudrate = int(baudrate)
        self.clock = VirtualClock() if clock is None else clock
        self.fast_read_missing = fast_read_missing
        self.wire_timing = bool(wire_timing)
        self.recorder = Recorder()
        self.faults = Faults(self, seed)
        self.servos: list[EmulatedServo] = []
        items = servos.items() if isinstance(servos, Mapping) else servos
        positions = positions or {}
        t0 = self.clock.now()
        for servo_id, model_name in items:
            try:
                model = model_by_name(model_name)
            except KeyError as exc:
                raise SimulatorConfigError(str(exc.args[0])) from None
            if model.protocol == 1.0 and self.protocol != 1.0:
                raise SimulatorConfigError(
                    f"{model.name} (ID {servo_id}) speaks Protocol 1.0 only, not {protocol}")
            id_max = 252 if model.protocol == 2.0 else 253
            if not isinstance(servo_id, int) or not 0 <= servo_id <= id_max:
                raise SimulatorConfigError(f"servo ID {servo_id!r} must be 0..{id_max}")
            if any(s.id == servo_id for s in self.servos):
                raise SimulatorConfigError(f"servo ID {servo_id} appears twice")
            servo = EmulatedServo(model, servo_id, baudrate=self.baudrate,
                                  position=positions.get(servo_id), goal_limit=goal_limit,
                                  on_id_change=self._invalidate)
            servo.on_goal = self._goal_written
            if model.protocol == 2.0:
                servo.mem[13] = 2 if self.protocol == 2.0 else 1
            servo.t = servo.boot_time = servo._last_comm = t0
            self.servos.append(servo)
        if not self.servos:
            raise SimulatorConfigError("a bus needs at least one servo")
        self._parser: framing.Parser1 | framing.Parser2 = (
            framing.Parser2(unstuffed) if self.protocol == 2.0 else framing.Parser1())
        self._handle = self._handle2 if self.protocol == 2.0 else self._handle1
        self._hearing_baud, self._hearing_version = -1.0, -1  # what _hearing was built for
        self._version = 0
        self._hearing: dict[int, EmulatedServo] = {}
        self._read_lists: dict[bytes, list[tuple[int, int, int]]] = {}  # Sync Read params
        self._inst = 0  # instruction being executed (for the goal recorder)
        self._fast_heads: dict[tuple[int, int], tuple[bytes, int]] = {}  # header, its CRC
        # Fast Sync Read of Present Position: params length -> (header, CRC six bytes on)
        self._position_heads: dict[int, tuple[bytes, int]] = {}
        self.packets_handled = 0

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_toml(cls, path: str | Path, *, clock: Any = None) -> SimulatedBus:
        """A bus described by the TOML file at ``path`` (see :meth:`from_mapping`)."""
        p = Path(path)
        try:
            with p.open("rb") as fh:
                data = tomllib.load(fh)
        except OSError as exc:
            raise SimulatorConfigError(f"cannot read the file: {exc.strerror}",
                                       path=str(p)) from None
        except tomllib.TOMLDecodeError as exc:
            raise SimulatorConfigError(f"not valid TOML: {exc}", path=str(p)) from None
        return cls.from_mapping(data, source=str(p), clock=clock)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], *, source: str = "<mapping>",
                     clock: Any = None) -> SimulatedBus:
        """A bus from a parsed gimbal description.

        Reads ``[bus].baudrate``, ``[bus].protocol``, every ``[[joint]]``'s ``id`` and
        ``model`` (and ``zero_tick``, the initial position), and the optional ``[simulator]``
        section: ``wire_timing``, ``goal_limit``, ``fast_read_missing``, ``unstuffed``, ``seed``,
        ``initial_position`` (table ID -> ticks) and ``[[simulator.faults]]`` rules.
        Bad values raise :class:`SimulatorConfigError` naming ``source`` and the key.
        """
        from simulator.config import parse_mapping

        spec = parse_mapping(data, source)
        bus = cls(spec.servos, baudrate=spec.baudrate, protocol=spec.protocol, clock=clock,
                  goal_limit=spec.goal_limit, fast_read_missing=spec.fast_read_missing,
                  positions=spec.positions, wire_timing=spec.wire_timing, seed=spec.seed,
                  unstuffed=spec.unstuffed)
        spec.install_faults(bus)
        return bus

    # ------------------------------------------------------------------ host API
    def servo(self, servo_id: int) -> EmulatedServo:
        """The emulated servo that currently has ID ``servo_id``, synced to ``clock.now()``."""
        for s in self.servos:
            if s.id == servo_id:
                s.sync(self.clock.now())
                return s
        raise SimulatorConfigError(
            f"no servo with ID {servo_id} on the bus (IDs: {[s.id for s in self.servos]})")

    def byte_time(self, baudrate: float | None = None) -> float:
        """Wire time of one byte (10 bits: start, 8 data, stop), s."""
        return 10.0 / (baudrate or self.baudrate)

    def exchange(self, data: bytes, baudrate: float | None = None) -> bytes:
        """Feed ``data`` at ``clock.now()`` and return every reply byte, concatenated.

        No time passes; for byte-level tests (e-Manual packet vectors).
        """
        t = self.clock.now()
        return b"".join(pkt for _t, pkt in self.receive(data, t, t, baudrate))

    def receive(self, data: bytes, t_first: float, t_last: float,
                baudrate: float | None = None) -> list[tuple[float, bytes]]:
        """Bytes ``data`` arrived (first byte at ``t_first``, last at ``t_last``, s) at
        ``baudrate`` (bps; servos at another baud rate hear nothing).

        Returns the status packets as (time their first byte goes out on the wire, s; bytes),
        in order. Never raises on bad bus input.
        """
        baud = float(baudrate or self.baudrate)
        faults = self.faults
        if faults.active and faults.instruction_rules:
            data = faults.on_instruction(data)
        packets = self._parser.feed(data, t_first, t_last)
        if not packets:
            return []
        if baud != self._hearing_baud or self._version != self._hearing_version:
            self._rebuild(baud)
        recorder = self.recorder
        out: list[tuple[float, bytes]] = []
        t = t_last
        for pkt in packets:
            self.packets_handled += 1
            if recorder.enabled:
                recorder.instructions.append(InstructionRecord(
                    t_last, pkt.servo_id, pkt.instruction, pkt.params, pkt.ok))
            self._inst = pkt.instruction
            replies = self._handle(pkt, t_last)
            if not replies:  # a write: nothing to time
                continue
            bt = 10.0 / baud
            for servo, reply in replies:
                t += servo.mem[servo._rdt_addr] * 2e-6  # Return Delay Time
                if faults.active:
                    sent, extra = faults.on_reply(servo.id, reply)
                    t += extra
                    if sent:
                        out.append((t, sent))
                else:
                    out.append((t, reply))
                t += len(reply) * bt
        return out

    # ------------------------------------------------------------------ internals
    def _invalidate(self) -> None:
        self._version += 1

    def _rebuild(self, baud: float) -> None:
        proto = self.protocol
        self._hearing = {s.id: s for s in self.servos
                         if s.hears(baud) and s.protocol_type == proto}
        self._hearing_baud, self._hearing_version = baud, self._version

    def _target(self, servo_id: int) -> EmulatedServo | None:
        servo = self._hearing.get(servo_id)
        if servo is None:
            return None
        faults = self.faults
        if faults.active and servo_id in faults.absent:
            return None
        return servo

    def _all(self) -> list[EmulatedServo]:
        return [s for i, s in sorted(self._hearing.items())
                if not (self.faults.active and i in self.faults.absent)]

    def _may_reply(self, servo: EmulatedServo) -> bool:
        faults = self.faults
        return not (faults.active and faults.silent and faults.is_silent(servo.id))

    def _status(self, servo: EmulatedServo, err: int, params: bytes = b"",
                reply_id: int | None = None) -> bytes:
        """A status packet of ``servo``; ``reply_id``: the ID the instruction addressed (an ID
        write answers under the old ID, the one the host waits for)."""
        sid = servo.id if reply_id is None else reply_id
        if self.protocol == 2.0:
            return framing.status2(sid, err | (0x80 if servo.alert() else 0), params)
        return framing.status1(sid, _P1_ERR[err] | servo.p1_alarm_bits(), params)

    def _goal_written(self, servo: EmulatedServo, value: int) -> None:
        """Called by a servo for every Goal Position it accepts (any instruction, any path)."""
        if self.recorder.enabled:
            self.recorder.goals.append(GoalRecord(servo.t, servo.id, value, self._inst))

    def _after_write(self, servo: EmulatedServo, addr: int, n: int, inst: int, t: float) -> None:
        if addr < servo.model.eeprom_end:
            self._version += 1

    def _write(self, servo: EmulatedServo, addr: int, data: bytes, inst: int, t: float) -> int:
        err = servo.bus_write(addr, data)
        if err == OK:
            self._after_write(servo, addr, len(data), inst, t)
        return err

    # ------------------------------------------------------------------ Protocol 2.0
    def _handle2(self, pkt: framing.Packet, t: float) -> list[tuple[EmulatedServo, bytes]]:
        sid, inst, params, ok = pkt
        if inst == STATUS:
            return []
        if not ok:
            servo = self._target(sid)
            if servo is None:
                return []
            servo.sync(t)
            if _replies(servo, inst) and self._may_reply(servo):
                return [(servo, self._status(servo, CRC))]
            return []
        if sid == BROADCAST:
            if inst == SYNC_WRITE:  # the controller's every cycle: straight there
                if params[:4] == _GOAL_HEAD and len(params) % 5 == 4 and len(params) > 4:
                    self._sync_write_goals(params, t)
                else:
                    self._sync_write(params, t, True)
                return []
            if inst in (SYNC_READ, FAST_SYNC_READ):  # and the same read every cycle
                reads = self._read_lists.get(params)
                if reads is not None:
                    if inst == SYNC_READ:
                        return self._reads(reads, t)
                    if params[:4] == _POSITION_HEAD:
                        return self._fast_positions(params, t)
                    return self._fast_reads(reads, t, True)
            return self._broadcast2(inst, params, t)
        servo = self._target(sid)
        if servo is None:
            return []
        err, out = self._unicast(servo, sid, inst, params, t, self._unicast2)
        if inst == REBOOT and err == OK:
            servo.reboot()
            self._version += 1
        elif inst == FACTORY_RESET and err == OK:
            servo.factory_reset(params[0] if params else 0xFF)
            self._version += 1
        return out

    def _unicast2(self, servo: EmulatedServo, inst: int, params: bytes,
                  t: float) -> tuple[int | None, bytes]:
        """Execute a unicast instruction -> (error number or None for no reply, params)."""
        n = len(params)
        if inst == PING:
            return OK, servo.mem[0:2] + servo.mem[6:7]
        if inst == READ:
            if n != 4:
                return LENGTH, b""
            addr = params[0] | (params[1] << 8)
            err, data = servo.bus_read(addr, params[2] | (params[3] << 8))
            return err, data
        if inst == WRITE:
            if n < 3:
                return LENGTH, b""
            return self._write(servo, params[0] | (params[1] << 8), params[2:], inst, t), b""
        if inst == REG_WRITE:
            if n < 3:
                return LENGTH, b""
            return servo.reg_write(params[0] | (params[1] << 8), params[2:]), b""
        if inst == ACTION:
            reg = servo._registered
            err = servo.action()
            if err == OK and reg is not None:
                self._after_write(servo, reg[0], len(reg[1]), inst, t)
            return err, b""
        if inst == REBOOT:
            return OK, b""  # executed by the caller after the status is built
        if inst == FACTORY_RESET:
            option = params[0] if params else 0xFF
            if option not in (0x01, 0x02, 0xFF):
                return RANGE, b""
            if servo.mem[64]:
                return RESULT_FAIL, b""
            return OK, b""
        if inst == CLEAR:
            if params != _CLEAR_KEY:
                return RANGE if n == 5 else LENGTH, b""
            return servo.clear_multiturn(), b""
        if inst == BACKUP:
            if n != 5 or params[1:] != _BACKUP_KEY or params[0] not in (1, 2):
                return RANGE if n == 5 else LENGTH, b""
            return servo.backup(restore=params[0] == 2), b""
        if inst in (SYNC_READ, SYNC_WRITE, FAST_SYNC_READ, BULK_READ, BULK_WRITE,
                    FAST_BULK_READ):
            return None, b""  # broadcast-only instructions: ignored when unicast
        return INSTRUCTION, b""

    def _broadcast2(self, inst: int, params: bytes, t: float) -> list[tuple[EmulatedServo, bytes]]:
        if inst == SYNC_WRITE:
            self._sync_write(params, t, True)
            return []
        if inst in (SYNC_READ, FAST_SYNC_READ):
            reads = self._read_lists.get(params)
            if reads is None:
                if len(params) < 5:
                    return []
                addr = params[0] | (params[1] << 8)
                length = params[2] | (params[3] << 8)
                reads = [(i, addr, length) for i in params[4:]]
                if len(self._read_lists) > 256:
                    self._read_lists.clear()
                self._read_lists[params] = reads
            if inst == SYNC_READ:
                return self._reads(reads, t)
            return self._fast_reads(reads, t, True)
        if inst in (BULK_READ, FAST_BULK_READ):
            if len(params) % 5 or not params:
                return []
            reads = [(params[k], params[k + 1] | (params[k + 2] << 8),
                      params[k + 3] | (params[k + 4] << 8)) for k in range(0, len(params), 5)]
            if len({r[0] for r in reads}) != len(reads):
                return []  # each ID may appear once
            if inst == BULK_READ:
                return self._reads(reads, t)
            return self._fast_reads(reads, t)
        if inst == BULK_WRITE:
            self._bulk_write(params, t)
            return []
        servos = self._all()
        if inst == PING:
            out = []
            for s in servos:
                s.sync(t)
                s.heard(t)
                if self._may_reply(s):
                    out.append((s, self._status(s, OK, s.mem[0:2] + s.mem[6:7])))
            return out
        if inst == FACTORY_RESET and params[:1] == b"\xff":
            return []  # broadcast factory reset of everything is ignored (FW 42+)
        for s in servos:
            s.sync(t)
            s.heard(t)
            err, _ = self._unicast2(s, inst, params, t)
            if err == OK and inst == REBOOT:
                s.reboot()
                self._version += 1
            elif err == OK and inst == FACTORY_RESET:
                s.factory_reset(params[0] if params else 0xFF)
                self._version += 1
        return []

    def _sync_write(self, params: bytes, t: float, two: bool) -> None:
        head = 4 if two else 2
        if len(params) < head + 1:
            return
        if two:
            addr, length = params[0] | (params[1] << 8), params[2] | (params[3] << 8)
        else:
            addr, length = params[0], params[1]
        stride = length + 1
        body = params[head:]
        if length == 0 or len(body) % stride:
            return  # malformed: no servo can tell where its data is
        if two and addr == 116 and length == 4:  # Goal Position: the hot path
            self._sync_write_goals(params, t)
            return
        hearing = self._hearing
        faults = self.faults
        checks = faults.active
        for k in range(0, len(body), stride):
            sid = body[k]
            servo = hearing.get(sid)
            if servo is None or (checks and sid in faults.absent):
                continue
            if servo.is_x and servo.mem[98]:
                servo.sync(t)  # the Bus Watchdog may trip first
            elif t > servo.t:
                servo.t = t
            servo._last_comm = t
            if servo.bus_write(addr, body[k + 1:k + stride]) == OK and (
                    addr < servo.model.eeprom_end):
                self._version += 1

    def _sync_write_goals(self, params: bytes, t: float) -> None:
        """Sync Write of Goal Position (4 bytes; ``params`` from the address on, well formed):
        the (ID, goal) pairs unpacked in one go."""
        pairs = _GOAL_PAIRS.get(len(params))
        if pairs is None:
            pairs = _GOAL_PAIRS[len(params)] = struct.Struct(
                "<4x" + "Bi" * (len(params) // 5))
        values = pairs.unpack(params)
        hearing = self._hearing
        faults = self.faults
        checks = faults.active
        record = self.recorder.enabled
        for sid, value in zip(values[0::2], values[1::2], strict=True):
            servo = hearing.get(sid)
            if servo is None or (checks and sid in faults.absent):
                continue
            if servo.is_x and servo.mem[98]:
                servo.sync(t)  # the Bus Watchdog may trip first
            elif t > servo.t:
                servo.t = t
            servo._last_comm = t
            if servo.is_x:
                if servo._write_goal(value) == OK and record:
                    self._goal_written(servo, _I32.unpack_from(servo.mem, 116)[0])
            else:
                self._write(servo, 116, _I32.pack(value), SYNC_WRITE, t)

    def _bulk_write(self, params: bytes, t: float) -> None:
        k, n = 0, len(params)
        blocks = []
        while k < n:
            if k + 5 > n:
                return
            sid = params[k]
            addr = params[k + 1] | (params[k + 2] << 8)
            length = params[k + 3] | (params[k + 4] << 8)
            data = params[k + 5:k + 5 + length]
            if len(data) != length:
                return
            blocks.append((sid, addr, data))
            k += 5 + length
        for sid, addr, data in blocks:
            servo = self._target(sid)
            if servo is None:
                continue
            servo.sync(t)
            servo.heard(t)
            self._write(servo, addr, data, BULK_WRITE, t)

    def _reads(self, reads: list[tuple[int, int, int]],
               t: float) -> list[tuple[EmulatedServo, bytes]]:
        """Sync/Bulk Read: one status per listed servo, in the listed order (the hot path)."""
        out = []
        hearing = self._hearing
        faults = self.faults
        checks = faults.active
        two = self.protocol == 2.0
        status2, status2_4 = framing.status2, framing.status2_4
        for sid, addr, length in reads:
            servo = hearing.get(sid)
            if servo is None or (checks and sid in faults.absent):
                continue
            mem = servo.mem
            if servo.is_x and mem[98]:
                servo.sync(t)  # the Bus Watchdog may trip first
            elif t > servo.t:
                servo.t = t
            servo._last_comm = t
            if mem[servo._srl_addr] < 1 or (checks and not self._may_reply(servo)):
                continue
            if two:
                if addr == 132 and length == 4 and servo.is_x:  # Present Position, unchecked
                    data = servo._present_position_bytes()
                    out.append((servo, status2_4(sid, 0x80 if servo.hw_error else OK, data)))
                    continue
                err, data = servo.bus_read(addr, length)
                if servo.hw_error:
                    err |= 0x80
                out.append((servo, status2_4(sid, err, data) if len(data) == 4
                            else status2(sid, err, data)))
            else:
                err, data = servo.bus_read(addr, length)
                out.append((servo, self._status(servo, err, data, sid)))
        return out

    def _fast_reads(self, reads: list[tuple[int, int, int]], t: float,
                    same_length: bool = False) -> list[tuple[EmulatedServo, bytes]]:
        """Fast Sync/Bulk Read: one packet (ID 0xFE), segments ERR ID data CRC, the CRC of each
        segment cumulative over the packet so far; no byte stuffing."""
        # Sync Read: every segment has the same length, so the header can be cached
        key = (len(reads), reads[0][2]) if same_length else None
        head = self._fast_heads.get(key) if key else None
        if head is None:
            length = 1 + sum(4 + r[2] for r in reads)
            if length > framing.MAX_LEN2 or not all(r[2] for r in reads):
                return []  # a reply no servo could build (zero or oversized data)
            h = b"\xff\xff\xfd\x00\xfe" + bytes((length & 0xFF, length >> 8, STATUS))
            head = (h, crc16(h))
            if key:
                if len(self._fast_heads) > 256:
                    self._fast_heads.clear()
                self._fast_heads[key] = head
        pkt = bytearray(head[0])
        crc = head[1]
        first: EmulatedServo | None = None
        complete = True
        hearing = self._hearing
        faults = self.faults
        checks = faults.active
        table = _CRC_TABLE
        p0, p1, p2, p3, p4, p5 = _SEG4_P
        (z6hi, z6lo), (fb_hi, fb_lo) = _SEG4_RUN, _CRC_FEEDBACK
        for sid, addr, n in reads:
            servo = hearing.get(sid)
            if servo is None or (checks and sid in faults.absent):
                complete = False
                break
            mem = servo.mem
            if servo.is_x and mem[98]:
                servo.sync(t)  # the Bus Watchdog may trip first
            elif t > servo.t:
                servo.t = t
            servo._last_comm = t
            if (mem[servo._srl_addr] < 1 or mem[6] < FAST_MIN_FW
                    or (checks and not self._may_reply(servo))):
                complete = False
                break
            if addr == 132 and n == 4 and servo.is_x:  # Present Position, unchecked
                err, data = OK, servo._present_position_bytes()
            else:
                err, data = servo.bus_read(addr, n)
                if err:
                    data = bytes(n)
            if servo.hw_error:
                err |= 0x80
            if first is None:
                first = servo
            if n == 4:  # ERR ID and 4 bytes (Present Position): the CRC without a loop
                crc = (z6hi[crc >> 8] ^ z6lo[crc & 0xFF] ^ p5[err] ^ p4[sid] ^ p3[data[0]]
                       ^ p2[data[1]] ^ p1[data[2]] ^ p0[data[3]])
                pkt += _SEG4(err, sid, data, crc)
                crc = fb_hi[crc >> 8] ^ fb_lo[crc & 0xFF]  # the segment CRC counts too
                continue
            seg = bytes((err, sid)) + data
            if n <= 8:  # short segment: the CRC byte loop inline
                for b in seg:
                    crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ b]
            else:
                crc = crc16(seg, crc)
            lo, hi = crc & 0xFF, crc >> 8
            pkt += seg
            pkt.append(lo)
            pkt.append(hi)
            crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ lo]  # the segment CRC counts too
            crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ hi]
        if first is None or (not complete and self.fast_read_missing == "silent"):
            return []
        return [(first, bytes(pkt))]

    def _fast_positions(self, params: bytes, t: float) -> list[tuple[EmulatedServo, bytes]]:
        """``_fast_reads`` of Present Position (4 bytes) from every ID in ``params[4:]`` (the
        controller's Fast Sync Read, every cycle): the same packet, each segment's CRC from
        byte-position tables, with the previous segment's CRC fed back through one table pair.
        Every servo of a Protocol 2.0 bus is an X series servo."""
        head = self._position_heads.get(len(params))
        if head is None:
            length = 1 + 8 * (len(params) - 4)
            if length > framing.MAX_LEN2:
                return []  # a reply no servo could build
            h = b"\xff\xff\xfd\x00\xfe" + bytes((length & 0xFF, length >> 8, STATUS))
            head = self._position_heads[len(params)] = (h, zero_run(crc16(h), 6))
        parts = [head[0]]
        run = head[1]  # the CRC register after the bytes so far and six zero bytes
        first: EmulatedServo | None = None
        complete = True
        hearing = self._hearing
        faults = self.faults
        checks = faults.active
        p0, p1, p2, p3, p4, p5 = _SEG4_P
        next_hi, next_lo = _SEG4_NEXT
        for sid in params[4:]:
            servo = hearing.get(sid)
            if servo is None or (checks and sid in faults.absent):
                complete = False
                break
            mem = servo.mem
            if mem[98]:
                servo.sync(t)  # the Bus Watchdog may trip first
            elif t > servo.t:
                servo.t = t
            servo._last_comm = t
            if (mem[servo._srl_addr] < 1 or mem[6] < FAST_MIN_FW
                    or (checks and not self._may_reply(servo))):
                complete = False
                break
            data = servo._present_position_bytes()
            err = 0x80 if servo.hw_error else OK
            if first is None:
                first = servo
            crc = (run ^ p5[err] ^ p4[sid] ^ p3[data[0]] ^ p2[data[1]] ^ p1[data[2]]
                   ^ p0[data[3]])
            parts.append(_SEG4(err, sid, data, crc))
            run = next_hi[crc >> 8] ^ next_lo[crc & 0xFF]
        if first is None or (not complete and self.fast_read_missing == "silent"):
            return []
        return [(first, b"".join(parts))]

    # ------------------------------------------------------------------ Protocol 1.0
    def _handle1(self, pkt: framing.Packet, t: float) -> list[tuple[EmulatedServo, bytes]]:
        sid, inst, params = pkt.servo_id, pkt.instruction, pkt.params
        if not pkt.ok:
            servo = self._target(sid)
            if servo is None:
                return []
            servo.sync(t)
            if _replies(servo, inst) and self._may_reply(servo):
                return [(servo, framing.status1(servo.id, 0x10 | servo.p1_alarm_bits()))]
            return []
        if sid == BROADCAST:
            if inst == SYNC_WRITE:
                self._sync_write(params, t, False)
                return []
            if inst == BULK_READ:
                return self._bulk_read1(params, t)
            for s in self._all():
                s.sync(t)
                s.heard(t)
                if self._unicast1(s, inst, params, t)[0] == OK and inst == FACTORY_RESET:
                    s.factory_reset(0xFF)
                    self._version += 1
            return []
        servo = self._target(sid)
        if servo is None:
            return []
        err, out = self._unicast(servo, sid, inst, params, t, self._unicast1)
        if inst == FACTORY_RESET and err == OK:
            servo.factory_reset(0xFF)  # after the status: it still carries the old ID
            self._version += 1
        return out

    def _unicast(self, servo: EmulatedServo, sid: int, inst: int, params: bytes, t: float,
                 handler: Callable[[EmulatedServo, int, bytes, float],
                                   tuple[int | None, bytes]],
                 ) -> tuple[int | None, list[tuple[EmulatedServo, bytes]]]:
        """One instruction addressed to ``servo`` (either protocol's ``handler``): its error
        number, and its status packet when the servo answers this instruction."""
        servo.sync(t)
        servo.heard(t)
        err, data = handler(servo, inst, params, t)
        out = []
        if err is not None and _replies(servo, inst) and self._may_reply(servo):
            out.append((servo, self._status(servo, err, data, sid)))
        return err, out

    def _unicast1(self, servo: EmulatedServo, inst: int, params: bytes,
                  t: float) -> tuple[int | None, bytes]:
        n = len(params)
        if inst == PING:
            return OK, b""
        if inst == READ:
            if n != 2:
                return LENGTH, b""
            err, data = servo.bus_read(params[0], params[1])
            return err, data
        if inst == WRITE:
            if n < 2:
                return LENGTH, b""
            return self._write(servo, params[0], params[1:], inst, t), b""
        if inst == REG_WRITE:
            if n < 2:
                return LENGTH, b""
            return servo.reg_write(params[0], params[1:]), b""
        if inst == ACTION:
            reg = servo._registered
            err = servo.action()
            if err == OK and reg is not None:
                self._after_write(servo, reg[0], len(reg[1]), inst, t)
            return err, b""
        if inst == FACTORY_RESET:
            return OK, b""  # executed by the caller after the status is built
        if inst in (SYNC_WRITE, BULK_READ):
            return None, b""
        return INSTRUCTION, b""

    def _bulk_read1(self, params: bytes, t: float) -> list[tuple[EmulatedServo, bytes]]:
        if not params or params[0] != 0x00 or (len(params) - 1) % 3:
            return []
        reads, seen = [], set()
        for k in range(1, len(params), 3):
            if params[k + 1] not in seen:  # a repeated ID: only its first entry counts
                seen.add(params[k + 1])
                reads.append((params[k + 1], params[k + 2], params[k]))
        return self._reads(reads, t)

    def __repr__(self) -> str:
        ids = ", ".join(f"{s.id}:{s.model.name}" for s in self.servos)
        return f"SimulatedBus(protocol={self.protocol}, baudrate={self.baudrate}, [{ids}])"
