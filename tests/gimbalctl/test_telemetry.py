"""Telemetry fans out to every subscriber, in order, until it unsubscribes."""

import numpy as np

from gimbalctl.telemetry import CycleSample, Telemetry


class Log:
    def __init__(self) -> None:
        self.seen: list[tuple[str, object]] = []

    def on_cycle(self, sample):
        self.seen.append(("cycle", sample.t))

    def on_health(self, t, health):
        self.seen.append(("health", (t, dict(health))))

    def on_event(self, event):
        self.seen.append(("event", (event.t, event.kind, event.text, dict(event.data))))


def test_subscribers_receive_everything_until_they_leave():
    telemetry = Telemetry()
    assert not telemetry.active
    a, b = Log(), Log()
    leave_a = telemetry.subscribe(a)
    telemetry.subscribe(b)
    assert telemetry.active
    sample = CycleSample(0.01, np.zeros(3), np.full(3, 2048), None, "move")
    telemetry.cycle(sample)
    telemetry.event(0.02, "retarget", "new target", ypr_deg=[1, 2, 3])
    leave_a()
    leave_a()  # twice is harmless
    telemetry.health(0.03, {})
    assert a.seen == [
        ("cycle", 0.01),
        ("event", (0.02, "retarget", "new target", {"ypr_deg": [1, 2, 3]})),
    ]
    assert b.seen == [*a.seen, ("health", (0.03, {}))]
