"""What the control loops publish while they run: one sample per control cycle, servo health
at its own rate, and events (move start/end, retarget, stop, fault, watchdog).

Planned moves (:class:`gimbalctl.controller.Controller`) and the live loop publish to the
:class:`Telemetry` of their :class:`gimbalctl.gimbal.Gimbal`; recorders and live views
subscribe. Publishing costs one attribute test per cycle when nobody listens. Observers run on
the control loop's thread and must be quick (hand the data to a queue, do not write files).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from gimbalctl.dynamixel.health import ServoHealth
from gimbalctl.rotation.arrays import FloatArray, IntArray

__all__ = ["CycleSample", "Event", "Observer", "Telemetry"]


@dataclass(frozen=True, slots=True)
class CycleSample:
    """One control cycle.

    Attributes: ``t`` (the loop clock's time of the cycle, s); ``goal`` ((3,) commanded joint
    angles, rad); ``goal_ticks`` ((3,) the goal positions written, ticks); ``present`` ((3,)
    present joint angles read back this cycle, rad, or None when not read); ``source``
    (``"move"`` for planned moves, ``"live"`` for the live loop).
    """

    t: float
    goal: FloatArray
    goal_ticks: IntArray
    present: FloatArray | None
    source: str


@dataclass(frozen=True, slots=True)
class Event:
    """Something that happened at time ``t`` (s): ``kind`` is one of ``"move_start"``,
    ``"move_end"``, ``"retarget"``, ``"stop"``, ``"fault"``, ``"watchdog"``, ``"limit"``,
    ``"plan"``, ``"torque"`` (switched on for a move); ``text`` says it for a person;
    ``data`` carries the details (JSON-able)."""

    t: float
    kind: str
    text: str
    data: Mapping[str, Any] = field(default_factory=dict)


class Observer(Protocol):
    """Receives what a loop publishes; every method is called on the loop's thread."""

    def on_cycle(self, sample: CycleSample) -> None: ...

    def on_health(self, t: float, health: Mapping[int, ServoHealth]) -> None: ...

    def on_event(self, event: Event) -> None: ...


class Telemetry:
    """Fans samples, health reads and events out to the subscribed observers."""

    def __init__(self) -> None:
        self._observers: list[Observer] = []

    @property
    def active(self) -> bool:
        """True when at least one observer listens (build samples only then)."""
        return bool(self._observers)

    def subscribe(self, observer: Observer) -> Callable[[], None]:
        """Add ``observer``; returns the function that removes it again."""
        self._observers.append(observer)

        def unsubscribe() -> None:
            if observer in self._observers:
                self._observers.remove(observer)

        return unsubscribe

    def cycle(self, sample: CycleSample) -> None:
        """Publish one control cycle."""
        for observer in self._observers:
            observer.on_cycle(sample)

    def health(self, t: float, health: Mapping[int, ServoHealth]) -> None:
        """Publish one health read (servo ID -> health) at time ``t``, s."""
        for observer in self._observers:
            observer.on_health(t, health)

    def event(self, t: float, kind: str, text: str, **data: Any) -> None:
        """Publish an event at time ``t``, s (see :class:`Event` for the kinds)."""
        item = Event(t, kind, text, data)
        for observer in self._observers:
            observer.on_event(item)
