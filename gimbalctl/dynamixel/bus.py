"""The Dynamixel driver: servo IDs, models and ticks on one bus; nothing about joints or rotations.

:class:`DynamixelBus` owns one port (see :mod:`gimbalctl.dynamixel.ports`) and the servos on it::

    bus = DynamixelBus("/dev/ttyUSB0", [(1, "XM430-W350", 0, 4095), (2, "XM430-W350", 1000, 3000)],
                       baudrate=1_000_000, latency_ms=1, return_delay_us=0, watchdog_ms=100)
    with bus:                          # connect(): ping, check models, configure, torque on
        with bus.streaming():          # arms the Bus Watchdog (dead-man switch) for the move
            for goals in trajectory_ticks:
                bus.write_goals(goals)         # one Sync Write of every goal, ticks
                ticks = bus.read_positions()   # one (Fast) Sync Read, ticks (int64 array)
        bus.read_health()              # Hardware Error Status, temperature, voltage per servo

How it sits on dynamixel-sdk (reference/dynamixel.md §1.6, the traps and their guards):

- Ping, Read, Write, Reboot and broadcast Ping go through the SDK's ``PacketHandler``; every result
  code, status error byte and hardware alert is turned into a :mod:`gimbalctl.errors` exception in
  one place, :meth:`DynamixelBus._raise_for`, naming the servo ID. ``port.is_using`` is reset after
  every SDK call (a KeyboardInterrupt between tx and rx otherwise wedges the port, issue #247), a
  short reply is caught before the SDK's ``IndexError`` (B3), values are sign-converted (B7), and a
  write that would need byte stuffing is sent through :func:`.packets.instruction_packet`
  instead of the SDK, which sends it unstuffed (B1).
- The streaming and health reads build and parse their packets with :mod:`.packets` on
  the SDK's port: CRC table built once, the per-servo error byte (and its alert bit) kept (B6),
  each ID's presence and length checked, replies checked in instruction order (B8), and, on a
  serial device, the wait for a reply sleeps in ``select`` instead of spinning (B9).
- A failed group read is retried ``retries`` times; then the dead servo is found by pinging each
  ID, and the error names it.
- One re-entrant lock serialises every transaction on the port.

Policies:

- :meth:`stop` holds every servo where it is: it reads Present Position and writes it back as the
  goal. Torque stays on, so a camera does not drop. A servo that cannot be read keeps its last
  goal (at most one control step away) and is reported, not raised.
- The Bus Watchdog is disarmed outside :meth:`streaming`, because an idle host would otherwise
  trip it and the servos would then silently ignore every Sync Write (the goals are locked until
  the watchdog is cleared). Inside :meth:`streaming`, a pause longer than 3/4 of the watchdog
  period re-arms it before the next goals are written (counted in ``stats``).
- EEPROM items are written only when they differ from what the servo holds (EEPROM wears), and
  torque is switched off only for such writes.
"""

from __future__ import annotations

import contextlib
import logging
import struct
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from dynamixel_sdk import port_handler as _sdk_port_handler
from dynamixel_sdk.packet_handler import PacketHandler
from dynamixel_sdk.robotis_def import (
    COMM_NOT_AVAILABLE,
    COMM_PORT_BUSY,
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_RX_WAITING,
    COMM_SUCCESS,
    COMM_TX_FAIL,
)
from numpy.typing import NDArray

from gimbalctl.clock import Clock, MonotonicClock
from gimbalctl.dynamixel import packets as packets
from gimbalctl.dynamixel.models import (
    BUS_WATCHDOG_UNIT_MS,
    DRIVE_MODE_REVERSE,
    DRIVE_MODE_TIME_BASED,
    OPERATING_MODE_POSITION,
    RETURN_DELAY_UNIT_US,
    ServoModel,
    get_model,
    model_by_number,
)
from gimbalctl.errors import (
    BusError,
    BusTimeoutError,
    CorruptReplyError,
    GimbalError,
    InputError,
    LimitError,
    ModelMismatchError,
    ServoAlarmError,
    ServoStatusError,
)

__all__ = ["BusStats", "ConnectReport", "DynamixelBus", "ServoHealth", "ServoInfo", "ServoSpec"]

log = logging.getLogger(__name__)

# Protocol 2.0 status error numbers (reference §2.3).
_STATUS_ERRORS = {
    1: "Result Fail (the instruction could not be processed)",
    2: "Instruction Error (undefined instruction, or Action without Reg Write)",
    3: "CRC Error (the servo received a corrupted packet)",
    4: "Data Range Error (value out of the item's range, or goals locked by the Bus Watchdog)",
    5: "Data Length Error (data shorter than the item)",
    6: "Data Limit Error (value outside the configured limit)",
    7: "Access Error (read-only/undefined address, or an EEPROM write with torque on)",
}
_P1_ALARM_BITS = 0x01 | 0x04 | 0x20  # input voltage, overheating, overload
_ALERT = 0x80


@dataclass(frozen=True)
class ServoSpec:
    """One servo the driver expects on the bus.

    Parameters
    ----------
    servo_id : int
        Dynamixel ID (0..252 for Protocol 2.0, 0..253 for 1.0).
    model : str or ServoModel
        Expected model, e.g. ``"XM430-W350"``; checked against the Ping reply at connect.
    min_tick, max_tick : int, optional
        Allowed goal range, ticks, inclusive; written to the servo's position limits at connect
        as a hardware backstop, and checked by :meth:`DynamixelBus.write_goals`. Default: the
        model's whole range (the servo's limits are then left as they are).
    profile_velocity_rad_s : float
        Profile Velocity (X) / Moving Speed (AX), rad/s; 0 = no profile, the servo follows each
        goal directly (right for goals streamed from a timed trajectory).
    profile_accel_rad_s2 : float
        Profile Acceleration, rad/s² (X only); 0 = none.
    """

    servo_id: int
    model: ServoModel | str
    min_tick: int | None = None
    max_tick: int | None = None
    profile_velocity_rad_s: float = 0.0
    profile_accel_rad_s2: float = 0.0

    def __post_init__(self) -> None:
        model = get_model(self.model)
        object.__setattr__(self, "model", model)
        if not isinstance(self.servo_id, int) or not 0 <= self.servo_id <= 0xFD:
            raise InputError(f"servo ID must be an integer 0..253, got {self.servo_id!r}")
        lo = model.tick_min if self.min_tick is None else self.min_tick
        hi = model.tick_max if self.max_tick is None else self.max_tick
        if not (isinstance(lo, int) and isinstance(hi, int)):
            raise InputError(
                f"servo ID {self.servo_id}: tick limits must be integers, "
                f"got {self.min_tick!r}, {self.max_tick!r}"
            )
        if not model.tick_min <= lo < hi <= model.tick_max:
            raise InputError(
                f"servo ID {self.servo_id}: tick limits [{lo}, {hi}] must satisfy "
                f"{model.tick_min} <= min < max <= {model.tick_max} ({model.name})"
            )

    @property
    def servo_model(self) -> ServoModel:
        """The model as a :class:`ServoModel`."""
        assert isinstance(self.model, ServoModel)
        return self.model

    @property
    def tick_range(self) -> tuple[int, int]:
        """``(min_tick, max_tick)`` with the model's defaults filled in."""
        m = self.servo_model
        return (
            m.tick_min if self.min_tick is None else self.min_tick,
            m.tick_max if self.max_tick is None else self.max_tick,
        )


@dataclass(frozen=True)
class ServoInfo:
    """A servo found on the bus: ID, Model Number (and model, if supported), firmware version."""

    servo_id: int
    model_number: int
    model: ServoModel | None
    firmware: int

    @property
    def model_name(self) -> str:
        """The model's name, or ``"unknown (N)"``."""
        return self.model.name if self.model else f"unknown ({self.model_number})"


@dataclass(frozen=True)
class ServoHealth:
    """One servo's health: Hardware Error Status bits and names, temperature (°C), voltage (V)."""

    servo_id: int
    hardware_error: int
    errors: tuple[str, ...]
    temperature_c: float
    voltage_v: float

    @classmethod
    def of(cls, model: ServoModel, servo_id: int, bits: int, temp: int, volt: int) -> ServoHealth:
        """From raw register values: error bits, temperature (°C), voltage (model units)."""
        names = tuple(model.hardware_error_names(bits))
        return cls(servo_id, bits, names, float(temp), volt * model.voltage_unit_v)


@dataclass
class ConnectReport:
    """What :meth:`DynamixelBus.connect` found and changed.

    Attributes
    ----------
    servos : dict
        ID -> :class:`ServoInfo`.
    fast_sync_read : bool
        Whether streaming reads use Fast Sync Read.
    written : dict
        ID -> list of ``"item old -> new"`` for every item the connect sequence changed.
    watchdog_cleared : list
        IDs whose Bus Watchdog had tripped (latched) and was cleared.
    """

    servos: dict[int, ServoInfo] = field(default_factory=dict)
    fast_sync_read: bool = False
    written: dict[int, list[str]] = field(default_factory=dict)
    watchdog_cleared: list[int] = field(default_factory=list)


@dataclass
class BusStats:
    """Counters since connect: ``timeouts`` and ``corrupt`` count every failed attempt (retried
    or raised), ``retries`` the attempts repeated after one, ``watchdog_rearms`` the re-arms."""

    retries: int = 0
    timeouts: int = 0
    corrupt: int = 0
    watchdog_rearms: int = 0


def _whole(value: Any, name: str) -> Any:
    """``value`` as an int if it is a whole number (e.g. 100.0 from a config), else InputError."""
    if value is None or (isinstance(value, int) and not isinstance(value, bool)):
        return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    raise InputError(f"{name} must be a whole number, got {value!r}")


def _as_spec(item: ServoSpec | Sequence[Any] | Mapping[str, Any]) -> ServoSpec:
    if isinstance(item, ServoSpec):
        return item
    if isinstance(item, Mapping):
        return ServoSpec(**item)
    return ServoSpec(*item)


class DynamixelBus:
    """The servos on one Dynamixel port.

    Parameters
    ----------
    port : str or port object
        A port name for :func:`.ports.open_port` (``/dev/ttyUSB0``, ``/dev/pts/N``,
        ``socket://127.0.0.1:P``, ``"sim"``), or an SDK ``PortHandler``-like object that is
        already open (e.g. ``simulator.InProcessPort(bus)``). The bus closes it in :meth:`close`.
    servos : sequence
        :class:`ServoSpec`, or tuples ``(servo_id, model, min_tick, max_tick)`` (trailing items
        optional), or mappings of ServoSpec's fields. Their order is the order of the tick arrays
        of :meth:`write_goals` and :meth:`read_positions`. May be empty for :meth:`scan`.
    baudrate : int
        Bits per second; must match the servos' Baud Rate.
    protocol : float
        1.0 (AX-12A) or 2.0 (X series); every servo's model must use it.
    latency_ms : float
        The USB adapter's latency timer, ms: sets the SDK's ``LATENCY_TIMER`` (process-wide)
        from :meth:`open` until :meth:`close`, which restores the previous value.
    retries : int
        Extra attempts of a failed read (timeout or corrupt reply) before it raises.
    return_delay_us : int or None
        Return Delay Time written at connect, µs (0..508, even); None leaves it as it is.
    watchdog_ms : int
        Bus Watchdog period while :meth:`streaming`, ms (multiple of 20, at most 2540); 0 = off.
        Protocol 2.0 only.
    fast_sync_read : bool or None
        Force Fast Sync Read on (True) or off (False); None = on when every servo's firmware
        supports it (X430 v45+).
    sim_config : mapping, optional
        The parsed config file, for ``port="sim"`` (see :func:`.ports.open_port`).
    clock : Clock, optional
        For the pauses of :meth:`reboot` between pings; default the port's ``clock`` attribute
        if it has one (the simulator's virtual clock), else the monotonic clock. Deadlines run
        on the port's own time base, like its packet timeouts.
    connect_timeout_s : float
        How long :meth:`connect` keeps pinging the first servo before it gives up, s (a servo
        just powered up, or a simulator process just started, answers late).
    """

    def __init__(
        self,
        port: str | Any,
        servos: Iterable[ServoSpec | Sequence[Any] | Mapping[str, Any]] = (),
        *,
        baudrate: int = 1_000_000,
        protocol: float = 2.0,
        latency_ms: float = 16.0,
        retries: int = 2,
        return_delay_us: int | None = None,
        watchdog_ms: int = 0,
        fast_sync_read: bool | None = None,
        sim_config: Mapping[str, Any] | None = None,
        clock: Clock | None = None,
        connect_timeout_s: float = 0.5,
    ) -> None:
        if protocol not in (1.0, 2.0):
            raise InputError(f"protocol must be 1.0 or 2.0, got {protocol!r}")
        self.protocol = float(protocol)
        self.servos: tuple[ServoSpec, ...] = tuple(_as_spec(s) for s in servos)
        self.ids: tuple[int, ...] = tuple(s.servo_id for s in self.servos)
        if len(set(self.ids)) != len(self.ids):
            raise InputError(f"duplicate servo IDs in {list(self.ids)!r}")
        for spec in self.servos:
            m = spec.servo_model
            if m.protocol != self.protocol:
                raise InputError(
                    f"servo ID {spec.servo_id}: {m.name} speaks Protocol {m.protocol}, "
                    f"the bus is configured for {self.protocol}"
                )
            if self.protocol == 2.0 and spec.servo_id > 0xFC:
                raise InputError(f"servo ID must be 0..252 for Protocol 2.0, got {spec.servo_id}")
        if self.servos:
            first = self.servos[0].servo_model
            for spec in self.servos[1:]:
                for item in ("goal_position", "present_position"):
                    if spec.servo_model.item(item) != first.item(item):
                        raise InputError(
                            f"servo ID {spec.servo_id}: {spec.servo_model.name} puts {item} "
                            f"elsewhere than {first.name}; one Sync Write cannot serve both"
                        )
        if not isinstance(retries, int) or retries < 0:
            raise InputError(f"retries must be an integer >= 0, got {retries!r}")
        return_delay_us = _whole(return_delay_us, "return_delay_us")
        if return_delay_us is not None and not (
            0 <= return_delay_us <= 254 * RETURN_DELAY_UNIT_US
            and return_delay_us % RETURN_DELAY_UNIT_US == 0
        ):
            raise InputError(
                f"return_delay_us must be an even integer 0..508, got {return_delay_us!r}"
            )
        watchdog_ms = _whole(watchdog_ms, "watchdog_ms")
        if not (
            0 <= watchdog_ms <= 127 * BUS_WATCHDOG_UNIT_MS
            and watchdog_ms % BUS_WATCHDOG_UNIT_MS == 0
        ):
            raise InputError(
                f"watchdog_ms must be a multiple of {BUS_WATCHDOG_UNIT_MS} in 0..2540, "
                f"got {watchdog_ms!r}"
            )
        if watchdog_ms and self.protocol == 1.0:
            raise InputError("watchdog_ms: Protocol 1.0 servos have no Bus Watchdog; use 0")
        self.port_name = port if isinstance(port, str) else getattr(port, "port_name", "port")
        self.baudrate = baudrate
        self.latency_ms = latency_ms
        self.retries = retries
        self.return_delay_us = return_delay_us
        self.watchdog_ms = watchdog_ms
        self.fast_sync_read_option = fast_sync_read
        if not (isinstance(connect_timeout_s, int | float) and connect_timeout_s >= 0):
            raise InputError(f"connect_timeout_s must be >= 0 s, got {connect_timeout_s!r}")
        self.connect_timeout_s = float(connect_timeout_s)
        self._sim_config = sim_config
        self._port: Any = None if isinstance(port, str) else port
        self._port_given = self._port is not None
        self._clock = clock
        self._ph = PacketHandler(self.protocol)
        self._lock = threading.RLock()
        self.stats = BusStats()
        self.report: ConnectReport | None = None
        self.fast = self.protocol == 2.0 and fast_sync_read is True  # None: decided at connect
        self._connected = False
        self._armed = False
        self._last_tx_ms = 0.0
        self._rx_bytes = 0
        self._saved_latency: float | None = None
        self._rearm_ms = 0.75 * watchdog_ms
        self._wait: Callable[[float], bool] | None = getattr(self._port, "wait_readable", None)
        self._lo = [s.tick_range[0] for s in self.servos]
        self._hi = [s.tick_range[1] for s in self.servos]
        self._build_streams()

    # -- lifecycle ----------------------------------------------------------------------------

    @property
    def port(self) -> Any:
        """The open port object (None before :meth:`open` / after :meth:`close`)."""
        return self._port

    @property
    def clock(self) -> Clock:
        """The clock used for waits: the injected one, the port's, or the monotonic clock."""
        if self._clock is None:
            self._clock = getattr(self._port, "clock", None) or MonotonicClock()
        return self._clock

    def open(self) -> None:
        """Open the port (if given by name) and set the latency timer; no bus traffic.

        The SDK's ``LATENCY_TIMER`` is a process-wide global: it is set here and restored to
        its previous value by :meth:`close`.
        """
        from gimbalctl.dynamixel.ports import open_port, set_latency_timer

        if self._saved_latency is None:
            self._saved_latency = _sdk_port_handler.LATENCY_TIMER
        if self._port is None and self._port_given:
            raise BusError(f"port {self.port_name!r} was closed; make a new DynamixelBus")
        if self._port is None:
            self._port = open_port(
                self.port_name,
                self.baudrate,
                latency_ms=self.latency_ms,
                sim_config=self._sim_config,
            )
        else:
            set_latency_timer(self.latency_ms)
            if not self._port.is_open and not self._port.setBaudRate(self.baudrate):
                raise BusError(f"port {self.port_name!r}: baud rate {self.baudrate!r} refused")
        self._wait = getattr(self._port, "wait_readable", None)

    def connect(self) -> ConnectReport:
        """Open, find and check every servo, configure it, and switch torque on.

        Sequence per servo: Ping (model number vs the configured model) and firmware; Status
        Return Level 2; no latched hardware error; with torque off only if an EEPROM item must
        change: Return Delay Time, Min/Max Position Limit = the spec's tick range, Operating Mode
        = position, Drive Mode = normal direction and velocity-based profile; then Profile
        Velocity/Acceleration; a tripped Bus Watchdog is cleared (reported) and left disarmed;
        last, Goal Position = Present Position and torque on.

        Raises
        ------
        BusTimeoutError
            A servo did not answer (names the ID, the baud rate and protocol).
        ModelMismatchError
            A servo is another model than configured.
        ServoAlarmError
            A servo has a latched hardware error (clear it with :meth:`reboot`).
        LimitError
            A servo's present position lies outside its configured tick range.
        """
        with self._lock:
            self.open()
            report = ConnectReport()
            for k, spec in enumerate(self.servos):
                if k == 0:
                    info = self._first_contact(spec.servo_id)
                else:
                    info = self.ping(spec.servo_id, alert_ok=True)
                report.servos[spec.servo_id] = info
                if info.model_number != spec.servo_model.model_number:
                    raise ModelMismatchError(
                        f"Ping reports model number {info.model_number} ({info.model_name}), "
                        f"configured {spec.servo_model.name} ({spec.servo_model.model_number})",
                        servo_id=spec.servo_id,
                    )
            for spec in self.servos:
                self._ensure_status_return_level(spec)
                self._check_no_alarm(spec)
                written = self._configure_eeprom(spec)
                written += self._configure_ram(spec)
                if self.protocol == 2.0 and self._clear_watchdog(spec):
                    report.watchdog_cleared.append(spec.servo_id)
                if written:
                    report.written[spec.servo_id] = written
            self.fast = self._choose_fast(report)
            report.fast_sync_read = self.fast
            self._build_streams()
            self.torque(True)
            self.report = report
            self._connected = True
            for sid, items in report.written.items():
                log.info("servo ID %d configured: %s", sid, "; ".join(items))
            for sid in report.watchdog_cleared:
                log.warning("servo ID %d: Bus Watchdog had tripped; cleared", sid)
            return report

    def close(self) -> None:
        """Release the port; safe to call twice, and after an interrupted transaction.

        Servos keep their torque and last goal. Clears the SDK's ``is_using`` flag, which an
        exception between an SDK tx and rx leaves set.
        """
        port, self._port = self._port, None
        self._connected = False
        self._armed = False
        if self._saved_latency is not None:
            _sdk_port_handler.LATENCY_TIMER = self._saved_latency
            self._saved_latency = None
        if port is None:
            return
        port.is_using = False
        try:
            port.closePort()
        except Exception as exc:  # closing must not mask the error that led here
            log.warning("closing port %r: %s", self.port_name, exc)

    def __enter__(self) -> DynamixelBus:
        try:
            self.connect()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- streaming ----------------------------------------------------------------------------

    def write_goals(self, ticks: NDArray[np.integer[Any]] | Iterable[int]) -> None:
        """Write one goal per servo (ticks, in ``servos`` order) in one Sync Write (no reply).

        Raises
        ------
        LimitError
            A goal is outside its servo's ``[min_tick, max_tick]`` (nothing is sent).
        InputError
            Wrong count, or a value that is not an integer.
        """
        values = ticks.tolist() if isinstance(ticks, np.ndarray) else list(ticks)
        if len(values) != len(self.ids):
            raise InputError(
                f"expected {len(self.ids)} goals for IDs {list(self.ids)}, got {len(values)}"
            )
        for v, lo, hi, sid in zip(values, self._lo, self._hi, self.ids, strict=True):
            if not lo <= v <= hi:
                raise LimitError(f"goal tick {v!r} for servo ID {sid} outside [{lo}, {hi}]")
        with self._lock:
            pkt = self._goal_writer.build(values)
            port = self._require_port()
            if self._armed and port.getCurrentTime() - self._last_tx_ms > self._rearm_ms:
                self._arm_watchdog()
                self.stats.watchdog_rearms += 1
            if port.writePort(pkt) != len(pkt):
                self._raise_for(COMM_TX_FAIL, 0, None, "Sync Write of goal positions")
            self._last_tx_ms = port.getCurrentTime()

    def read_positions(self) -> NDArray[np.int64]:
        """Present Position of every servo, ticks (int64 array in ``servos`` order).

        One Fast Sync Read (or Sync Read) on Protocol 2.0, one Read per servo on 1.0; retried
        ``retries`` times on a timeout or corrupt reply.

        Raises
        ------
        BusTimeoutError, CorruptReplyError
            After the retries; names the servo that did not answer (found by pinging each).
        ServoAlarmError
            A servo's status has the hardware alert bit (names the Hardware Error Status bits).
        ServoStatusError
            A servo's status carries an error number.
        """
        values, _ = self._read_block(self._pos_reader, "read Present Position", alert_ok=False)
        return np.array(values, dtype=np.int64)

    @contextlib.contextmanager
    def streaming(self) -> Iterator[DynamixelBus]:
        """Arm the Bus Watchdog (``watchdog_ms``) for the block, disarm it after.

        While armed, each servo stops by itself if the host is silent longer than the period
        (dead-man switch). Without a watchdog (``watchdog_ms=0`` or Protocol 1.0) this does
        nothing.
        """
        if not self.watchdog_ms:
            yield self
            return
        ok = False
        try:
            with self._lock:  # inside the try: an interrupt while arming still disarms
                self._arm_watchdog()
                self._armed = True
            yield self
            ok = True
        finally:
            self._armed = False
            try:
                self._disarm_watchdog()
            except GimbalError:
                if ok:
                    raise
                log.warning("could not disarm the Bus Watchdog after an error", exc_info=True)

    # -- health, stop, torque -----------------------------------------------------------------

    def read_health(self) -> dict[int, ServoHealth]:
        """Hardware Error Status, temperature (°C) and input voltage (V) of every servo.

        Reports hardware errors instead of raising them; raises on bus failures and on status
        error numbers, as :meth:`read_positions`.
        """
        with self._lock:
            out: dict[int, ServoHealth] = {}
            if self.protocol == 2.0:
                hw, _ = self._read_block(
                    self._hw_reader, "read Hardware Error Status", alert_ok=True
                )
                env, _ = self._read_block(
                    self._env_reader, "read voltage and temperature", alert_ok=True
                )
                for spec, bits, (volt, temp) in zip(self.servos, hw, env, strict=True):
                    out[spec.servo_id] = ServoHealth.of(spec.servo_model, spec.servo_id, bits,
                                                        temp, volt)
                return out
            for spec in self.servos:
                m = spec.servo_model
                (volt, temp), error = self._read1(
                    spec,
                    m.item("present_input_voltage").address,
                    "BB",
                    "read voltage and temperature",
                    alert_ok=True,
                )
                bits = error & _P1_ALARM_BITS
                out[spec.servo_id] = ServoHealth.of(m, spec.servo_id, bits, temp, volt)
            return out

    def stop(self) -> dict[int, GimbalError]:
        """Hold every servo where it is: write its Present Position as its Goal Position.

        Best effort, never raises a :class:`GimbalError`: returns ``{servo ID: error}`` for the
        servos it could not hold (empty when all are held). Those keep their last goal.
        """
        failed: dict[int, GimbalError] = {}
        with self._lock:
            if self._port is None:
                return {sid: BusError("port is closed") for sid in self.ids}
            held: dict[int, int] = {}
            try:
                values, _ = self._read_block(
                    self._pos_reader, "read Present Position", alert_ok=True, isolate=False
                )
                held = dict(zip(self.ids, values, strict=True))
            except GimbalError:
                for spec in self.servos:
                    try:
                        held[spec.servo_id] = self.read(
                            spec.servo_id, "present_position", alert_ok=True
                        )
                    except GimbalError as exc:
                        failed[spec.servo_id] = exc
            if held:
                try:
                    self._write_goals_subset(held)
                except GimbalError as exc:
                    failed.update(dict.fromkeys(held, exc))
        for sid, err in failed.items():
            log.error("stop: servo ID %d not held: %s", sid, err)
        return failed

    def torque(self, on: bool) -> None:
        """Switch torque on or off on every servo.

        Switching on first writes Present Position as Goal Position, so no servo jumps;
        :class:`LimitError` if a present position is outside its servo's tick range.
        """
        with self._lock:
            if on:
                for spec in self.servos:
                    present = self.read(spec.servo_id, "present_position")
                    lo, hi = spec.tick_range
                    if not lo <= present <= hi:
                        raise LimitError(
                            f"servo ID {spec.servo_id}: present position tick {present} is "
                            f"outside the configured range [{lo}, {hi}]; move it into range "
                            "with torque off before enabling torque"
                        )
                    self.write(spec.servo_id, "goal_position", present)
            for spec in self.servos:
                self.write(spec.servo_id, "torque_enable", 1 if on else 0)

    # -- discovery and maintenance -------------------------------------------------------------

    def ping(self, servo_id: int, *, alert_ok: bool = False) -> ServoInfo:
        """Ping one servo; its model number and firmware version.

        Raises BusTimeoutError (naming the ID, baud rate and protocol) if it does not answer.
        """
        with self._lock:
            self._require_port()
            return self._ping_once(servo_id, retries=None, alert_ok=alert_ok)

    def scan(self, ids: Iterable[int] | None = None) -> list[ServoInfo]:
        """Find the servos on the bus: broadcast Ping (2.0), else a Ping of each ID.

        Parameters
        ----------
        ids : iterable of int, optional
            IDs to try one by one; default every ID (broadcast Ping on Protocol 2.0, which waits
            its whole window, ~0.8 s at 1 Mbps).
        """
        with self._lock:
            self._require_port()
            found: list[ServoInfo] = []
            if ids is None and self.protocol == 2.0:
                try:
                    data_list, result = self._ph.broadcastPing(self._port)
                except (IndexError, KeyError, UnboundLocalError):  # its parser on odd bytes
                    data_list, result = {}, COMM_RX_CORRUPT
                finally:
                    self._port.is_using = False
                if result == COMM_RX_TIMEOUT and not data_list:
                    return []
                self._raise_for(result, 0, None, "broadcast ping")
                for sid in sorted(data_list):
                    number, firmware = data_list[sid]
                    found.append(ServoInfo(sid, number, model_by_number(number), firmware))
                return found
            # Every ID: one try each (a missing ID costs a whole timeout); listed IDs: retried.
            retries = 0 if ids is None else self.retries
            candidates = range(0, 0xFD if self.protocol == 2.0 else 0xFE) if ids is None else ids
            for sid in candidates:
                try:
                    found.append(self._ping_once(sid, retries=retries))
                except BusTimeoutError:
                    continue
            return found

    def reboot(self, servo_id: int, *, timeout_s: float = 2.0) -> ServoInfo:
        """Reboot one servo (Protocol 2.0), which clears a latched hardware error.

        Waits (up to ``timeout_s``, s) until it answers a Ping again, pausing 50 ms on
        :attr:`clock` between tries, then re-applies its RAM settings
        (profile, watchdog disarmed). Torque is off afterwards: call :meth:`torque`.
        """
        if self.protocol != 2.0:
            raise BusError("Reboot is not available in Protocol 1.0")
        with self._lock:
            self._require_port()
            self._sdk(servo_id, "reboot", self._ph.reboot, alert_ok=True, retries=0)
            port = self._port
            deadline_ms = port.getCurrentTime() + 1000.0 * timeout_s  # the port's own time base
            while True:
                try:
                    info = self._ping_once(servo_id)
                    break
                except BusTimeoutError:
                    if port.getCurrentTime() >= deadline_ms:
                        raise BusTimeoutError(
                            f"no answer to Ping within {timeout_s} s after reboot",
                            servo_id=servo_id,
                        ) from None
                    self.clock.sleep(0.05)
            for spec in self.servos:
                if spec.servo_id == servo_id:
                    self._configure_ram(spec)
            return info

    # -- single items -------------------------------------------------------------------------

    def read(self, servo_id: int, item: str, *, alert_ok: bool = False) -> int:
        """Read control-table ``item`` (e.g. ``"present_temperature"``) of one servo, signed."""
        with self._lock:
            ci = self._model_of(servo_id).item(item)
            data, _ = self._sdk(
                servo_id, f"read {item}", self._ph.readTxRx, ci.address, ci.size, alert_ok=alert_ok
            )
            return ci.to_signed(int.from_bytes(bytes(data), "little"))

    def write(self, servo_id: int, item: str, value: int, *, alert_ok: bool = False) -> None:
        """Write ``value`` to control-table ``item`` of one servo and check its status reply."""
        with self._lock:
            ci = self._model_of(servo_id).item(item)
            lo = -(1 << (8 * ci.size - 1)) if ci.signed else 0
            hi = (1 << (8 * ci.size - (1 if ci.signed else 0))) - 1
            if not (isinstance(value, int) and lo <= value <= hi):
                raise InputError(
                    f"servo ID {servo_id}: {item} value {value!r} does not fit [{lo}, {hi}]"
                )
            data = list(value.to_bytes(ci.size, "little", signed=ci.signed))
            action = f"write {item} = {value}"
            body = bytes([packets.INST_WRITE, ci.address & 0xFF, ci.address >> 8, *data])
            if self.protocol == 2.0 and b"\xff\xff\xfd" in body:
                self._write_stuffed(servo_id, ci.address, bytes(data), action, alert_ok)
                return
            self._sdk(
                servo_id, action, self._ph.writeTxRx, ci.address, ci.size, data, alert_ok=alert_ok
            )

    # -- internals: the one place where results become exceptions ------------------------------

    def _retrying(self, code: int) -> None:
        """Count a failed attempt that will be retried (its kind, and the retry)."""
        self.stats.retries += 1
        if code == COMM_RX_TIMEOUT:
            self.stats.timeouts += 1
        elif code == COMM_RX_CORRUPT:
            self.stats.corrupt += 1

    def _raise_for(
        self, result: int, error: int, servo_id: int | None, action: str, *, alert_ok: bool = False
    ) -> None:
        """Turn an SDK result code or a status error byte into our exception (or return)."""
        if result != COMM_SUCCESS:
            if result == COMM_RX_TIMEOUT:
                self.stats.timeouts += 1
                raise BusTimeoutError(
                    f"{action}: no status packet (check the ID, baud rate {self.baudrate}, "
                    f"Protocol {self.protocol}, wiring and power)",
                    servo_id=servo_id,
                )
            if result == COMM_RX_CORRUPT:
                self.stats.corrupt += 1
                raise CorruptReplyError(
                    f"{action}: incorrect status packet (CRC, length or framing)", servo_id=servo_id
                )
            who = f" (servo ID {servo_id})" if servo_id is not None else ""
            if result == COMM_PORT_BUSY:
                raise BusError(f"{action}: port {self.port_name!r} is busy{who}")
            if result == COMM_NOT_AVAILABLE:
                raise BusError(f"{action}: not available in Protocol {self.protocol}{who}")
            raise BusError(f"{action}: {self._ph.getTxRxResult(result)} (code {result}){who}")
        if not error:
            return
        if self.protocol == 2.0:
            if error & _ALERT and not alert_ok:
                raise ServoAlarmError(
                    f"{action}: hardware alert: {self._alarm_detail(servo_id)}", servo_id=servo_id
                )
            number = error & 0x7F
            if number:
                name = _STATUS_ERRORS.get(number, f"unknown error number {number}")
                raise ServoStatusError(f"{action}: {name}", servo_id=servo_id)
            return
        model = self._model_of(servo_id) if servo_id in self.ids else get_model("AX-12A")
        alarm, other = error & _P1_ALARM_BITS, error & ~_P1_ALARM_BITS
        if alarm and not alert_ok:
            names = ", ".join(model.hardware_error_names(alarm))
            raise ServoAlarmError(f"{action}: {names}", servo_id=servo_id)
        if other:
            names = ", ".join(model.hardware_error_names(other))
            raise ServoStatusError(f"{action}: {names}", servo_id=servo_id)

    def _alarm_detail(self, servo_id: int | None) -> str:
        if servo_id is None or servo_id not in self.ids:
            return "Hardware Error Status not read"
        try:
            bits = self.read(servo_id, "hardware_error_status", alert_ok=True)
        except GimbalError as exc:
            return f"Hardware Error Status unreadable ({exc})"
        names = self._model_of(servo_id).hardware_error_names(bits)
        return (
            f"Hardware Error Status 0x{bits:02X} ({', '.join(names) or 'no bits set'}); "
            "torque is off until the servo is rebooted"
        )

    def _sdk(
        self,
        servo_id: int,
        action: str,
        fn: Callable[..., tuple[Any, ...]],
        *args: Any,
        alert_ok: bool = False,
        retries: int | None = None,
    ) -> tuple[Any, int]:
        """Call an SDK ``PacketHandler`` method for one servo; retry, guard, translate."""
        port = self._require_port()
        attempts = 1 + (self.retries if retries is None else retries)
        for attempt in range(attempts):
            try:
                out = fn(port, servo_id, *args)
            except IndexError:  # a short status packet inside the SDK (B3)
                out = (None, COMM_RX_CORRUPT, 0)
            finally:
                port.is_using = False
            self._last_tx_ms = port.getCurrentTime()
            if len(out) == 2:
                value, (result, error) = None, out
            else:
                value, result, error = out
            if (
                result == COMM_SUCCESS
                and fn == self._ph.readTxRx
                and not error
                and (value is None or len(value) != args[1])
            ):
                result = COMM_RX_CORRUPT  # the SDK does not check the length
            if result in (COMM_RX_TIMEOUT, COMM_RX_CORRUPT) and attempt + 1 < attempts:
                self._retrying(result)
                if result == COMM_RX_TIMEOUT:
                    self._drain(14, 11 + (args[1] if fn == self._ph.readTxRx else 3))
                continue
            self._raise_for(result, error, servo_id, action, alert_ok=alert_ok)
            if fn == self._ph.readTxRx and (value is None or len(value) != args[1]):
                raise ServoStatusError(f"{action}: status without data", servo_id=servo_id)
            return value, error
        raise AssertionError("unreachable")  # pragma: no cover

    def _first_contact(self, servo_id: int) -> ServoInfo:
        """Ping ``servo_id`` until it answers or ``connect_timeout_s`` passes.

        A servo just powered up, or a simulator process just started, may need tens of ms
        before it answers, longer than a packet timeout with a 1 ms latency timer.
        """
        port = self._port
        # The port's own time base (the one its timeouts run on), so the loop always ends,
        # even when an injected clock is virtual and the port is real.
        deadline_ms = port.getCurrentTime() + 1000.0 * self.connect_timeout_s
        while True:
            try:
                return self._ping_once(servo_id, retries=0, alert_ok=True)
            except BusTimeoutError:
                if port.getCurrentTime() >= deadline_ms:
                    raise BusTimeoutError(
                        f"no answer to Ping within {self.connect_timeout_s:g} s (check the ID, "
                        f"baud rate {self.baudrate}, Protocol {self.protocol}, wiring and power)",
                        servo_id=servo_id,
                    ) from None
                self._drain(14, 14)

    def _ping_once(
        self, servo_id: int, *, retries: int | None = 0, alert_ok: bool = True
    ) -> ServoInfo:
        model_number, _ = self._sdk(
            servo_id, "ping", self._ph.ping, alert_ok=alert_ok, retries=retries
        )
        model = model_by_number(model_number)
        fw_addr = (
            model.item("firmware_version").address if model else (6 if self.protocol == 2.0 else 2)
        )
        data, _ = self._sdk(
            servo_id, "read Firmware Version", self._ph.readTxRx, fw_addr, 1, alert_ok=True
        )
        return ServoInfo(servo_id, model_number, model, data[0])

    def _write_stuffed(
        self, servo_id: int, address: int, data: bytes, action: str, alert_ok: bool
    ) -> None:
        request = packets.instruction_packet(
            servo_id, packets.INST_WRITE, struct.pack("<H", address) + data
        )

        def parse(buf: bytearray) -> tuple[int, int | None, Any, Any]:
            code, _, rid, error, _ = packets.parse_status(buf)
            if code == COMM_SUCCESS and rid != servo_id:
                code = COMM_RX_CORRUPT
            return code, servo_id, None, error

        for attempt in range(1 + self.retries):
            code, _, _, error = self._exchange(request, parse, 11, 11)
            if code in (COMM_RX_TIMEOUT, COMM_RX_CORRUPT) and attempt < self.retries:
                self._retrying(code)
                continue
            self._raise_for(code, error or 0, servo_id, action, alert_ok=alert_ok)
            return

    # -- internals: our own packets on the SDK's port -------------------------------------------

    def _build_streams(self) -> None:
        if not self.servos:
            return
        m = self.servos[0].servo_model
        goal, present = m.item("goal_position"), m.item("present_position")
        if self.protocol == 2.0:
            self._goal_writer: Any = packets.SyncWrite(
                goal.address, goal.size, self.ids, signed=goal.signed
            )
            self._pos_reader: Any = packets.SyncRead(
                present.address, [(present.size, present.signed)], self.ids, fast=self.fast
            )
            hw = m.item("hardware_error_status")
            self._hw_reader = packets.SyncRead(hw.address, [(1, False)], self.ids, fast=self.fast)
            volt, temp = m.item("present_input_voltage"), m.item("present_temperature")
            assert temp.address == volt.address + volt.size
            self._env_reader = packets.SyncRead(
                volt.address, [(volt.size, False), (temp.size, False)], self.ids, fast=self.fast
            )
        else:
            self._goal_writer = packets.SyncWrite1(goal.address, goal.size, self.ids)
            self._pos_reader = (present.address, "<H" if present.size == 2 else "<B")

    def _timeout_ms(self, tx_bytes: int, rx_bytes: int) -> float:
        port = self._port
        # Return Delay Time per servo: the configured one, else the largest possible (508 µs).
        rdt_ms = 0.508 if self.return_delay_us is None else self.return_delay_us / 1000.0
        return (
            port.tx_time_per_byte * (tx_bytes + rx_bytes)
            + 2.0 * _sdk_port_handler.LATENCY_TIMER
            + 2.0
            + rdt_ms * max(1, len(self.ids))
        )

    def _exchange(
        self,
        request: bytes,
        parse: Callable[[bytearray], tuple[int, int | None, Any, Any]],
        expect: int,
        rx_estimate: int,
    ) -> tuple[int, int | None, Any, Any]:
        """Send ``request``, collect the reply until ``parse`` accepts it or the timeout."""
        port = self._require_port()
        port.clearPort()
        if port.writePort(request) != len(request):
            return COMM_TX_FAIL, None, None, None
        port.setPacketTimeoutMillis(self._timeout_ms(len(request), rx_estimate))
        wait = self._wait
        buf = bytearray()
        while True:
            need = expect - len(buf)
            chunk = port.readPort(need if need > 0 else packets.MAX_PACKET - len(buf))
            if chunk:
                buf += chunk
                if len(buf) >= expect:
                    out = parse(buf)
                    if out[0] != COMM_RX_WAITING:
                        break
                    if len(buf) >= packets.MAX_PACKET:
                        out = (COMM_RX_CORRUPT, *out[1:])
                        break
                continue
            if port.isPacketTimeout():
                out = parse(buf)
                if out[0] == COMM_RX_WAITING:
                    # Incomplete: the servo that parse names did not (fully) answer.
                    out = (COMM_RX_TIMEOUT, *out[1:])
                break
            if wait is not None:
                wait(max(0.0, port.packet_timeout - port.getTimeSinceStart()) / 1000.0)
        self._last_tx_ms = port.getCurrentTime()
        self._rx_bytes = len(buf)
        return out

    def _drain(self, tx_bytes: int, rx_bytes: int) -> None:
        """After a timeout, discard whatever arrives for one more timeout window.

        A reply that comes late would otherwise be taken for the answer to the retry. (One that
        comes later still can be: the protocol has no sequence numbers.)
        """
        port = self._port
        port.setPacketTimeoutMillis(self._timeout_ms(tx_bytes, rx_bytes))
        wait = self._wait
        while True:
            if port.readPort(packets.MAX_PACKET):
                continue
            if port.isPacketTimeout():
                break
            if wait is not None:
                wait(max(0.0, port.packet_timeout - port.getTimeSinceStart()) / 1000.0)
        port.clearPort()

    def _read_block(
        self, reader: Any, action: str, *, alert_ok: bool, isolate: bool = True
    ) -> tuple[list[Any], list[int]]:
        """One group read with retries; values (a scalar per servo if one field) and errors."""
        with self._lock:
            if self.protocol == 1.0:
                return self._read_each(reader, action, alert_ok)
            for attempt in range(1 + self.retries):
                code, bad, values, errors = self._exchange(
                    reader.request, reader.parse, reader.reply_length, reader.reply_length
                )
                if code == COMM_SUCCESS or code not in (COMM_RX_TIMEOUT, COMM_RX_CORRUPT):
                    break
                if attempt < self.retries:
                    self._retrying(code)
                    if code == COMM_RX_TIMEOUT:
                        self._drain(len(reader.request), reader.reply_length)
            if code != COMM_SUCCESS:
                if isolate and code == COMM_RX_TIMEOUT:
                    bad = self._find_silent(bad)
                got = f"{action} (got {self._rx_bytes} of {reader.reply_length} reply bytes)"
                self._raise_for(code, 0, bad, got)
            for sid, err, val in zip(self.ids, errors, values, strict=True):
                if err:
                    self._raise_for(COMM_SUCCESS, err, sid, action, alert_ok=alert_ok)
                if val is None:
                    self._raise_for(COMM_RX_CORRUPT, 0, sid, f"{action}: status without data")
            if reader.nfields == 1:
                return [v[0] for v in values], errors
            return values, errors

    def _read_each(self, reader: Any, action: str, alert_ok: bool) -> tuple[list[Any], list[int]]:
        address, fmt = reader
        values, errors = [], []
        for spec in self.servos:
            (value,), error = self._read1(spec, address, fmt[1:], action, alert_ok)
            values.append(value)
            errors.append(error)
        return values, errors

    def _read1(
        self, spec: ServoSpec, address: int, fmt: str, action: str, alert_ok: bool
    ) -> tuple[tuple[int, ...], int]:
        """Protocol 1.0: one Read of ``struct`` format ``fmt`` (little-endian) from one servo."""
        size = struct.calcsize("<" + fmt)
        sid = spec.servo_id
        request = packets.read_request1(sid, address, size)

        def parse(buf: bytearray) -> tuple[int, int | None, Any, Any]:
            code, error, data = packets.parse_status1(buf, sid, size)
            return code, sid, data, error

        for attempt in range(1 + self.retries):
            code, _, data, error = self._exchange(request, parse, 6 + size, 6 + size)
            if code == COMM_SUCCESS or code not in (COMM_RX_TIMEOUT, COMM_RX_CORRUPT):
                break
            if attempt < self.retries:
                self._retrying(code)
                if code == COMM_RX_TIMEOUT:
                    self._drain(len(request), 6 + size)
        self._raise_for(code, error or 0, sid, action, alert_ok=alert_ok)
        if data is None:
            self._raise_for(COMM_RX_CORRUPT, 0, sid, f"{action}: status without data")
        return struct.unpack("<" + fmt, data), error or 0

    def _find_silent(self, guess: int | None) -> int | None:
        """The first servo that does not answer a Ping (after a group timeout), else ``guess``."""
        for sid in self.ids:
            try:
                self._sdk(sid, "ping", self._ph.ping, alert_ok=True, retries=0)
            except BusTimeoutError:
                return sid
            except GimbalError:
                continue
        return guess

    def _write_goals_subset(self, goals: Mapping[int, int]) -> None:
        m = self.servos[0].servo_model
        goal = m.item("goal_position")
        ids = list(goals)
        if self.protocol == 2.0:
            writer: Any = packets.SyncWrite(goal.address, goal.size, ids, signed=goal.signed)
        else:
            writer = packets.SyncWrite1(goal.address, goal.size, ids)
        pkt = writer.build([goals[i] for i in ids])
        port = self._require_port()
        if port.writePort(pkt) != len(pkt):
            self._raise_for(COMM_TX_FAIL, 0, None, "Sync Write of goal positions")
        self._last_tx_ms = port.getCurrentTime()

    # -- internals: connect steps -------------------------------------------------------------

    def _require_port(self) -> Any:
        if self._port is None or not self._port.is_open:
            raise BusError(f"port {self.port_name!r} is not open (call connect() or open())")
        return self._port

    def _model_of(self, servo_id: int) -> ServoModel:
        for spec in self.servos:
            if spec.servo_id == servo_id:
                return spec.servo_model
        raise InputError(
            f"servo ID {servo_id} is not configured on this bus (configured: {list(self.ids)})"
        )

    def _ensure_status_return_level(self, spec: ServoSpec) -> None:
        """Make the servo answer every instruction (Status Return Level 2)."""
        sid = spec.servo_id
        try:
            level = self.read(sid, "status_return_level", alert_ok=True)
        except BusTimeoutError:
            level = 0  # answers Ping only
        if level != 2:
            ci = spec.servo_model.item("status_return_level")
            try:
                self._ph.writeTxOnly(self._port, sid, ci.address, 1, [2])
            finally:
                self._port.is_using = False
            if self.read(sid, "status_return_level", alert_ok=True) != 2:
                raise ServoStatusError("Status Return Level could not be set to 2", servo_id=sid)

    def _check_no_alarm(self, spec: ServoSpec) -> None:
        if self.protocol != 2.0:
            return
        bits = self.read(spec.servo_id, "hardware_error_status", alert_ok=True)
        if bits:
            names = ", ".join(spec.servo_model.hardware_error_names(bits))
            raise ServoAlarmError(
                f"Hardware Error Status 0x{bits:02X} ({names}) is latched; torque stays off "
                "until the servo is rebooted (DynamixelBus.reboot)",
                servo_id=spec.servo_id,
            )

    def _configure_eeprom(self, spec: ServoSpec) -> list[str]:
        sid, m = spec.servo_id, spec.servo_model
        wanted: dict[str, int] = {}
        if self.return_delay_us is not None:
            wanted["return_delay_time"] = self.return_delay_us // RETURN_DELAY_UNIT_US
        if spec.min_tick is not None or spec.max_tick is not None:
            lo, hi = spec.tick_range
            wanted["min_position_limit"] = lo
            wanted["max_position_limit"] = hi
        if m.has("operating_mode"):
            wanted["operating_mode"] = OPERATING_MODE_POSITION
        current = {item: self.read(sid, item, alert_ok=True) for item in wanted}
        if m.has("drive_mode"):
            drive = self.read(sid, "drive_mode", alert_ok=True)
            current["drive_mode"] = drive
            wanted["drive_mode"] = drive & ~(DRIVE_MODE_REVERSE | DRIVE_MODE_TIME_BASED)
        changes = {k: v for k, v in wanted.items() if current[k] != v}
        if not changes:
            return []
        self.write(sid, "torque_enable", 0, alert_ok=True)
        # Operating Mode first: changing it resets other items (reference §3.1). Of the two
        # limits, the one that keeps min <= max at every step goes first.
        raise_range = changes.get("min_position_limit", -1) > current.get("max_position_limit", 0)
        rank = {"operating_mode": 0, "max_position_limit": 1 if raise_range else 2}
        order = sorted(changes, key=lambda k: rank.get(k, 2 if raise_range else 1))
        for item in order:
            self.write(sid, item, changes[item], alert_ok=True)
        return [f"{item} {current[item]} -> {changes[item]}" for item in order]

    def _configure_ram(self, spec: ServoSpec) -> list[str]:
        sid, m = spec.servo_id, spec.servo_model
        wanted: dict[str, int] = {}
        if m.has("profile_velocity"):
            wanted["profile_velocity"] = m.velocity_to_units(spec.profile_velocity_rad_s)
            wanted["profile_acceleration"] = m.accel_to_units(spec.profile_accel_rad_s2)
        elif m.has("moving_speed"):
            wanted["moving_speed"] = m.velocity_to_units(spec.profile_velocity_rad_s)
        written = []
        for item, value in wanted.items():
            old = self.read(sid, item, alert_ok=True)
            if old != value:
                self.write(sid, item, value, alert_ok=True)
                written.append(f"{item} {old} -> {value}")
        return written

    def _clear_watchdog(self, spec: ServoSpec) -> bool:
        """Disarm the Bus Watchdog; True if it had tripped (reads -1) and was cleared."""
        value = self.read(spec.servo_id, "bus_watchdog", alert_ok=True)
        if value != 0:
            self.write(spec.servo_id, "bus_watchdog", 0, alert_ok=True)
        return value < 0

    def _arm_watchdog(self) -> None:
        units = self.watchdog_ms // BUS_WATCHDOG_UNIT_MS
        for sid in self.ids:
            self.write(sid, "bus_watchdog", 0)  # clears a tripped (latched) state
            self.write(sid, "bus_watchdog", units)
        self._rearm_ms = 0.75 * self.watchdog_ms

    def _disarm_watchdog(self) -> None:
        for sid in self.ids:
            self.write(sid, "bus_watchdog", 0, alert_ok=True)

    def _choose_fast(self, report: ConnectReport) -> bool:
        if self.protocol != 2.0 or not self.servos:
            return False
        if self.fast_sync_read_option is not None:
            return bool(self.fast_sync_read_option)
        for spec in self.servos:
            need = spec.servo_model.fast_sync_read_firmware
            if need is None or report.servos[spec.servo_id].firmware < need:
                return False
        return True
