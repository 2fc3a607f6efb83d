"""Continuity across chains of mode switches, as a property over random states and switch
instants (issue 26): rate -> target -> planned -> rate and back, stops in between.

The state at each switch is whatever the previous source left the joints in (cruising,
speeding up, braking, mid-plan, mid-join), reached through the public API on the virtual
clock. Truth: the commanded samples the cycle writes: the goal (rad) of every cycle's sample,
checked against the ticks the simulator accepted for that cycle (docs/conventions.md's tick
formula), differenced over the control period: v = Δq/dt, a = Δ²q/dt², jerk = Δ³q/dt³. At
each switch, with s the first sample of the new source:

- position continuous: the step q[s] - q[s-1] differs from the previous step's by at most
  what the acceleration allows, |a[s-1]| dt² plus one period of jerk, J dt³;
- speed continuous within one period's jerk bound: |v[s] - v[s-1]| <= |a[s-1]| dt + J dt²;
- acceleration continuous: |a[s] - a[s-1]| <= J dt (the jerk limit, across the switch);

and every joint's speed, acceleration and jerk limits hold over the whole chain. Slack: the
goals are float64 radians, so a third difference carries only rounding (test_switches.py:
about 3e-11 of the jerk limit); RTOL = 1e-9.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import gimbalctl
import simulator

SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"
TICKS_PER_RAD = 4096 / (2 * math.pi)
RTOL = 1e-9
Q = gimbalctl.Quaternion

YPR = st.tuples(st.floats(-150, 150), st.floats(-80, 80), st.floats(-120, 120))
RATE = st.tuples(*[st.floats(-90, 90)] * 3).filter(lambda w: np.linalg.norm(w) > 20.0)


@st.composite
def segment(draw, kind=None):
    kind = kind or draw(st.sampled_from(["target", "rate", "planned", "stop"]))
    cycles = draw(st.integers(1, 70))
    if kind == "rate":
        return ("rate", draw(RATE), draw(st.sampled_from(["camera", "base"])), cycles)
    if kind == "stop":
        return ("stop", cycles)
    return (kind, draw(YPR), cycles)


@st.composite
def chain(draw):
    """2 to 4 segments; the first moves (so that the first switch is mid-motion)."""
    first = draw(segment(draw(st.sampled_from(["target", "rate", "planned"]))))
    rest = draw(st.lists(segment(), min_size=1, max_size=3))
    return [first, *rest]


def post(g, live, seg):
    kind = seg[0]
    if kind == "target":
        try:
            live.set_target(seg[1], degrees=True)
        except gimbalctl.LimitError:  # no joint solution in range: the motion carries on
            return False
    elif kind == "rate":
        live.set_rate(seg[1], frame=seg[2], degrees=True, timeout_s=10.0)
    elif kind == "stop":
        live.stop()
    else:
        try:
            traj = g.plan([Q.from_euler("ZYX", seg[1], degrees=True)])
        except gimbalctl.GimbalError:  # unplannable from here: nothing is posted
            return False
        g.cycle.post("planned", g.cycle.planned(traj))
    return True


def run_chain(record, segments):
    """Play ``segments`` in stepped live control; (goals (N, 3) rad, switch indices, the
    cycle samples, the simulator's accepted goals, the geometry, dt)."""
    with gimbalctl.open(SIM, clock=simulator.VirtualClock()) as g:
        rec = record(g)
        switches = []
        with g.live(thread=False) as live:
            for k, seg in enumerate(segments):
                cycles = seg[-1] if k < len(segments) - 1 else 80
                start = len(rec.cycles)
                if post(g, live, seg) and start > 0:
                    switches.append(start)
                for _ in range(cycles):
                    live.step()
                assert live.state().fault is None
        writes = [(r.servo_id, r.position) for r in g.simulator.recorder.goals]
        dt = 1 / g.config.control.rate_hz
        return rec.cycles, switches, writes, g.geometry, dt


def differences(q, dt):
    v = np.diff(q, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    j = np.diff(a, axis=0) / dt
    return v, a, j


@settings(
    max_examples=30,
    deadline=None,
    derandomize=True,
    phases=[Phase.explicit, Phase.generate],
    suppress_health_check=[HealthCheck.too_slow],
)
@given(chain())
def test_every_switch_is_continuous_and_keeps_the_jerk_limit(record, segments):
    """Catches a switch that restarts from rest, from the old goal, from a stale state (the
    plan's position with the online generator's velocity, a join's first sample instead of
    its last), with the acceleration dropped or its sign flipped, or that skips the join; and
    a sample published that is not the one written."""
    cycles, switches, writes, geometry, dt = run_chain(record, segments)
    q = np.array([c.goal for c in cycles])
    # the published sample is what was written: the formula's ticks, on the bus, each cycle
    ticks = np.array([c.goal_ticks for c in cycles])
    np.testing.assert_array_equal(ticks, np.round(2048 + q * TICKS_PER_RAD))
    written = np.array([p for _, p in writes]).reshape(-1, 3)[-len(cycles) :]
    np.testing.assert_array_equal(written, ticks)
    v, a, j = differences(q, dt)
    J, A, V = geometry.jerk_limits, geometry.max_accels, geometry.max_speeds
    assert np.all(np.abs(v) <= V * (1 + RTOL)), "speed limit"
    assert np.all(np.abs(a) <= A * (1 + RTOL)), "acceleration limit"
    assert np.all(np.abs(j) <= J * (1 + RTOL)), "jerk limit"
    for s in switches:
        if s < 3:
            continue
        # v[k] is the step into sample k + 1: the first step of the new source is v[s - 1]
        v0, v1 = v[s - 2], v[s - 1]
        a0, a1 = a[s - 3], a[s - 2]
        step_change = np.abs((q[s] - q[s - 1]) - (q[s - 1] - q[s - 2]))
        assert np.all(step_change <= (np.abs(a0) * dt**2 + J * dt**3) * (1 + RTOL) + 1e-15), (
            f"position jumps at the switch at cycle {s}: {step_change}"
        )
        assert np.all(np.abs(v1 - v0) <= (np.abs(a0) * dt + J * dt**2) * (1 + RTOL) + 1e-12), (
            f"speed jumps at the switch at cycle {s}: {v0} -> {v1}"
        )
        assert np.all(np.abs(a1 - a0) <= J * dt * (1 + RTOL)), (
            f"acceleration jumps at the switch at cycle {s}: {a0} -> {a1}"
        )
