"""Fixtures of the live-control tests: a gimbal on the in-process simulator's virtual clock
and an observer that keeps what the loop publishes."""

import tomllib
from pathlib import Path

import pytest

import gimbalctl
import simulator
from gimbalctl.formats.config import parse_config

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


@pytest.fixture(scope="session")
def record():
    """A function: ``record(g)`` -> a :class:`Recorder` subscribed to ``g.telemetry``, for
    tests that open their own gimbal (Hypothesis properties, where a function-scoped
    fixture would be shared by every example)."""

    def subscribe(g):
        rec = Recorder()
        g.telemetry.subscribe(rec)
        return rec

    return subscribe


def sim_config(**control):
    """config/sim.toml with ``[control]`` keys replaced (e.g. ``max_camera_speed_deg_s=0``:
    no camera speed cap, for tests of the online generator's own timing)."""
    data = tomllib.loads(SIM.read_text(encoding="utf-8"))
    data["control"].update(control)
    return parse_config(data, source=str(SIM))


def with_joint_limits(**limits):
    """config/sim.toml with every ``[[joint]]``'s keys replaced (e.g. ``max_jerk_deg_s3=3600``)."""
    data = tomllib.loads(SIM.read_text(encoding="utf-8"))
    for joint in data["joint"]:
        joint.update(limits)
    return parse_config(data, source=str(SIM))


@pytest.fixture
def open_config():
    """A factory: ``open_config(config)`` -> a connected gimbal of ``config`` on its own
    virtual clock, closed after the test."""
    made = []

    def factory(config):
        g = gimbalctl.open(config, clock=simulator.VirtualClock())
        made.append(g)
        return g

    yield factory
    for g in made:
        g.close()


@pytest.fixture
def uncapped():
    """A connected gimbal like ``gimbal`` without the camera speed cap."""
    g = gimbalctl.open(sim_config(max_camera_speed_deg_s=0), clock=simulator.VirtualClock())
    yield g
    g.close()


@pytest.fixture
def open_sim():
    """A factory: ``open_sim(**control)`` -> (a connected gimbal on its own virtual clock, a
    subscribed :class:`Recorder`), with ``[control]`` keys replaced as :func:`sim_config`;
    every gimbal it made is closed after the test."""
    made = []

    def factory(**control):
        config = sim_config(**control) if control else SIM
        g = gimbalctl.open(config, clock=simulator.VirtualClock())
        rec = Recorder()
        g.telemetry.subscribe(rec)
        made.append(g)
        return g, rec

    yield factory
    for g in made:
        g.close()
