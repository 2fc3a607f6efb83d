"""The topics of a gimbalctl recording and the JSON schemas of its own messages.

One MCAP file per run. Foxglove-defined schemas where one fits, so the file opens in Foxglove
with no set-up; JSON (``jsonschema``) for the rest, which Foxglove's plot and raw-message panels
read as they are:

==================  ========================  ==================================================
topic               schema                    one message per
==================  ========================  ==================================================
``/tf``             foxglove.FrameTransform   control cycle: ``base`` -> ``camera`` (measured,
                                              from the present angles; commanded when not read)
``/gimbal/cycle``   gimbalctl.Cycle (JSON)    control cycle: loop time (s), source, commanded
                                              angles (rad) and ticks, present angles (rad),
                                              tracking error (rad)
``/gimbal/health``  gimbalctl.Health (JSON)   health read: per servo temperature (°C), voltage
                                              (V), Hardware Error Status bits and names
``/gimbal/events``  gimbalctl.Event (JSON)    event: kind, text and data (plan, move start/end,
                                              retarget, stop, fault, watchdog, limit)
``/log``            foxglove.Log              event, for Foxglove's Log panel (faults at ERROR)
==================  ========================  ==================================================

Metadata record ``gimbal`` (strings): the joint names, servo IDs, joint limits (deg, deg/s),
control rate (Hz), axis sequence and config file. Metadata ``recording`` (written last): the
cycles, health reads and events written and the samples dropped because the queue was full.

Owns the topic names, schema names, JSON schemas and :data:`LOG_LEVELS`. Imports nothing.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "CYCLE_SCHEMA",
    "CYCLE_TOPIC",
    "EVENTS_TOPIC",
    "EVENT_SCHEMA",
    "HEALTH_SCHEMA",
    "HEALTH_TOPIC",
    "LOG_LEVELS",
    "LOG_TOPIC",
    "META_GIMBAL",
    "META_RECORDING",
    "TF_TOPIC",
]

TF_TOPIC = "/tf"
CYCLE_TOPIC = "/gimbal/cycle"
HEALTH_TOPIC = "/gimbal/health"
EVENTS_TOPIC = "/gimbal/events"
LOG_TOPIC = "/log"
META_GIMBAL = "gimbal"
META_RECORDING = "recording"

#: Event kind -> foxglove.Log level name (others are Info).
LOG_LEVELS = {"fault": "Error", "stop": "Warning", "watchdog": "Warning", "limit": "Warning"}

_VEC3 = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
_NULLABLE_VEC3 = {"anyOf": [_VEC3, {"type": "null"}]}

CYCLE_SCHEMA: dict[str, Any] = {
    "title": "gimbalctl.Cycle",
    "description": "One control cycle (angles in rad, quaternions x, y, z, w)",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "loop clock time, s"},
        "source": {"type": "string", "description": "move (planned) or live"},
        "goal": {**_VEC3, "description": "commanded joint angles, rad"},
        "goal_ticks": {"type": "array", "items": {"type": "integer"}},
        "present": {**_NULLABLE_VEC3, "description": "present joint angles read back, rad"},
        "error": {
            **_NULLABLE_VEC3,
            "description": "present minus the previous cycle's goal, rad (one step behind)",
        },
    },
    "required": ["t", "source", "goal", "goal_ticks", "present", "error"],
}

HEALTH_SCHEMA: dict[str, Any] = {
    "title": "gimbalctl.Health",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "loop clock time, s"},
        "servos": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "id": {"type": "integer"},
                    "temperature_c": {"type": "number"},
                    "voltage_v": {"type": "number"},
                    "hardware_error": {"type": "integer"},
                    "errors": {"type": "array", "items": {"type": "string"}},
                },
            },
        },
    },
    "required": ["t", "servos"],
}

EVENT_SCHEMA: dict[str, Any] = {
    "title": "gimbalctl.Event",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "loop clock time, s"},
        "kind": {"type": "string"},
        "text": {"type": "string"},
        "data": {"type": "object"},
    },
    "required": ["t", "kind", "text", "data"],
}
