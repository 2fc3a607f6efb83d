"""The Dynamixel driver's façade: servo IDs, models and ticks on one bus; nothing about joints.

:class:`DynamixelBus` owns one port (see :mod:`gimbalctl.dynamixel.ports`) and the servos on it::

    bus = DynamixelBus("/dev/ttyUSB0", [(1, "XM430-W350", 0, 4095), (2, "XM430-W350", 1000, 3000)],
                       baudrate=1_000_000, latency_ms=1, return_delay_us=0, watchdog_ms=100)
    with bus:                          # connect(): ping, check models, configure, torque on
        with bus.streaming():          # arms the Bus Watchdog (dead-man switch) for the move
            for goals in trajectory_ticks:
                bus.write_goals(goals)         # one Sync Write of every goal, ticks
                ticks = bus.read_positions()   # one (Fast) Sync Read, ticks (int64 array)
        bus.read_health()              # Hardware Error Status, temperature, voltage per servo

It composes the driver's rooms (docs/dynamixel.md §1.6 lists the SDK's traps they guard):

- :mod:`.protocol`: Protocol 1.0 or 2.0, chosen once here; nothing below tests the version;
- :mod:`.link`: one transaction at a time under one lock, the one retry helper, and the one
  place where SDK result codes and status error bytes become :mod:`gimbalctl.errors`;
- :mod:`.streams`: the goal Sync Write and the (Fast) Sync Read / per-servo reads;
- :mod:`.connect`, :mod:`.discovery`, :mod:`.health`, :mod:`.watchdog`: connect-time setup,
  Ping and scans, health reads, the Bus Watchdog.

Policies:

- A failed read is retried ``retries`` times; after a group read times out for good, the dead
  servo is found by pinging each ID, and the error names it.
- :meth:`stop` holds every servo where it is: it reads Present Position and writes it back as the
  goal. Torque stays on, so a camera does not drop. A servo that cannot be read keeps its last
  goal (at most one control step away) and is reported, not raised.
- The Bus Watchdog is disarmed outside :meth:`streaming`, because an idle host would otherwise
  trip it and the servos would then silently ignore every Sync Write (the goals are locked until
  the watchdog is cleared). Inside :meth:`streaming`, a pause longer than 3/4 of the watchdog
  period re-arms it before the next goals are written (counted in ``stats``).

Must not import the simulator (a simulated port comes in as a port object), nor anything of
rotations, planning, the controller or the CLI.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from dynamixel_sdk import port_handler as sdk_port_handler
from numpy.typing import NDArray

from gimbalctl.clock import Clock, MonotonicClock
from gimbalctl.dynamixel import discovery, watchdog
from gimbalctl.dynamixel.connect import (
    ConnectReport,
    choose_fast_sync_read,
    configure,
    configure_ram,
    find_servos,
    return_delay_option,
)
from gimbalctl.dynamixel.health import ServoHealth, raise_for_alarms, read_health
from gimbalctl.dynamixel.link import BusStats, Link
from gimbalctl.dynamixel.ports import open_port, set_latency_timer
from gimbalctl.dynamixel.protocol import protocol_for
from gimbalctl.dynamixel.servos import ServoInfo, ServoSpec, as_spec, one_bus
from gimbalctl.dynamixel.streams import Streams
from gimbalctl.errors import BusError, GimbalError, InputError, LimitError

__all__ = [
    "BusStats",
    "ConnectReport",
    "DynamixelBus",
    "ServoHealth",
    "ServoInfo",
    "ServoSpec",
    "raise_for_alarms",
]

log = logging.getLogger(__name__)


class DynamixelBus:
    """The servos on one Dynamixel port.

    Parameters
    ----------
    port : str or port object
        A port name for :func:`.ports.open_port` (``/dev/ttyUSB0``, ``/dev/pts/N``,
        ``socket://127.0.0.1:P``), or an SDK ``PortHandler``-like object (e.g.
        ``simulator.InProcessPort(bus)``), opened by :meth:`open` if it is not open yet. The
        bus closes it in :meth:`close`.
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
        clock: Clock | None = None,
        connect_timeout_s: float = 0.5,
    ) -> None:
        if protocol not in (1.0, 2.0):
            raise InputError(f"protocol must be 1.0 or 2.0, got {protocol!r}")
        self.protocol = float(protocol)
        rules = protocol_for(self.protocol)
        self.servos: tuple[ServoSpec, ...] = one_bus(
            [as_spec(s) for s in servos], self.protocol, rules.max_id
        )
        self.ids: tuple[int, ...] = tuple(s.servo_id for s in self.servos)
        if not isinstance(retries, int) or retries < 0:
            raise InputError(f"retries must be an integer >= 0, got {retries!r}")
        return_delay_us = return_delay_option(return_delay_us)
        watchdog_ms = watchdog.period_option(watchdog_ms, rules)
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
        self.link = Link(
            rules,
            {s.servo_id: s.servo_model for s in self.servos},
            None if isinstance(port, str) else port,
            port_name=self.port_name,
            baudrate=baudrate,
            retries=retries,
            return_delay_us=return_delay_us,
        )
        """The transactions on the port (:class:`~.link.Link`)."""
        self._port_given = not isinstance(port, str)
        self._clock = clock
        self.report: ConnectReport | None = None
        self.fast = rules.has_fast_sync_read and fast_sync_read is True  # None: decided at connect
        self._armed = False
        self._saved_latency: float | None = None
        self._rearm_ms = 0.75 * watchdog_ms
        self._lo = [s.tick_range[0] for s in self.servos]
        self._hi = [s.tick_range[1] for s in self.servos]
        self._streams: Streams | None = None
        self._build_streams()

    # -- lifecycle ----------------------------------------------------------------------------

    @property
    def port(self) -> Any:
        """The open port object (None before :meth:`open` / after :meth:`close`)."""
        return self.link.port

    @property
    def stats(self) -> BusStats:
        """Counters since connect (timeouts, corrupt replies, retries, watchdog re-arms)."""
        return self.link.stats

    @property
    def clock(self) -> Clock:
        """The clock used for waits: the injected one, the port's, or the monotonic clock."""
        if self._clock is None:
            self._clock = getattr(self.link.port, "clock", None) or MonotonicClock()
        return self._clock

    def open(self) -> None:
        """Open the port (if named, or given but not open) and set the latency timer; no traffic.

        The SDK's ``LATENCY_TIMER`` is a process-wide global: it is set here and restored to
        its previous value by :meth:`close`.
        """
        link = self.link
        if self._saved_latency is None:
            self._saved_latency = sdk_port_handler.LATENCY_TIMER
        if link.port is None and self._port_given:
            raise BusError(f"port {self.port_name!r} was closed; make a new DynamixelBus")
        if link.port is None:
            link.port = open_port(self.port_name, self.baudrate, latency_ms=self.latency_ms)
        else:
            set_latency_timer(self.latency_ms)
            if not link.port.is_open and not link.port.setBaudRate(self.baudrate):
                raise BusError(f"port {self.port_name!r}: baud rate {self.baudrate!r} refused")
        link.wait = getattr(link.port, "wait_readable", None)

    def connect(self, *, torque: bool | None = True) -> ConnectReport:
        """Open, find and check every servo, configure it, and switch torque on.

        ``torque=None`` leaves each servo's torque as it was found (recorded in the report's
        ``torque_found``; a servo whose EEPROM had to be written is switched back on if it was
        on); ``False`` leaves every servo with torque off.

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
        with self.link.lock:
            self.open()
            report = find_servos(self.link, self.servos, self.connect_timeout_s)
            report.torque_found = {
                sid: bool(self.read(sid, "torque_enable", alert_ok=True)) for sid in self.ids
            }
            configure(self.link, self.servos, self.return_delay_us, report)
            self.fast = choose_fast_sync_read(
                self.link, self.servos, report, self.fast_sync_read_option
            )
            report.fast_sync_read = self.fast
            self._build_streams()
            if torque is None:
                found_on = [sid for sid, on in report.torque_found.items() if on]
                self.torque(True, ids=[sid for sid in found_on if sid in report.written])
            elif torque:
                self.torque(True)
            else:
                self.torque(False)
            self.report = report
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
        port, self.link.port = self.link.port, None
        self._armed = False
        if self._saved_latency is not None:
            sdk_port_handler.LATENCY_TIMER = self._saved_latency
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
        link, streams = self.link, self._streams
        if streams is None:
            raise InputError("no servos are configured on this bus")
        with link.lock:
            pkt = streams.goals.build(values)
            port = link.require_port()
            self._rearm_after_silence(port)
            link.send(pkt, "Sync Write of goal positions", port)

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
        return np.array(self.read_position_list(), dtype=np.int64)

    def read_position_list(self) -> list[int]:
        """:meth:`read_positions` as a list of ints (the live loop's cycle: no array)."""
        streams = self._streams
        if streams is None:
            raise InputError("no servos are configured on this bus")
        with self.link.lock:
            if self._armed:
                self._rearm_after_silence(self.link.require_port())
            values, _ = streams.positions.read("read Present Position", alert_ok=False)
        return list(values)

    def _rearm_after_silence(self, port: Any) -> None:
        """Inside :meth:`streaming`: after a silence longer than 3/4 of the watchdog period
        (the host was descheduled between two packets, e.g. after a Sync Write), re-arm the
        Bus Watchdog before the next packet; that also clears a trip, which would otherwise
        make the servos ignore every later goal."""
        if self._armed and port.getCurrentTime() - self.link.last_tx_ms > self._rearm_ms:
            self._arm_watchdog()
            self.link.stats.watchdog_rearms += 1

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
            with self.link.lock:  # inside the try: an interrupt while arming still disarms
                self._arm_watchdog()
                self._armed = True
            yield self
            ok = True
        finally:
            self._armed = False
            try:
                watchdog.disarm(self.link, self.ids)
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
        if self._streams is None:
            return {}
        return read_health(self.link, self.servos, self._streams)

    def stop(self) -> dict[int, GimbalError]:
        """Hold every servo where it is: write its Present Position as its Goal Position.

        Best effort, never raises a :class:`GimbalError`: returns ``{servo ID: error}`` for the
        servos it could not hold (empty when all are held). Those keep their last goal.
        """
        failed: dict[int, GimbalError] = {}
        link = self.link
        with link.lock:
            if link.port is None:
                return {sid: BusError("port is closed") for sid in self.ids}
            held: dict[int, int] = {}
            try:
                values, _ = self._require_streams().positions.read(
                    "read Present Position", alert_ok=True, isolate=False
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
                    goal = self.servos[0].servo_model.item("goal_position")
                    writer = link.protocol.goal_writer(goal, list(held))
                    pkt = writer.build(list(held.values()))
                    link.send(pkt, "Sync Write of goal positions", link.require_port())
                except GimbalError as exc:
                    failed.update(dict.fromkeys(held, exc))
        for sid, err in failed.items():
            log.error("stop: servo ID %d not held: %s", sid, err)
        return failed

    def torque(self, on: bool, *, ids: Iterable[int] | None = None) -> None:
        """Switch torque on or off on every servo (or only on the servo IDs ``ids``).

        Switching on first writes Present Position as Goal Position, so no servo jumps;
        :class:`LimitError` if a present position is outside its servo's tick range.
        Switching off is tried on every servo, and the first error is raised after: one servo
        in alarm (or silent) never leaves the others' torque on.
        """
        chosen = set(self.ids if ids is None else ids)
        servos = [spec for spec in self.servos if spec.servo_id in chosen]
        with self.link.lock:
            if on:
                for spec in servos:
                    present = self.read(spec.servo_id, "present_position")
                    lo, hi = spec.tick_range
                    if not lo <= present <= hi:
                        raise LimitError(
                            f"servo ID {spec.servo_id}: present position tick {present} is "
                            f"outside the configured range [{lo}, {hi}]; move it into range "
                            "with torque off before enabling torque"
                        )
                    self.write(spec.servo_id, "goal_position", present)
                for spec in servos:
                    self.write(spec.servo_id, "torque_enable", 1)
                return
            first: GimbalError | None = None
            for spec in servos:
                try:
                    self.write(spec.servo_id, "torque_enable", 0)
                except GimbalError as exc:
                    first = first or exc
            if first is not None:
                raise first

    def torque_enabled(self) -> dict[int, bool]:
        """Servo ID -> whether its torque is on (one Read of Torque Enable per servo)."""
        with self.link.lock:
            return {sid: bool(self.read(sid, "torque_enable", alert_ok=True)) for sid in self.ids}

    # -- discovery and maintenance -------------------------------------------------------------

    def ping(self, servo_id: int, *, alert_ok: bool = False) -> ServoInfo:
        """Ping one servo; its model number and firmware version.

        Raises BusTimeoutError (naming the ID, baud rate and protocol) if it does not answer.
        """
        with self.link.lock:
            self.link.require_port()
            return discovery.ping(self.link, servo_id, retries=None, alert_ok=alert_ok)

    def scan(self, ids: Iterable[int] | None = None) -> list[ServoInfo]:
        """Find the servos on the bus: broadcast Ping (2.0), else a Ping of each ID.

        Parameters
        ----------
        ids : iterable of int, optional
            IDs to try one by one; default every ID (broadcast Ping on Protocol 2.0, which waits
            its whole window, ~0.8 s at 1 Mbps).
        """
        return discovery.scan(self.link, ids)

    def reboot(self, servo_id: int, *, timeout_s: float = 2.0) -> ServoInfo:
        """Reboot one servo (Protocol 2.0), which clears a latched hardware error.

        Waits (up to ``timeout_s``, s) until it answers a Ping again, pausing 50 ms on
        :attr:`clock` between tries, then re-applies its RAM settings
        (profile, watchdog disarmed). Torque is off afterwards: call :meth:`torque`.
        """
        link = self.link
        if not link.protocol.has_reboot:
            raise BusError(f"Reboot is not available in Protocol {self.protocol}")
        with link.lock:
            link.require_port()
            link.transact(servo_id, "reboot", link.packet_handler.reboot, alert_ok=True, retries=0)
            info = discovery.wait_after_reboot(link, servo_id, timeout_s, self.clock)
            for spec in self.servos:
                if spec.servo_id == servo_id:
                    configure_ram(link, spec)
            return info

    # -- single items -------------------------------------------------------------------------

    def read(self, servo_id: int, item: str, *, alert_ok: bool = False) -> int:
        """Read control-table ``item`` (e.g. ``"present_temperature"``) of one servo, signed."""
        return self.link.read_item(servo_id, item, alert_ok=alert_ok)

    def write(self, servo_id: int, item: str, value: int, *, alert_ok: bool = False) -> None:
        """Write ``value`` to control-table ``item`` of one servo and check its status reply."""
        self.link.write_item(servo_id, item, value, alert_ok=alert_ok)

    # -- internals ----------------------------------------------------------------------------

    def _build_streams(self) -> None:
        if self.servos:
            self._streams = Streams(self.link, self.servos[0].servo_model, self.ids, fast=self.fast)

    def _require_streams(self) -> Streams:
        if self._streams is None:
            raise InputError("no servos are configured on this bus")
        return self._streams

    def _arm_watchdog(self) -> None:
        watchdog.arm(self.link, self.ids, self.watchdog_ms)
        self._rearm_ms = 0.75 * self.watchdog_ms
