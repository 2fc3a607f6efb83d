"""Fault injection for the simulated bus: lost, corrupted, cut or late replies; silent or
absent servos; corrupted instructions; overheating and overload alarms.

Reply faults count *status packets the bus sends* (a Fast Sync Read reply is one packet), from
the moment the rule is added, optionally only those of one servo ID. A rule fires on its
``nth`` matching packet (1-based) or on each matching packet with probability ``rate``
(seeded, so runs are reproducible); ``count`` bounds how many times it fires (None: forever).

Owns: :class:`FaultRule`, :class:`Faults`. Must not import the bus: it is given the bus's servo
lookup; it knows the servo only as a type.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from simulator.errors import SimulatorConfigError
from simulator.registers import HW_OVERLOAD

if TYPE_CHECKING:
    from simulator.servo import EmulatedServo

__all__ = ["FaultRule", "Faults"]


@dataclass
class FaultRule:
    """One reply fault.

    Parameters
    ----------
    kind : str
        ``"drop"``, ``"corrupt"`` (one byte flipped), ``"truncate"`` (only ``keep`` bytes
        sent) or ``"delay"`` (sent ``seconds`` late).
    nth : int or None
        Fire on the nth matching packet (1-based), counted from when the rule was added.
    rate : float or None
        Fire on each matching packet with this probability (0..1).
    servo_id : int or None
        Only packets from this ID (None: any).
    count : int or None
        How many times the rule fires at most (None: unbounded; nth rules fire once).
    keep : int
        Bytes kept by ``"truncate"``.
    seconds : float
        Extra delay of ``"delay"``, s.
    """

    kind: str
    nth: int | None = None
    rate: float | None = None
    servo_id: int | None = None
    count: int | None = None
    keep: int = 5
    seconds: float = 0.0
    seen: int = 0
    fired: int = 0


def _check_trigger(nth: int | None, rate: float | None, where: str) -> None:
    if (nth is None) == (rate is None):
        raise SimulatorConfigError(f"{where}: give exactly one of nth= or rate=")
    if nth is not None and (not isinstance(nth, int) or nth < 1):
        raise SimulatorConfigError(f"{where}: nth={nth!r} must be an integer >= 1")
    if rate is not None and not 0.0 <= rate <= 1.0:
        raise SimulatorConfigError(f"{where}: rate={rate!r} must be within 0..1")


class Faults:
    """The fault-injection API of a :class:`simulator.SimulatedBus` (``bus.faults``).

    Parameters
    ----------
    servo : callable
        ``servo(servo_id) -> EmulatedServo``: the bus's lookup (``SimulatedBus.servo``), which
        raises :class:`SimulatorConfigError` for an ID not on the bus.
    seed : int
        Seed of the random generator used by ``rate=`` rules.
    """

    def __init__(self, servo: Callable[[int], EmulatedServo], seed: int = 0) -> None:
        self._servo = servo
        self._rng = random.Random(seed)
        self.rules: list[FaultRule] = []
        self.absent: set[int] = set()
        self.silent: dict[int, int | None] = {}  # ID -> packets left (None: forever)
        self.instruction_rules: list[FaultRule] = []
        self.active = False

    def _update(self) -> None:
        self.active = bool(self.rules or self.absent or self.silent or self.instruction_rules)

    # ---------------------------------------------------------------- reply faults
    def _add(self, rule: FaultRule) -> FaultRule:
        _check_trigger(rule.nth, rule.rate, f"faults.{rule.kind}_reply")
        if rule.count is None and rule.nth is not None:
            rule.count = 1
        self.rules.append(rule)
        self._update()
        return rule

    def drop_reply(self, *, nth: int | None = None, rate: float | None = None,
                   servo_id: int | None = None, count: int | None = None) -> FaultRule:
        """Lose a status packet (the bus time still passes, nothing arrives)."""
        return self._add(FaultRule("drop", nth, rate, servo_id, count))

    def corrupt_reply(self, *, nth: int | None = None, rate: float | None = None,
                      servo_id: int | None = None, count: int | None = None) -> FaultRule:
        """Flip the bits of one byte (the last param or CRC byte) of a status packet."""
        return self._add(FaultRule("corrupt", nth, rate, servo_id, count))

    def truncate_reply(self, *, nth: int | None = None, rate: float | None = None,
                       servo_id: int | None = None, count: int | None = None,
                       keep: int = 5) -> FaultRule:
        """Send only the first ``keep`` bytes of a status packet."""
        if keep < 0:
            raise SimulatorConfigError(f"faults.truncate_reply: keep={keep} must be >= 0")
        return self._add(FaultRule("truncate", nth, rate, servo_id, count, keep=keep))

    def delay_reply(self, seconds: float, *, nth: int | None = None, rate: float | None = None,
                    servo_id: int | None = None, count: int | None = None) -> FaultRule:
        """Send a status packet ``seconds`` (s) late (later replies queue behind it)."""
        if not seconds >= 0.0:
            raise SimulatorConfigError(f"faults.delay_reply: seconds={seconds} must be >= 0")
        return self._add(FaultRule("delay", nth, rate, servo_id, count, seconds=seconds))

    def corrupt_instruction(self, *, nth: int | None = None, rate: float | None = None,
                            count: int | None = None) -> FaultRule:
        """Flip one byte of an incoming instruction packet's CRC (servos answer CRC Error)."""
        rule = FaultRule("corrupt", nth, rate, None, count)
        _check_trigger(nth, rate, "faults.corrupt_instruction")
        if rule.count is None and nth is not None:
            rule.count = 1
        self.instruction_rules.append(rule)
        self._update()
        return rule

    # ---------------------------------------------------------------- servo faults
    def set_absent(self, servo_id: int, absent: bool = True) -> None:
        """Make ``servo_id`` absent from the bus (it hears and answers nothing) or back."""
        self._servo(servo_id)
        if absent:
            self.absent.add(servo_id)
        else:
            self.absent.discard(servo_id)
        self._update()

    def silence(self, servo_id: int, packets: int | None = None) -> None:
        """``servo_id`` executes instructions but sends no status for ``packets`` packets
        addressed to it (None: until :meth:`clear`)."""
        self._servo(servo_id)
        if packets is not None and packets < 1:
            raise SimulatorConfigError(f"faults.silence: packets={packets} must be >= 1")
        self.silent[servo_id] = packets
        self._update()

    def overheat(self, servo_id: int, celsius: float | None = None) -> None:
        """Raise ``servo_id``'s temperature (°C; default 5 °C above its Temperature Limit)."""
        servo = self._servo(servo_id)
        limit = servo.item_value("Temperature Limit")
        servo.temperature = limit + 5.0 if celsius is None else celsius

    def overload(self, servo_id: int) -> None:
        """Make ``servo_id`` detect an overload (Hardware Error Status bit 5 / P1.0 bit 5)."""
        servo = self._servo(servo_id)
        servo.inject_hardware_error(HW_OVERLOAD)

    def clear(self) -> None:
        """Remove every fault rule, absent and silent servo (servo alarms stay latched)."""
        self.rules.clear()
        self.instruction_rules.clear()
        self.absent.clear()
        self.silent.clear()
        self._update()

    # ---------------------------------------------------------------- used by the bus
    def _fires(self, rule: FaultRule) -> bool:
        if rule.count is not None and rule.fired >= rule.count:
            return False
        rule.seen += 1
        hit = rule.seen == rule.nth if rule.nth is not None else (
            self._rng.random() < (rule.rate or 0.0))
        if hit:
            rule.fired += 1
        return hit

    def on_instruction(self, data: bytes) -> bytes:
        """Apply instruction faults to an incoming burst ``data``."""
        for rule in self.instruction_rules:
            if data and self._fires(rule):
                data = data[:-1] + bytes((data[-1] ^ 0xFF,))
        return data

    def is_silent(self, servo_id: int) -> bool:
        """Whether ``servo_id`` must not answer this packet (counts the packet)."""
        if servo_id not in self.silent:
            return False
        left = self.silent[servo_id]
        if left is not None:
            if left <= 1:
                del self.silent[servo_id]
                self._update()
            else:
                self.silent[servo_id] = left - 1
        return True

    def on_reply(self, servo_id: int, pkt: bytes) -> tuple[bytes | None, float]:
        """Apply reply faults to status packet ``pkt`` from ``servo_id`` -> (bytes or None
        for dropped, extra delay s)."""
        delay = 0.0
        for rule in self.rules:
            if rule.servo_id is not None and rule.servo_id != servo_id:
                continue
            if not self._fires(rule):
                continue
            if rule.kind == "drop":
                return None, delay
            if rule.kind == "corrupt":
                pkt = pkt[:-1] + bytes((pkt[-1] ^ 0xFF,))
            elif rule.kind == "truncate":
                pkt = pkt[:rule.keep]
            elif rule.kind == "delay":
                delay += rule.seconds
        return pkt, delay
