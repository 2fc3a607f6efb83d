"""Everything a connected gimbal runs on, built once from its validated config.

:class:`Settings` holds the bus settings (for the driver, doctor, setup and calibrate), the
loop settings (for the control cycle), the servo specs (IDs, models, tick ranges), the
kinematic geometry and the servo map. ``Gimbal``, the bring-up steps and the bridges read
them from here; nobody unpacks the config field by field again.

Owns :class:`Settings`. Imports the config and its geometry, the driver's settings and servo
specs, the loop settings and the servo map.
"""

from __future__ import annotations

from dataclasses import dataclass

from gimbalctl.control.settings import LoopSettings
from gimbalctl.dynamixel.servos import ServoSpec
from gimbalctl.dynamixel.settings import BusSettings
from gimbalctl.formats.config import GimbalConfig
from gimbalctl.formats.geometry import geometry_from_config
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.servo_map import ServoMap

__all__ = ["Settings"]


@dataclass(frozen=True)
class Settings:
    """A gimbal's settings: ``config`` (the validated file), ``bus``, ``loop``, ``servos``
    (in joint order, with the tick ranges of the joints' angle ranges), ``geometry`` and
    ``servo_map``."""

    config: GimbalConfig
    bus: BusSettings
    loop: LoopSettings
    servos: tuple[ServoSpec, ...]
    geometry: GimbalGeometry
    servo_map: ServoMap

    @classmethod
    def from_config(cls, config: GimbalConfig) -> Settings:
        """Build every setting of ``config`` (ConfigError from the geometry's home check)."""
        bus_cfg, control = config.bus, config.control
        protocol2 = bus_cfg.protocol == 2.0
        bus = BusSettings(
            port=bus_cfg.port,
            baudrate=bus_cfg.baudrate,
            protocol=bus_cfg.protocol,
            latency_ms=bus_cfg.latency_timer_ms,
            retries=bus_cfg.retries,
            return_delay_us=round(control.return_delay_s * 1e6),
            watchdog_ms=round(control.watchdog_s * 1000) if protocol2 else 0,
        )
        loop = LoopSettings(
            rate_hz=control.rate_hz,
            status_rate_hz=control.status_rate_hz,
            tolerance=control.position_tolerance,
            settle_timeout_s=control.settle_timeout_s,
            max_camera_speed=control.max_camera_speed,
        )
        servo_map = ServoMap.from_joints(config.joints)
        servos = tuple(
            ServoSpec(j.servo_id, j.model, int(lo), int(hi), multi_turn=j.continuous)
            for j, lo, hi in zip(config.joints, servo_map.tick_min, servo_map.tick_max, strict=True)
        )
        return cls(config, bus, loop, servos, geometry_from_config(config), servo_map)

    @property
    def unlimited_servos(self) -> tuple[ServoSpec, ...]:
        """The servos without tick ranges (calibration measures where they are)."""
        return tuple(
            ServoSpec(j.servo_id, j.model, multi_turn=j.continuous) for j in self.config.joints
        )
