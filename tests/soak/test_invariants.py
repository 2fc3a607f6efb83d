"""Limits as invariants, checked on what the simulated servos received, not on the plan.

Over randomised waypoint tours (hypothesis), every goal written to the bus is inside the
joint's limits (recomputed here from the config with the tick formula) and inside the
position limits the servo itself holds (read from its control table), and no step between
consecutive goals is faster than the joint's speed limit allows, nor its change of step
faster than the acceleration limit allows (one tick of rounding each).
"""

import math
import tomllib
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import gimbalctl
import simulator
from gimbalctl.planning.planner import Waypoint

SIM = Path(__file__).resolve().parents[2] / "config" / "sim.toml"
CONFIG = tomllib.loads(SIM.read_text())
JOINTS = CONFIG["joint"]
RATE = CONFIG["control"]["rate_hz"]
TICKS_PER_DEG = 4096 / 360
MIN_POSITION_LIMIT, MAX_POSITION_LIMIT = 52, 48  # XM430 control table (e-Manual)


def tick(joint, degrees):
    return joint["zero_tick"] + joint["direction"] * degrees * TICKS_PER_DEG


def angles(joint):
    margin = 0.8  # random poses well inside each range; the path between them may still leave it
    return st.floats(joint["min_deg"] * margin, joint["max_deg"] * margin)


waypoint = st.builds(
    lambda y, p, r, hold, timing: (y, p, r, hold, timing),
    angles(JOINTS[0]),
    angles(JOINTS[1]),
    angles(JOINTS[2]),
    st.sampled_from([0.0, 0.2]),
    st.one_of(
        st.none(),
        st.tuples(st.just("duration"), st.floats(1.5, 4.0)),
        st.tuples(st.just("speed"), st.floats(20.0, 150.0)),
    ),
)


def make_waypoint(spec, smooth):
    y, p, r, hold, timing = spec
    hold = 0.0 if smooth else hold  # a smooth path does not stop, so it cannot hold
    q = gimbalctl.Quaternion.from_euler("ZYX", [y, p, r], degrees=True)
    kind, value = timing if timing else (None, None)
    return Waypoint(
        q,
        hold=hold,
        duration=value if kind == "duration" else None,
        speed=math.radians(value) if kind == "speed" else None,
    )


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tour=st.lists(waypoint, min_size=1, max_size=4), smooth=st.booleans())
def test_no_goal_on_the_bus_breaks_a_limit(tour, smooth):
    g = gimbalctl.open(SIM, clock=simulator.VirtualClock())
    try:
        g.simulator.recorder.clear()
        try:
            g.follow([make_waypoint(w, smooth) for w in tour], smooth=smooth)
        except gimbalctl.PlanError:
            assert len(g.simulator.recorder.goals) == 0  # refused: nothing was sent
            return
        for joint in JOINTS:
            servo = g.simulator.servo(joint["id"])
            goals = np.array([r.position for r in g.simulator.recorder.goals_for(joint["id"])])
            assert len(goals) > 0
            lo, hi = sorted((tick(joint, joint["min_deg"]), tick(joint, joint["max_deg"])))
            assert goals.min() >= math.ceil(lo - 1e-9) and goals.max() <= math.floor(hi + 1e-9)
            assert servo.read(MIN_POSITION_LIMIT, 4) <= goals.min()
            assert goals.max() <= servo.read(MAX_POSITION_LIMIT, 4)
            step = np.diff(goals)
            assert (
                np.abs(step).max(initial=0) <= joint["max_speed_deg_s"] / RATE * TICKS_PER_DEG + 1
            )
            accel_ticks = joint["max_accel_deg_s2"] / RATE**2 * TICKS_PER_DEG
            assert np.abs(np.diff(step)).max(initial=0) <= accel_ticks + 2
    finally:
        g.close()
