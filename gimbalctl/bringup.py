"""From the box to a working gimbal: the ``doctor``, servo ``setup`` and ``calibrate`` steps of
a configured gimbal, as a mixin of :class:`gimbalctl.gimbal.Gimbal` (they open its port
themselves, so none runs while the gimbal is connected). The work is done in the dynamixel
wing (:mod:`~gimbalctl.dynamixel.doctor`, :mod:`~gimbalctl.dynamixel.setup`,
:mod:`~gimbalctl.dynamixel.calibration`); this module hands it the gimbal's port, servos and
bus settings."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gimbalctl.clock import Clock
from gimbalctl.dynamixel.bus import DynamixelBus, ServoSpec
from gimbalctl.dynamixel.calibration import Calibrator
from gimbalctl.dynamixel.doctor import HostFacts, run_doctor
from gimbalctl.dynamixel.setup import ServoSetup
from gimbalctl.errors import InputError
from gimbalctl.formats.config import GimbalConfig

__all__ = ["BringUp"]


class BringUp:
    """The bring-up steps; the :class:`~gimbalctl.gimbal.Gimbal` provides the attributes."""

    config: GimbalConfig
    simulator: Any
    _bus: DynamixelBus | None
    _clock: Clock | None

    def _port(self) -> Any:
        raise NotImplementedError  # provided by Gimbal

    def _servo_specs(self) -> list[ServoSpec]:
        raise NotImplementedError  # provided by Gimbal

    def doctor(self, *, sysfs: str | Path | None = None, proc: str | Path | None = None) -> Any:
        """Check the host and the bus without writing anything -> a
        :class:`~gimbalctl.dynamixel.doctor.DoctorReport` (``.ok``, ``.lines()``,
        ``.as_dict()``). ``sysfs`` / ``proc``: where the OS facts are read (default ``/sys``,
        ``/proc``). Not while connected (it opens the port itself)."""
        if self._bus is not None:
            raise InputError("doctor: close the gimbal first (doctor opens the port itself)")
        bus_cfg, control = self.config.bus, self.config.control
        host = HostFacts(
            sysfs=Path(sysfs) if sysfs is not None else Path("/sys"),
            proc=Path(proc) if proc is not None else Path("/proc"),
        )
        source: Any = self._port if self.simulator is not None else bus_cfg.port
        return run_doctor(
            source,
            bus_cfg.port,
            self._servo_specs(),
            baudrate=bus_cfg.baudrate,
            protocol=bus_cfg.protocol,
            latency_ms=bus_cfg.latency_timer_ms,
            return_delay_us=round(control.return_delay_s * 1e6),
            rate_hz=control.rate_hz,
            host=host,
        )

    def servo_setup(self) -> ServoSetup:
        """Scans and ID / baud-rate assignment on this gimbal's port (servos connected one at
        a time; see :class:`~gimbalctl.dynamixel.setup.ServoSetup`). Not while connected."""
        if self._bus is not None:
            raise InputError("setup: close the gimbal first (setup opens the port itself)")
        source: Any = self._port if self.simulator is not None else self.config.bus.port
        return ServoSetup(source, latency_ms=self.config.bus.latency_timer_ms)

    def calibrator(self) -> Calibrator:
        """Zero-tick and direction measurements on the configured servos, torque off (a
        context manager; see :class:`~gimbalctl.dynamixel.calibration.Calibrator`)."""
        if self._bus is not None:
            raise InputError("calibrate: close the gimbal first (it opens the port itself)")
        bus_cfg = self.config.bus
        specs = [
            ServoSpec(j.servo_id, j.model, multi_turn=j.continuous) for j in self.config.joints
        ]
        return Calibrator(
            self._port(),
            specs,
            baudrate=bus_cfg.baudrate,
            protocol=bus_cfg.protocol,
            latency_ms=bus_cfg.latency_timer_ms,
            clock=self._clock,
        )
