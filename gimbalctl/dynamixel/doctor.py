"""``gimbalctl doctor``: is this machine and this bus ready to run the gimbal? Every check is a
pass/fail line with the fix (:class:`~.doctor_host.Check`).

Host (:mod:`.doctor_host`): the port exists, this user may read and write it, no other process
holds it, the USB adapter's latency timer. Bus (here): the configured servos answer at the
configured baud rate and protocol (else where they were found); per servo its model and
firmware, Return Delay Time, present position inside the configured range, position limits (or
Extended Position Mode) vs the config, input voltage within the model's range, temperature,
Hardware Error Status; then the measured round trip of one Sync Read and the highest control
rate it allows. Nothing is written: no torque, no EEPROM. An item that differs from the config
but that every connect writes (Return Delay Time, position limits, Operating Mode) passes as
"set at connect": nothing needs doing, and a FAIL always means something does.

Owns :class:`DoctorReport`, :func:`run_doctor` and the models' operating voltage ranges.
Imports the bus, setup and host checks of this wing; must not import formats, planning, the
CLI or the simulator (a simulated port comes in as a factory).
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from gimbalctl.dynamixel.bus import DynamixelBus, ServoSpec
from gimbalctl.dynamixel.doctor_host import Check, HostFacts, host_checks, is_device
from gimbalctl.dynamixel.models import OPERATING_MODE_EXTENDED_POSITION, RETURN_DELAY_UNIT_US
from gimbalctl.dynamixel.setup import SCAN_BAUDRATES, PortSource, ServoSetup
from gimbalctl.errors import BusError, GimbalError, ServoAlarmError

__all__ = ["OPERATING_VOLTAGE", "Check", "DoctorReport", "HostFacts", "run_doctor"]

# Operating voltage, V (e-Manual specification tables)
OPERATING_VOLTAGE = {"XM430-W350": (10.0, 14.8), "XL430-W250": (6.5, 12.0), "AX-12A": (9.0, 12.0)}
TEMPERATURE_MARGIN_C = 10  # a servo this close to its Temperature Limit fails the check
SYNC_READS = 20  # Sync Reads timed for the round trip


@dataclass
class DoctorReport:
    """Every check in order; ``ok`` when all passed."""

    checks: list[Check] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Whether every check passed."""
        return all(c.ok for c in self.checks)

    def lines(self) -> list[str]:
        """One line per check (a failed one with its fix), for a terminal."""
        return [c.line() for c in self.checks]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: ``{"ok": bool, "checks": [...]}``."""
        return {"ok": self.ok, "checks": [c.as_dict() for c in self.checks]}


def run_doctor(
    port: PortSource,
    port_name: str,
    servos: Sequence[ServoSpec],
    *,
    baudrate: int,
    protocol: float,
    latency_ms: float,
    return_delay_us: int | None,
    rate_hz: float,
    host: HostFacts | None = None,
) -> DoctorReport:
    """Run every check.

    Parameters
    ----------
    port : str or callable
        The port to open (see :data:`~.setup.PortSource`).
    port_name : str
        Its name for the host checks (a device path, ``sim`` or a URL).
    servos : sequence of ServoSpec
        The configured servos (IDs, models, tick ranges, multi-turn).
    baudrate, protocol : int, float
        The configured bus (bps; 1.0 or 2.0).
    latency_ms : float
        The configured latency timer, ms.
    return_delay_us : int or None
        The configured Return Delay Time, µs.
    rate_hz : float
        The configured control rate, Hz.
    host : HostFacts or None
        Where the OS facts come from (default the real ones).
    """
    report = DoctorReport(host_checks(port_name, latency_ms, host))
    if is_device(port_name) and not report.ok:
        return report  # no bus checks through a port that cannot be opened
    setup = ServoSetup(port, latency_ms=latency_ms, line_rate=baudrate)
    try:
        with setup.session(baudrate, protocol, servos) as bus:
            present = _found_check(report, bus, servos, baudrate, protocol)
    except BusError as exc:
        report.checks.append(Check("port opens", False, str(exc), "see the port checks above"))
        return report
    missing = [s for s in servos if s.servo_id not in present]
    if missing:
        _where_else(report, setup, missing, baudrate, protocol)
    found = [s for s in servos if s.servo_id in present]
    if not found:
        return report
    with setup.session(baudrate, protocol, found) as bus:
        for spec in found:
            _servo_checks(report, bus, spec, present[spec.servo_id], return_delay_us)
        _health_checks(report, bus, found)
        _timing_check(report, bus, found, baudrate, rate_hz)
    return report


def _found_check(
    report: DoctorReport,
    bus: DynamixelBus,
    servos: Sequence[ServoSpec],
    baudrate: int,
    protocol: float,
) -> dict[int, tuple[str, int]]:
    present: dict[int, tuple[str, int]] = {}
    for spec in servos:
        try:
            info = bus.ping(spec.servo_id, alert_ok=True)
        except GimbalError:
            continue
        present[spec.servo_id] = (info.model_name, info.firmware)
    ids = [s.servo_id for s in servos]
    absent = [i for i in ids if i not in present]
    where = f"{baudrate} bps, Protocol {protocol}"
    if not absent:
        report.checks.append(Check("servos found", True, f"IDs {ids} answer at {where}"))
    else:
        report.checks.append(
            Check(
                "servos found",
                False,
                f"ID {', '.join(map(str, absent))} do not answer at {where}",
                "check power and wiring; new servos are ID 1 at 57600 bps: run `gimbalctl "
                "setup` (see below where they answer)",
            )
        )
    return present


def _where_else(
    report: DoctorReport,
    setup: ServoSetup,
    missing: Sequence[ServoSpec],
    baudrate: int,
    protocol: float,
) -> None:
    ids = [s.servo_id for s in missing]
    other = 1.0 if protocol == 2.0 else 2.0
    if setup.fixed_rate is not None:
        report.checks.append(
            Check(
                "servos elsewhere",
                False,
                f"not searched: a TCP link runs at the far end's rate ({baudrate} bps), so no "
                "other rate can be tried from here",
                "check what the far end serves (for `gimbalctl sim --tcp`: its config), or "
                "search over a pty or serial adapter with `gimbalctl setup --scan`",
            )
        )
        return
    try:
        found = setup.scan(
            [b for b in SCAN_BAUDRATES if b != baudrate],
            (protocol,),
            ids=None if protocol == 2.0 else ids,
        )
        found += setup.scan(SCAN_BAUDRATES, (other,), ids=None if other == 2.0 else ids)
    except GimbalError as exc:
        report.checks.append(
            Check("servos elsewhere", False, str(exc), "connect one servo at a time to set up")
        )
        return
    if not found:
        report.checks.append(
            Check(
                "servos elsewhere",
                False,
                "no servo answers at any other baud rate or protocol either",
                "check the servos' power (12 V supply on, LED blinks at power-on) and the cable",
            )
        )
        return
    listing = "; ".join(f.describe() for f in found)
    report.checks.append(
        Check(
            "servos elsewhere",
            False,
            f"found {listing}",
            f"run `gimbalctl setup` to give them their IDs and {baudrate} bps, or set "
            "[bus].baudrate / [bus].protocol to where they are",
        )
    )


def _servo_checks(
    report: DoctorReport,
    bus: DynamixelBus,
    spec: ServoSpec,
    identity: tuple[str, int],
    return_delay_us: int | None,
) -> None:
    sid, model = spec.servo_id, spec.servo_model
    name, firmware = identity
    add = report.checks.append
    if name == model.name:
        add(Check(f"ID {sid} model", True, f"{name}, firmware {firmware}"))
    else:
        add(
            Check(
                f"ID {sid} model",
                False,
                f"{name} (firmware {firmware}), configured {model.name}",
                f'set model = "{name}" in the [[joint]] with id = {sid}, or connect the right '
                "servo",
            )
        )
        return
    fast = model.fast_sync_read_firmware
    if fast is not None and firmware < fast:
        add(
            Check(
                f"ID {sid} firmware",
                False,
                f"v{firmware} has no Fast Sync Read (v{fast}+): each cycle takes one reply per "
                "servo",
                "update the firmware with Dynamixel Wizard 2.0 (Firmware Update)",
            )
        )
    us = bus.read(sid, "return_delay_time", alert_ok=True) * RETURN_DELAY_UNIT_US
    if return_delay_us is None or us == return_delay_us:
        add(Check(f"ID {sid} Return Delay Time", True, f"{us} µs"))
    else:
        add(
            Check(
                f"ID {sid} Return Delay Time",
                True,
                f"{us} µs; the next connect writes the configured {return_delay_us} µs",
                at_connect=True,
            )
        )
    if spec.multi_turn:
        mode = bus.read(sid, "operating_mode", alert_ok=True)
        ok = mode == OPERATING_MODE_EXTENDED_POSITION
        add(
            Check(
                f"ID {sid} operating mode",
                True,
                f"{mode} ({'Extended Position, multi-turn' if ok else 'not multi-turn'}) for "
                "a continuous joint" + ("" if ok else "; the next connect sets 4"),
                at_connect=not ok,
            )
        )
    else:
        _position_checks(report, bus, spec)


def _position_checks(report: DoctorReport, bus: DynamixelBus, spec: ServoSpec) -> None:
    sid, model = spec.servo_id, spec.servo_model
    add = report.checks.append
    want = spec.tick_range
    present = bus.read(sid, "present_position", alert_ok=True)
    inside = want[0] <= present <= want[1]
    add(
        Check(
            f"ID {sid} position",
            inside,
            f"tick {present}, config range [{want[0]}, {want[1]}]",
            ""
            if inside
            else "torque on would be refused: with torque off, turn the joint by hand into its "
            "range, or run `gimbalctl calibrate` if zero_tick is wrong",
        )
    )
    if model.has("max_position_limit"):
        lo = bus.read(sid, "min_position_limit", alert_ok=True)
        hi = bus.read(sid, "max_position_limit", alert_ok=True)
        same = (lo, hi) == want
        add(
            Check(
                f"ID {sid} position limits",
                True,
                f"EEPROM [{lo}, {hi}] ticks, config [{want[0]}, {want[1]}]"
                + ("" if same else "; the next connect writes the config's"),
                at_connect=not same,
            )
        )


def _health_checks(report: DoctorReport, bus: DynamixelBus, found: Sequence[ServoSpec]) -> None:
    health = bus.read_health()
    for spec in found:
        sid, model = spec.servo_id, spec.servo_model
        h = health[sid]
        lo, hi = OPERATING_VOLTAGE.get(model.name, (0.0, float("inf")))
        report.checks.append(
            Check(
                f"ID {sid} input voltage",
                lo <= h.voltage_v <= hi,
                f"{h.voltage_v:.1f} V ({model.name}: {lo:g}-{hi:g} V)",
                ""
                if lo <= h.voltage_v <= hi
                else f"use a supply within {lo:g}-{hi:g} V that "
                "holds up under the servos' stall current",
            )
        )
        limit = bus.read(sid, "temperature_limit", alert_ok=True)
        hot = h.temperature_c >= limit - TEMPERATURE_MARGIN_C
        report.checks.append(
            Check(
                f"ID {sid} temperature",
                not hot,
                f"{h.temperature_c:.0f} °C (limit {limit} °C)",
                "let it cool with torque off; lower the load or the duty cycle" if hot else "",
            )
        )
        names = ", ".join(h.errors)
        report.checks.append(
            Check(
                f"ID {sid} Hardware Error Status",
                not h.hardware_error,
                f"0x{h.hardware_error:02X}" + (f" ({names})" if names else " (none)"),
                "fix the cause (supply, load, temperature), then reboot the servo (power-cycle"
                " it): torque stays off until then"
                if h.hardware_error
                else "",
            )
        )


def _timing_check(
    report: DoctorReport,
    bus: DynamixelBus,
    found: Sequence[ServoSpec],
    baudrate: int,
    rate_hz: float,
) -> None:
    port = bus.port
    times = []
    for _ in range(SYNC_READS):
        t0 = port.getCurrentTime()
        try:
            bus.read_positions()
        except ServoAlarmError:
            pass  # the replies came (with the alert bit, reported above): the time counts
        except GimbalError as exc:
            report.checks.append(
                Check("Sync Read round trip", False, str(exc), "see the servo checks above")
            )
            return
        times.append(port.getCurrentTime() - t0)
    rtt_ms = statistics.median(times)
    # the goal Sync Write of the same cycle: 14 bytes + 5 per servo at 10 bits per byte
    write_ms = (14 + 5 * len(found)) * 10.0 / baudrate * 1000.0
    cycle_ms = rtt_ms + write_ms
    best_hz = 1000.0 / cycle_ms if cycle_ms > 0 else float("inf")
    ok = best_hz >= rate_hz
    report.checks.append(
        Check(
            "Sync Read round trip",
            ok,
            f"{rtt_ms:.2f} ms median of {SYNC_READS} for {len(found)} servos (spread "
            f"{min(times):.2f}-{max(times):.2f} ms): up to {best_hz:.0f} Hz with the goal "
            f"Sync Write; configured {rate_hz:g} Hz",
            ""
            if ok
            else f"set the latency timer to 1 ms, Return Delay Time 0, a higher baud rate, or "
            f"[control].rate_hz <= {int(best_hz)}",
        )
    )
