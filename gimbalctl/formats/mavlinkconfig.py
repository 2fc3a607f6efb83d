"""The ``[mavlink]`` section of a gimbal config: how the MAVLink gimbal device presents itself.

Keys (all optional)::

    [mavlink]
    system_id = 1                 # the vehicle's system id (1..255)
    component_id = 154            # MAV_COMP_ID_GIMBAL (1..255)
    status_rate_hz = 20           # GIMBAL_DEVICE_ATTITUDE_STATUS rate, Hz (0.1..200)
    accept_system_ids = [1]       # who may command the gimbal (default: system_id; with
                                  # manager = true also 245 and 255, MAVSDK's and QGC's)
    retract_ypr_deg = [0, 90, 0]  # the RETRACT pose, yaw/pitch/roll deg like home_ypr_deg
    signing_key_file = "gimbal.key"   # MAVLink 2 signing: 32 bytes, or 64 hex digits
    signing_state_file = "gimbal.key.timestamps"  # where signing timestamps persist
                                  # (default: the key file's name + ".timestamps")
    rate_timeout_s = 0.2          # dead-man of a GIMBAL_DEVICE_SET_ATTITUDE rate, s
                                  # (default: live control's, 0.2 s)
    stream_rate_timeout_s = 2.0   # dead-man of a GIMBAL_MANAGER_SET_ATTITUDE/_PITCHYAW rate, s
    command_rate_timeout_s = 60   # longest turn of a one-shot MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
                                  # rate, s (it also ends when its sender is silent for 3 s)
    attitude_timeout_s = 1.0      # AUTOPILOT_STATE_FOR_GIMBAL_DEVICE older than this is stale, s
    manager = false               # also act as its own gimbal manager (no autopilot present)

Angles in the file are degrees in gimbalctl's convention (REP 103: positive pitch looks down);
:class:`MavlinkConfig` holds radians and seconds. A relative ``signing_key_file`` is read
relative to the config file's folder. Every error is a :class:`~gimbalctl.errors.ConfigError`
naming the file and the key.

Owns :class:`MavlinkConfig` and :func:`mavlink_config`. Imports the TOML reader, the config
type and the error tree; must not import the MAVLink wing (it imports this module).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from gimbalctl.formats.config import GimbalConfig
from gimbalctl.formats.tomlreader import TableReader

__all__ = ["GROUND_STATION_IDS", "SIGNING_KEY_BYTES", "MavlinkConfig", "mavlink_config"]

SIGNING_KEY_BYTES = 32


@dataclass(frozen=True)
class MavlinkConfig:
    """The MAVLink device's settings.

    Attributes: ``system_id``, ``component_id``; ``status_rate_hz`` (Hz);
    ``accept_system_ids`` (the systems whose messages are obeyed); ``retract`` ((yaw, pitch,
    roll) rad, intrinsic ZYX, or None when no retract pose is configured); ``signing_key``
    (32 bytes or None); ``rate_timeout_s`` (s, None: live control's own dead-man time);
    ``attitude_timeout_s`` (s); ``manager`` (also answer as the gimbal's own manager);
    ``source`` (the config file, for messages); ``signing_state_file`` (the file the signing
    timestamps persist in, or None without signing); ``stream_rate_timeout_s`` and
    ``command_rate_timeout_s`` (s, see :mod:`gimbalctl.mavlink.rates`).
    """

    system_id: int = 1
    component_id: int = 154
    status_rate_hz: float = 20.0
    accept_system_ids: tuple[int, ...] = (1,)
    retract: tuple[float, float, float] | None = None
    signing_key: bytes | None = None
    rate_timeout_s: float | None = None
    attitude_timeout_s: float = 1.0
    manager: bool = False
    source: str = "<config>"
    signing_state_file: Path | None = None
    stream_rate_timeout_s: float = 2.0
    command_rate_timeout_s: float = 60.0


def mavlink_config(config: GimbalConfig) -> MavlinkConfig:
    """Validate the ``[mavlink]`` section of ``config`` (defaults when the section is absent)."""
    raw = config.raw.get("mavlink", {})
    t = TableReader(raw, config.source, "mavlink")
    system_id = t.integer("system_id", 1, low=1, high=255)
    component_id = t.integer("component_id", 154, low=1, high=255)
    status_rate = t.number("status_rate_hz", 20, low=0.1, high=200)
    manager = t.boolean("manager", False)
    accept = _system_ids(t, raw.get("accept_system_ids"), system_id, manager)
    retract = None
    if t.has("retract_ypr_deg"):
        ypr = t.numbers("retract_ypr_deg", 3)
        retract = (math.radians(ypr[0]), math.radians(ypr[1]), math.radians(ypr[2]))
    key, state = None, None
    folder = Path(config.source).parent
    if t.has("signing_key_file"):
        name = t.string("signing_key_file")
        key = _signing_key(t, name, folder)
        state_name = t.string("signing_state_file", name + ".timestamps")
        state = Path(state_name) if Path(state_name).is_absolute() else folder / state_name
    elif t.has("signing_state_file"):
        raise t.error("signing_state_file", "needs signing_key_file (signing is off)")
    settings = MavlinkConfig(
        system_id=system_id,
        component_id=component_id,
        status_rate_hz=status_rate,
        accept_system_ids=accept,
        retract=retract,
        signing_key=key,
        rate_timeout_s=(
            t.number("rate_timeout_s", positive=True, high=10) if t.has("rate_timeout_s") else None
        ),
        attitude_timeout_s=t.number("attitude_timeout_s", 1.0, positive=True, high=60),
        manager=manager,
        source=config.source,
        signing_state_file=state,
        stream_rate_timeout_s=t.number("stream_rate_timeout_s", 2.0, positive=True, high=10),
        command_rate_timeout_s=t.number("command_rate_timeout_s", 60, positive=True, high=3600),
    )
    t.finish()
    return settings


GROUND_STATION_IDS = (245, 255)  # MAVSDK's default ground-station system id, QGC's/MAVProxy's


def _system_ids(t: TableReader, value: object, own: int, manager: bool) -> tuple[int, ...]:
    t.skip("accept_system_ids")
    if value is None:
        return tuple(dict.fromkeys((own, *GROUND_STATION_IDS))) if manager else (own,)
    if not isinstance(value, list) or not value:
        raise t.error("accept_system_ids", f"expected a non-empty array of ids, got {value!r}")
    for item in value:
        if isinstance(item, bool) or not isinstance(item, int) or not 1 <= item <= 255:
            raise t.error("accept_system_ids", f"{item!r} is not a system id 1..255")
    return tuple(dict.fromkeys(value))


def _signing_key(t: TableReader, name: str, folder: Path) -> bytes:
    path = Path(name) if Path(name).is_absolute() else folder / name
    try:
        with path.open("rb") as fh:
            data = fh.read(4 * SIGNING_KEY_BYTES + 1)  # bounded: the name may be /dev/zero
    except OSError as exc:
        raise t.error("signing_key_file", f"cannot read {path}: {exc.strerror or exc}") from None
    key = data if len(data) == SIGNING_KEY_BYTES else _hex_key(data)
    if len(key) != SIGNING_KEY_BYTES:
        raise t.error(
            "signing_key_file",
            f"{path} holds {len(data)} bytes: expected a {SIGNING_KEY_BYTES}-byte key or "
            f"{2 * SIGNING_KEY_BYTES} hex digits",
        )
    if not any(key):
        raise t.error("signing_key_file", f"{path}: the key is all zero")
    return key


def _hex_key(data: bytes) -> bytes:
    try:
        return bytes.fromhex(data.strip().decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        return b""
