"""Fixtures of the live-control tests: a gimbal on the in-process simulator's virtual clock
and an observer that keeps what the loop publishes."""

from pathlib import Path

import pytest

import gimbalctl
import simulator

SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"


class Recorder:
    """Keeps every cycle sample and event the loop publishes (on the loop's thread)."""

    def __init__(self) -> None:
        self.cycles = []
        self.events = []
        self.health = []

    def on_cycle(self, sample):
        self.cycles.append(sample)

    def on_health(self, t, health):
        self.health.append((t, dict(health)))

    def on_event(self, event):
        self.events.append(event)

    def kinds(self):
        return [e.kind for e in self.events]


@pytest.fixture
def gimbal():
    """A connected gimbal (config/sim.toml) on a fresh virtual clock."""
    g = gimbalctl.open(SIM, clock=simulator.VirtualClock())
    yield g
    g.close()


@pytest.fixture
def recorder(gimbal):
    """A :class:`Recorder` subscribed to ``gimbal.telemetry``."""
    rec = Recorder()
    unsubscribe = gimbal.telemetry.subscribe(rec)
    yield rec
    unsubscribe()


@pytest.fixture
def open_sim():
    """A factory: ``open_sim()`` -> (a connected gimbal on its own virtual clock, a subscribed
    :class:`Recorder`); every gimbal it made is closed after the test."""
    made = []

    def factory():
        g = gimbalctl.open(SIM, clock=simulator.VirtualClock())
        rec = Recorder()
        g.telemetry.subscribe(rec)
        made.append(g)
        return g, rec

    yield factory
    for g in made:
        g.close()
