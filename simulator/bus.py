"""The simulated Dynamixel bus: emulated servos behind one byte stream, on an injected clock.

A transport hands the bus the bytes it received and when (:meth:`SimulatedBus.receive`); the bus
parses them (Protocol 2.0 or 1.0), lets each addressed servo execute the instruction as the
e-Manual says, and returns the status packets with the time each one starts on the wire:
Return Delay Time after the end of the instruction (or of the previous servo's status packet),
plus injected delays. Nothing here sleeps; transports decide how to honour the times.

The bus's parts live beside it: :mod:`simulator.dispatch2` and :mod:`simulator.dispatch1`
(instruction dispatch per protocol, picked once at construction) and :mod:`simulator.group`
(Sync/Bulk/Fast transfers); :class:`SimulatedBus` joins them and holds all the state (the
types of what the parts share are declared once, for the type checker, in
:class:`simulator.bus_state.BusState`).

Owns: :class:`SimulatedBus` (construction from arguments, a mapping or TOML; the host API,
with hot-plugging of servos; the receive loop that times each reply; the hearing table, the
collision of replies from servos sharing an ID, targets, status packets and the unicast step
both protocols share). Must not import the transports (port, server, cli), nor gimbalctl.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from simulator import framing
from simulator.clock import VirtualClock
from simulator.config import parse_mapping
from simulator.dispatch1 import Protocol1Dispatch
from simulator.dispatch2 import Protocol2Dispatch
from simulator.errors import SimulatorConfigError
from simulator.faults import Faults
from simulator.group import GroupTransfers
from simulator.instructions import BROADCAST, PING, answers_to
from simulator.models import model_by_name
from simulator.recorder import GoalRecord, InstructionRecord, Recorder
from simulator.registers import ACCESS, CRC, INSTRUCTION, LENGTH, LIMIT, OK, RANGE, RESULT_FAIL
from simulator.servo import EmulatedServo

__all__ = ["SimulatedBus"]

# Protocol 1.0 ERR bits for the 2.0 error numbers
_P1_ERR = {OK: 0, RESULT_FAIL: 0x08, INSTRUCTION: 0x40, CRC: 0x10, RANGE: 0x08,
           LENGTH: 0x08, LIMIT: 0x02, ACCESS: 0x08}


class SimulatedBus(Protocol2Dispatch, Protocol1Dispatch, GroupTransfers):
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
        self.faults = Faults(self.servo, seed)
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
            servo.t = servo.boot_time = servo.last_heard = t0
            self.servos.append(servo)
        if not self.servos:
            raise SimulatorConfigError("a bus needs at least one servo")
        self._parser: framing.Parser1 | framing.Parser2 = (
            framing.Parser2(unstuffed) if self.protocol == 2.0 else framing.Parser1())
        self._handle = self._handle2 if self.protocol == 2.0 else self._handle1
        self._hearing_baud, self._hearing_version = -1.0, -1  # what _hearing was built for
        self._version = 0
        self._hearing = {}
        # IDs that more than one hearing servo has (factory-fresh servos all have ID 1): their
        # replies collide on the wire (see attach)
        self._twins: dict[int, list[EmulatedServo]] = {}
        self._read_lists = {}  # Sync Read params -> their reads
        self._inst = 0  # instruction being executed (for the goal recorder)
        self.unplugged: list[tuple[str, float]] = []
        """Factory mode: (model name, position) of the servos still in the box, in order."""
        self._fast_heads = {}  # header, its CRC
        # Fast Sync Read of Present Position: params length -> (header, CRC six bytes on)
        self._position_heads = {}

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
        spec = parse_mapping(data, source)
        bus = cls(spec.servos, baudrate=spec.baudrate, protocol=spec.protocol, clock=clock,
                  goal_limit=spec.goal_limit, fast_read_missing=spec.fast_read_missing,
                  positions=spec.positions, wire_timing=spec.wire_timing, seed=spec.seed,
                  unstuffed=spec.unstuffed)
        spec.install_faults(bus.faults)
        if spec.factory:
            bus.factory_fresh()
        return bus

    def factory_fresh(self) -> None:
        """Unplug every servo and put factory-fresh ones of the same models in a box: ID 1,
        57,600 bps, torque off, EEPROM defaults, each at the position its predecessor had. The
        first is plugged in now; each next one when the host looks for a new servo (a broadcast
        Ping) and no servo on the bus is still at the factory ID and rate, as a person plugs
        in the next servo when the setup walk asks for it."""
        box: list[tuple[str, float]] = [(s.model.name, s.present_position) for s in self.servos]
        for servo in list(self.servos):
            self.detach(servo)
        self.unplugged = box
        self._plug_next()

    def _plug_next(self) -> None:
        model, position = self.unplugged.pop(0)
        self.attach(model, position=position)

    # ------------------------------------------------------------------ host API
    def servo(self, servo_id: int) -> EmulatedServo:
        """The emulated servo that currently has ID ``servo_id``, synced to ``clock.now()``."""
        for s in self.servos:
            if s.id == servo_id:
                s.sync(self.clock.now())
                return s
        raise SimulatorConfigError(
            f"no servo with ID {servo_id} on the bus (IDs: {[s.id for s in self.servos]})")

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
        if self.unplugged:  # factory mode: the next servo goes in when the host looks for it
            self._maybe_plug(packets)
        if baud != self._hearing_baud or self._version != self._hearing_version:
            self._rebuild(baud)
        recorder = self.recorder
        out: list[tuple[float, bytes]] = []
        t = t_last
        for pkt in packets:
            if recorder.enabled:
                recorder.instructions.append(InstructionRecord(
                    t_last, pkt.servo_id, pkt.instruction, pkt.params, pkt.ok))
            self._inst = pkt.instruction
            replies = self._collide(pkt, t_last) if self._twins else self._handle(pkt, t_last)
            if not replies:  # a write: nothing to time
                continue
            bt = 10.0 / baud
            for servo, reply in replies:
                t += servo.mem[servo.return_delay_addr] * 2e-6  # Return Delay Time
                if faults.active:
                    sent, extra = faults.on_reply(servo.id, reply)
                    t += extra
                    if sent:
                        out.append((t, sent))
                else:
                    out.append((t, reply))
                t += len(reply) * bt
        return out

    def attach(self, model: str, servo_id: int = 1, *, baudrate: int = 57_600,
               position: float | None = None) -> EmulatedServo:
        """Plug a servo into the bus (default: factory-fresh, ID 1 at 57,600 bps) -> the servo.

        Its ID may be one another servo has: then both execute what is sent to that ID and
        their replies collide on the wire (bytewise AND of the overlapping packets, the
        dominant low level winning), which the host sees as a corrupt reply unless the two
        replies are identical. Sync/Bulk Reads address one of them only.
        """
        try:
            m = model_by_name(model)
        except KeyError as exc:
            raise SimulatorConfigError(str(exc.args[0])) from None
        if m.protocol == 1.0 and self.protocol != 1.0:
            raise SimulatorConfigError(f"{m.name} speaks Protocol 1.0 only, not {self.protocol}")
        servo = EmulatedServo(m, servo_id, baudrate=baudrate, position=position,
                              on_id_change=self._invalidate)
        servo.on_goal = self._goal_written
        if m.protocol == 2.0:
            servo.mem[13] = 2 if self.protocol == 2.0 else 1
        servo.t = servo.boot_time = servo.last_heard = self.clock.now()
        self.servos.append(servo)
        self._version += 1
        return servo

    def detach(self, servo: EmulatedServo) -> None:
        """Unplug ``servo`` (it keeps its EEPROM, as a real one would)."""
        self.servos.remove(servo)
        self._version += 1

    # ------------------------------------------------------------------ internals
    def _maybe_plug(self, packets: list[framing.Packet]) -> None:
        if not any(p.servo_id == BROADCAST and p.instruction == PING for p in packets):
            return
        if any(s.id == 1 and s.baudrate == 57_600 for s in self.servos):
            return  # a fresh one is still waiting to be set up
        self._plug_next()

    def _invalidate(self) -> None:
        self._version += 1

    def _rebuild(self, baud: float) -> None:
        proto = self.protocol
        hearing = [s for s in self.servos if s.hears(baud) and s.protocol_type == proto]
        self._hearing = {s.id: s for s in hearing}
        by_id: dict[int, list[EmulatedServo]] = {}
        for s in hearing:
            by_id.setdefault(s.id, []).append(s)
        self._twins = {i: group for i, group in by_id.items() if len(group) > 1}
        self._hearing_baud, self._hearing_version = baud, self._version

    def _collide(self, pkt: framing.Packet, t: float) -> list[tuple[EmulatedServo, bytes]]:
        """``pkt`` on a bus where several servos share an ID: each of them executes it, and
        replies of servos with the same ID, sent at the same moment, merge into one."""
        sid = pkt.servo_id
        group = self._twins.get(sid)
        if group is None:
            replies = self._handle(pkt, t)
            if sid == BROADCAST and pkt.instruction == PING and self.protocol == 2.0:
                # every twin answers in its ID's slot
                replies = sorted([*replies, *self._twin_pings(pkt, t)], key=lambda r: r[0].id)
        else:
            replies = []
            for twin in group:
                self._hearing[sid] = twin
                replies += self._handle(pkt, t)
            self._hearing[sid] = group[0]
        merged: list[tuple[EmulatedServo, bytes]] = []
        for servo, reply in replies:
            if merged and merged[-1][0].id == servo.id:
                mine = merged[-1][1]
                n = max(len(mine), len(reply))
                a, b = mine.ljust(n, b"\xff"), reply.ljust(n, b"\xff")
                merged[-1] = (merged[-1][0], bytes(x & y for x, y in zip(a, b, strict=True)))
            else:
                merged.append((servo, reply))
        return merged

    def _twin_pings(self, pkt: framing.Packet, t: float) -> list[tuple[EmulatedServo, bytes]]:
        """The broadcast Ping replies of the twins the hearing table does not hold."""
        out = []
        for sid, group in self._twins.items():
            for s in group:
                if s is self._hearing.get(sid):
                    continue  # it answered already
                s.sync(t)
                s.heard(t)
                if self._may_reply(s):
                    out.append((s, self._status(s, OK, bytes(s.mem[0:2] + s.mem[6:7]))))
        return out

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

    def _status(self, servo: EmulatedServo, err: int, params: bytes | bytearray = b"",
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

    def _after_write(self, servo: EmulatedServo, addr: int) -> None:
        """A write at ``addr`` was applied: one in EEPROM (ID, Baud Rate, Protocol Type …) may
        change who hears what, so the hearing table is rebuilt before the next packet."""
        if addr < servo.model.eeprom_end:
            self._version += 1

    def _write(self, servo: EmulatedServo, addr: int, data: bytes) -> int:
        """WRITE ``data`` at ``addr`` to ``servo`` -> error number."""
        err = servo.bus_write(addr, data)
        if err == OK:
            self._after_write(servo, addr)
        return err

    def _unicast(self, servo: EmulatedServo, sid: int, inst: int, params: bytes, t: float,
                 handler: Callable[[EmulatedServo, int, bytes, float],
                                   tuple[int | None, bytes | bytearray]],
                 ) -> tuple[int | None, list[tuple[EmulatedServo, bytes]]]:
        """One instruction addressed to ``servo`` (either protocol's ``handler``): its error
        number, and its status packet when the servo answers this instruction."""
        servo.sync(t)
        servo.heard(t)
        err, data = handler(servo, inst, params, t)
        out = []
        if err is not None and answers_to(servo, inst) and self._may_reply(servo):
            out.append((servo, self._status(servo, err, data, sid)))
        return err, out

    def __repr__(self) -> str:
        ids = ", ".join(f"{s.id}:{s.model.name}" for s in self.servos)
        return f"SimulatedBus(protocol={self.protocol}, baudrate={self.baudrate}, [{ids}])"
