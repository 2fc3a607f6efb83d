"""From the box to a working gimbal: the ``doctor``, servo ``setup`` and ``calibrate`` steps,
as functions over a gimbal's :class:`~gimbalctl.settings.Settings` and its port. The work is
done in the dynamixel wing (:mod:`~gimbalctl.dynamixel.doctor`,
:mod:`~gimbalctl.dynamixel.setup`, :mod:`~gimbalctl.dynamixel.calibration`); each step opens
the port itself, so none runs while the gimbal is connected (``Gimbal`` checks that).

Owns :func:`doctor`, :func:`servo_setup` and :func:`calibrator`. Imports the settings, the
clock and the dynamixel wing's bring-up modules.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gimbalctl.clock import Clock
from gimbalctl.dynamixel.calibration import Calibrator
from gimbalctl.dynamixel.doctor import DoctorReport, HostFacts, run_doctor
from gimbalctl.dynamixel.setup import PortSource, ServoSetup
from gimbalctl.settings import Settings

__all__ = ["calibrator", "doctor", "servo_setup"]


def doctor(
    settings: Settings,
    port: PortSource,
    *,
    sysfs: str | Path | None = None,
    proc: str | Path | None = None,
) -> DoctorReport:
    """Check the host and the bus without writing anything (``port``: its name, or a callable
    making a new port object). ``sysfs`` / ``proc``: where the OS facts are read (default
    ``/sys``, ``/proc``)."""
    bus = settings.bus
    host = HostFacts(
        sysfs=Path(sysfs) if sysfs is not None else Path("/sys"),
        proc=Path(proc) if proc is not None else Path("/proc"),
    )
    return run_doctor(
        port,
        bus.port,
        list(settings.servos),
        baudrate=bus.baudrate,
        protocol=bus.protocol,
        latency_ms=bus.latency_ms,
        return_delay_us=bus.return_delay_us,
        rate_hz=settings.loop.rate_hz,
        host=host,
    )


def servo_setup(settings: Settings, port: PortSource) -> ServoSetup:
    """Scans and ID / baud-rate assignment on ``port`` (servos connected one at a time; see
    :class:`~gimbalctl.dynamixel.setup.ServoSetup`)."""
    return ServoSetup(port, latency_ms=settings.bus.latency_ms, line_rate=settings.bus.baudrate)


def calibrator(settings: Settings, port: str | Any, clock: Clock | None) -> Calibrator:
    """Zero-tick and direction measurements on the configured servos, torque off, on ``port``
    (a name or a port object; see :class:`~gimbalctl.dynamixel.calibration.Calibrator`)."""
    bus = settings.bus
    return Calibrator(
        port,
        list(settings.unlimited_servos),
        baudrate=bus.baudrate,
        protocol=bus.protocol,
        latency_ms=bus.latency_ms,
        clock=clock,
        limits={s.servo_id: s.tick_range for s in settings.servos if not s.multi_turn},
    )
