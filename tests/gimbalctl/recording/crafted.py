"""Well-formed MCAP files with gimbalctl's topics and wrong content, written with the ``mcap``
library's own writer (not gimbalctl's): the base recording of :func:`base_messages`, one part
of it replaced, for the crafted-file tests and the structured fuzz."""

import json
import math

from mcap.writer import CompressionType, Writer

from gimbalctl.recording import topics

GOOD_META = {
    "names": '["yaw", "pitch", "roll"]',
    "servo_ids": "[1, 2, 3]",
    "min_deg": "[-170.0, -100.0, -150.0]",
    "max_deg": "[170.0, 100.0, 150.0]",
    "max_speed_deg_s": "[180.0, 180.0, 180.0]",
    "rate_hz": "100.0",
    "sequence": "ZYX",
    "config": "crafted",
}


def cycle(k):
    """A valid ``/gimbal/cycle`` message (dict) of cycle ``k``."""
    a = math.radians(0.1 * k)
    return {
        "t": 10.0 + 0.01 * k,
        "source": "move",
        "goal": [a, 0.0, 0.0],
        "goal_ticks": [2048 + k, 2048, 2048],
        "present": [a - 0.001, 0.0, 0.0],
        "error": None if k == 0 else [-0.001, 0.0, 0.0],
    }


def event(k, kind="move_start"):
    return {"t": 10.0 + 0.01 * k, "kind": kind, "text": f"{kind} {k}", "data": {}}


def plan_event(k):
    return {"t": 10.0 + 0.01 * k, "kind": "plan", "text": "plan",
            "data": {"waypoint_t": [0.5, 1.0], "samples": 20}}


def health(k):
    return {
        "t": 10.0 + 0.01 * k,
        "servos": [{"id": i, "temperature_c": 30.0, "voltage_v": 12.0, "hardware_error": 0,
                    "errors": []} for i in (1, 2, 3)],
    }


def base_messages(n=20):
    """(topic, JSON-able body) in file order: a plan, a move start, n cycles with health reads
    every 5 and the move's end."""
    out = [(topics.EVENTS_TOPIC, plan_event(0)), (topics.EVENTS_TOPIC, event(0))]
    for k in range(n):
        out.append((topics.CYCLE_TOPIC, cycle(k)))
        if k % 5 == 4:
            out.append((topics.HEALTH_TOPIC, health(k)))
    out.append((topics.EVENTS_TOPIC, event(n, "move_end")))
    return out


def write(path, messages, meta=None, *, raw=False, compression=CompressionType.ZSTD):
    """Write an MCAP file: the ``gimbal`` metadata ``meta`` (default :data:`GOOD_META`), then
    ``messages`` ((topic, body): JSON-encoded, or bytes as they are when ``raw``)."""
    with open(path, "wb") as f:
        writer = Writer(f, compression=compression)
        writer.start()
        writer.add_metadata(topics.META_GIMBAL, GOOD_META if meta is None else meta)
        ids = {}
        for topic, schema in ((topics.CYCLE_TOPIC, topics.CYCLE_SCHEMA),
                              (topics.EVENTS_TOPIC, topics.EVENT_SCHEMA),
                              (topics.HEALTH_TOPIC, topics.HEALTH_SCHEMA)):
            sid = writer.register_schema(schema["title"], "jsonschema", json.dumps(schema).encode())
            ids[topic] = writer.register_channel(topic, "json", sid)
        for k, (topic, body) in enumerate(messages):
            data = body if isinstance(body, bytes) else json.dumps(body).encode()
            writer.add_message(ids[topic], 10**9 + k, data, 10**9 + k)
        writer.finish()
    return path
