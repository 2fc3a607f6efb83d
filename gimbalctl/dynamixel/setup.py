"""Servo setup: find servos at any baud rate and protocol, give one its ID and baud rate.

New X-series servos all answer as ID 1 at 57,600 bps, so three on one bus collide: they are set
up one at a time (:meth:`ServoSetup.find_one` refuses a bus where more than one answers, or where
replies collide). :meth:`ServoSetup.assign` writes EEPROM only with torque off, verifies each
write by talking to the servo where it now should be, and rolls a failed baud-rate change back,
so a servo is never left at a rate nobody knows::

    setup = ServoSetup("/dev/ttyUSB0", latency_ms=1)
    found = setup.find_one()                   # e.g. ID 1, XM430-W350, 57600 bps, Protocol 2.0
    setup.assign(found, servo_id=2, baudrate=1_000_000)

Owns :class:`ServoSetup`, :class:`FoundServo`, the scan order of baud rates and the Baud Rate
register codes. Imports the bus, servos and models of this wing and the error tree; must not
import formats, planning, the CLI or the simulator (a simulated port comes in as a factory).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from gimbalctl.dynamixel.bus import DynamixelBus, ServoInfo, ServoSpec
from gimbalctl.dynamixel.models import ServoModel
from gimbalctl.errors import (
    BusError,
    BusTimeoutError,
    CorruptReplyError,
    GimbalError,
    InputError,
    ServoError,
)

__all__ = [
    "SCAN_BAUDRATES",
    "FoundServo",
    "PortSource",
    "Progress",
    "ServoSetup",
    "baud_code",
]

# Most likely first: the X series' factory rate, then gimbalctl's default, then the rest that
# both the servos and the SDK can be set to (4.5 Mbps: the SDK refuses it).
SCAN_BAUDRATES = (57_600, 1_000_000, 115_200, 2_000_000, 3_000_000, 4_000_000, 9_600)
_X_BAUD_CODES = {
    9_600: 0,
    57_600: 1,
    115_200: 2,
    1_000_000: 3,
    2_000_000: 4,
    3_000_000: 5,
    4_000_000: 6,
    4_500_000: 7,
}
VERIFY_TRIES = 3  # pings of a servo where it should now be, before a write counts as failed

Progress = Callable[[int, int, float, int], None]
"""A scan's progress: (steps done, steps in all, protocol, baud rate of the next step)."""

PortSource = str | Callable[[], Any]
"""A port name for :func:`~gimbalctl.dynamixel.ports.open_port`, or a factory of SDK-like port
objects (e.g. ``lambda: simulator.InProcessPort(sim)``), called once per baud rate tried."""


def baud_code(model: ServoModel, baudrate: int) -> int:
    """The Baud Rate register value for ``baudrate`` (bps) on ``model``; InputError if none.

    X series: the e-Manual's table (0 = 9,600 … 7 = 4.5 M). Protocol 1.0 (AX-12A): the rate is
    2,000,000 / (value + 1), accepted within 3 %.
    """
    if model.protocol == 2.0:
        code = _X_BAUD_CODES.get(baudrate)
        if code is None:
            raise InputError(
                f"{model.name} cannot be set to {baudrate} bps; one of "
                f"{', '.join(map(str, _X_BAUD_CODES))}"
            )
        return code
    code = round(2_000_000 / baudrate) - 1 if baudrate > 0 else -1
    if not 0 <= code <= 254 or abs(2_000_000 / (code + 1) - baudrate) > 0.03 * baudrate:
        raise InputError(f"{model.name} cannot be set to {baudrate} bps")
    return code


@dataclass(frozen=True)
class FoundServo:
    """A servo that answered: at ``baudrate`` (bps), speaking ``protocol``, as ``info``."""

    baudrate: int
    protocol: float
    info: ServoInfo

    @property
    def servo_id(self) -> int:
        """Its ID."""
        return self.info.servo_id

    def describe(self) -> str:
        """e.g. ``"ID 1 XM430-W350 (firmware 48) at 57600 bps, Protocol 2.0"``."""
        i = self.info
        return (
            f"ID {i.servo_id} {i.model_name} (firmware {i.firmware}) at {self.baudrate} bps, "
            f"Protocol {self.protocol}"
        )

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        i = self.info
        return {
            "id": i.servo_id,
            "model": i.model_name,
            "model_number": i.model_number,
            "firmware": i.firmware,
            "baudrate": self.baudrate,
            "protocol": self.protocol,
        }


class ServoSetup:
    """Scans and ID / baud-rate assignment on one port.

    Parameters
    ----------
    port : str or callable
        See :data:`PortSource`.
    latency_ms : float
        The USB adapter's latency timer, ms (the SDK's reply timeouts grow with it).
    retries : int
        Extra attempts of a failed read.
    fixed_rate : int or None
        On a port whose baud rate is not the host's to set (a TCP link: the rate is the far
        end's, bps): scans try only this rate, and :meth:`assign` refuses to change a servo's.
        Default: fixed at ``line_rate`` for a ``scheme://`` port name, else None.
    """

    def __init__(
        self,
        port: PortSource,
        *,
        latency_ms: float = 16.0,
        retries: int = 1,
        line_rate: int | None = None,
    ) -> None:
        self.port = port
        self.latency_ms = latency_ms
        self.retries = retries
        self.fixed_rate = line_rate if isinstance(port, str) and "://" in port else None

    @contextlib.contextmanager
    def session(
        self, baudrate: int, protocol: float, servos: Sequence[ServoSpec] = ()
    ) -> Iterator[DynamixelBus]:
        """The port opened at ``baudrate`` for ``protocol`` (no connect: nothing is written)."""
        port = self.port if isinstance(self.port, str) else self.port()
        bus = DynamixelBus(
            port,
            servos,
            baudrate=baudrate,
            protocol=protocol,
            latency_ms=self.latency_ms,
            retries=self.retries,
        )
        try:
            bus.open()
            yield bus
        finally:
            bus.close()

    def scan(
        self,
        baudrates: Iterable[int] = SCAN_BAUDRATES,
        protocols: Iterable[float] = (2.0, 1.0),
        ids: Iterable[int] | None = None,
        *,
        progress: Progress | None = None,
    ) -> list[FoundServo]:
        """Every servo that answers, at each of ``baudrates`` (bps) and ``protocols``.

        Protocol 2.0: one broadcast Ping per rate (``ids`` None) or a Ping of each of ``ids``;
        Protocol 1.0 has no broadcast: a Ping of each ID (0..253 unless ``ids``), one timeout
        per missing ID. A rate the port refuses is skipped. Replies that collide (two servos
        with one ID) raise :class:`CorruptReplyError` naming the rate. ``progress(done, total,
        protocol, baudrate)`` is called before each (protocol, rate) step and once at the end.
        """
        wanted = None if ids is None else list(ids)
        found: list[FoundServo] = []
        if self.fixed_rate is not None:  # the link's rate is the far end's: one rate to try
            baudrates = [self.fixed_rate]
        steps = [(p, b) for p in protocols for b in baudrates]
        for k, (protocol, baudrate) in enumerate(steps):
            if progress is not None:
                progress(k, len(steps), protocol, baudrate)
            try:
                with self.session(baudrate, protocol) as bus:
                    infos = bus.scan(wanted)
                    if wanted is None and protocol == 2.0:
                        infos += self._factory_id(bus, infos)
            except CorruptReplyError as exc:
                raise CorruptReplyError(
                    f"garbled replies at {baudrate} bps, Protocol {protocol} (two servos "
                    f"with one ID? connect one at a time): {exc}"
                ) from None
            except BusError as exc:
                if "refused" in str(exc):
                    continue
                raise
            found += [FoundServo(baudrate, protocol, info) for info in infos]
        if progress is not None and steps:
            progress(len(steps), len(steps), *steps[-1])
        return found

    def find_one(
        self,
        baudrates: Iterable[int] = SCAN_BAUDRATES,
        protocols: Iterable[float] = (2.0, 1.0),
        *,
        ignore: Iterable[tuple[int, int]] = (),
        progress: Progress | None = None,
    ) -> FoundServo:
        """The one servo on the bus that is not in ``ignore`` ((baud rate, ID) pairs: servos
        already set up may stay connected), wherever it is. ``protocols`` are tried in order,
        the next only when one finds no servo (a Protocol 1.0 scan pings every ID: slow).

        Raises BusError when none or more than one answer, or when two answer to the same ID
        (their replies collide: the servo's Present Position is read three times to tell).
        """
        skip, rates = set(ignore), tuple(baudrates)
        found: list[FoundServo] = []
        for protocol in protocols:  # the next protocol only if this one finds nobody
            found = [
                f
                for f in self.scan(rates, (protocol,), progress=progress)
                if (f.baudrate, f.servo_id) not in skip
            ]
            if found:
                break
        if not found:
            raise BusError(
                "no servo answers at any baud rate or protocol: check power (the LED blinks once "
                "at power-on), the cable and the adapter"
            )
        if len(found) > 1:
            listing = "; ".join(f.describe() for f in found)
            raise BusError(f"{len(found)} servos answer ({listing}): connect only one")
        one = found[0]
        if one.info.model is None:
            raise ServoError(
                f"{one.describe()}: model not supported by gimbalctl", servo_id=one.servo_id
            )
        with self.session(one.baudrate, one.protocol, [self._spec(one)]) as bus:
            try:
                for _ in range(3):
                    bus.read(one.servo_id, "present_position", alert_ok=True)
            except CorruptReplyError:
                raise BusError(
                    f"replies from ID {one.servo_id} at {one.baudrate} bps collide: more than "
                    "one servo has this ID; connect only one"
                ) from None
        return one

    def assign(self, found: FoundServo, servo_id: int, baudrate: int) -> FoundServo:
        """Give the servo ``found`` the ID ``servo_id`` and the baud rate ``baudrate`` (bps).

        Torque off first (EEPROM is locked while it is on). Each write is verified where the
        servo should then answer; the ID must be free at the servo's rate. A baud-rate change
        that does not verify is rolled back (the old rate written at the new one, and checked
        at the old one); the error says where the servo is. Returns where it now is.
        """
        model = found.info.model
        if model is None:
            raise ServoError(f"{found.describe()}: unknown model", servo_id=found.servo_id)
        protocol = model.protocol
        max_id = 252 if protocol == 2.0 else 253
        if not isinstance(servo_id, int) or not 0 <= servo_id <= max_id:
            raise InputError(f"servo ID must be an integer 0..{max_id}, got {servo_id!r}")
        code = baud_code(model, baudrate)
        old_id, old_baud = found.servo_id, found.baudrate
        if self.fixed_rate is not None and baudrate != old_baud:
            raise InputError(
                f"{self.port} carries no baud rate of its own (a TCP link runs at the far "
                f"end's {self.fixed_rate} bps): a servo moved to {baudrate} bps could not be "
                "reached; set servos up over a pty (`gimbalctl sim --pty`) or a serial adapter"
            )
        if baudrate != old_baud:  # the ID must be free where the servo is going, too
            with self.session(baudrate, found.protocol, [ServoSpec(servo_id, model)]) as bus:
                if self._answers(bus, servo_id, tries=1):
                    raise ServoError(
                        f"ID {servo_id} is already taken at {baudrate} bps: disconnect that "
                        "servo or choose another ID",
                        servo_id=servo_id,
                    )
        specs = [ServoSpec(old_id, model)]
        if servo_id != old_id:
            specs.append(ServoSpec(servo_id, model))
        with self.session(old_baud, found.protocol, specs) as bus:
            if bus.read(old_id, "torque_enable", alert_ok=True):
                bus.write(old_id, "torque_enable", 0, alert_ok=True)
            if servo_id != old_id:
                if self._answers(bus, servo_id, tries=1):
                    raise ServoError(
                        f"ID {servo_id} is already taken at {old_baud} bps: disconnect that "
                        "servo or choose another ID",
                        servo_id=servo_id,
                    )
                self._write_checked(bus, old_id, "id", servo_id)
                if not self._answers(bus, servo_id) or self._answers(bus, old_id, tries=1):
                    raise ServoError(
                        f"the ID write did not verify: ID {old_id} -> {servo_id} at {old_baud} "
                        "bps; run setup again (the servo was not moved to another baud rate)",
                        servo_id=old_id,
                    )
            if baudrate == old_baud:
                return FoundServo(old_baud, found.protocol, bus.ping(servo_id, alert_ok=True))
            self._write_checked(bus, servo_id, "baud_rate", code)
        spec = [ServoSpec(servo_id, model)]
        with self.session(baudrate, found.protocol, spec) as bus:
            if self._answers(bus, servo_id):
                info = bus.ping(servo_id, alert_ok=True)
                return FoundServo(baudrate, found.protocol, info)
            # it took the write but does not answer at the new rate: write the old rate there
            old_code = baud_code(model, old_baud)
            item = model.item("baud_rate")
            for _ in range(VERIFY_TRIES):
                bus.link.write_without_status(servo_id, item.address, [old_code])
        with self.session(old_baud, found.protocol, spec) as bus:
            if self._answers(bus, servo_id):
                raise ServoError(
                    f"no answer at {baudrate} bps after the baud-rate write; rolled back: the "
                    f"servo is ID {servo_id} at {old_baud} bps (check that the adapter and "
                    "cable can do that rate)",
                    servo_id=servo_id,
                )
        for where in self.scan(protocols=(found.protocol,), ids=[servo_id]):
            raise ServoError(
                f"the baud-rate change to {baudrate} bps did not verify and the rollback did "
                f"not answer; the servo is {where.describe()}",
                servo_id=servo_id,
            )
        raise ServoError(
            f"ID {servo_id} answers at no baud rate after the write of {baudrate} bps; it runs "
            f"most likely at {baudrate} bps, which this adapter or cable does not carry: try a "
            "shorter cable or another adapter, then run setup again (it scans every rate)",
            servo_id=servo_id,
        )

    # -- internals ----------------------------------------------------------------------------

    @staticmethod
    def _factory_id(bus: DynamixelBus, infos: list[ServoInfo]) -> list[ServoInfo]:
        """ID 1 pinged alone when the broadcast Ping did not list it: servos sharing the
        factory ID whose replies differ garble the broadcast reply, and this Ping then raises
        CorruptReplyError instead of the scan missing them."""
        if any(i.servo_id == 1 for i in infos):
            return []
        try:
            return [bus.ping(1, alert_ok=True)]
        except BusTimeoutError:
            return []

    @staticmethod
    def _spec(found: FoundServo) -> ServoSpec:
        assert found.info.model is not None
        return ServoSpec(found.servo_id, found.info.model)

    @staticmethod
    def _answers(bus: DynamixelBus, servo_id: int, *, tries: int = VERIFY_TRIES) -> bool:
        for _ in range(tries):
            try:
                bus.ping(servo_id, alert_ok=True)
                return True
            except (BusTimeoutError, CorruptReplyError):
                continue
        return False

    @staticmethod
    def _write_checked(bus: DynamixelBus, servo_id: int, item: str, value: int) -> None:
        """Write an EEPROM item; a lost status reply is not a failure (the write may have
        taken: the caller verifies where the servo answers)."""
        try:
            bus.write(servo_id, item, value, alert_ok=True)
        except (BusTimeoutError, CorruptReplyError):
            pass
        except GimbalError as exc:
            raise ServoError(f"writing {item} = {value} failed: {exc}", servo_id=servo_id) from exc
