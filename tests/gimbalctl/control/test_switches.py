"""Continuity across a switch between motion sources (issue 20), on the virtual clock.

Truth: the commanded goals of every cycle (telemetry ``CycleSample.goal``, rad) differenced
over the control period: v = Δq/dt, a = Δ²q/dt², jerk = Δ³q/dt³ (jerk · dt is the change of
acceleration per period), against the configured joint limits. No stop at a switch: the joint
speed (norm) just after >= 0.9x the speed just before.

Slack: the goals are float64 radians (not rounded ticks), so the only error in a third
difference is floating-point rounding: at most 8 · 2⁻⁵³ · |q| ≈ 3e-15 rad for |q| <= 3 rad,
/dt³ = 3.5e-9 rad/s³, i.e. 3e-11 of the 125.7 rad/s³ jerk limit. RTOL = 1e-9 covers it
with room (measured: 8e-13).

A planned move is posted at an exact cycle (``cycle.post("planned", cycle.planned(plan))``
with ``live(thread=False)``), as ``Gimbal.run`` does on the live thread.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import Phase, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import gimbalctl
import simulator

SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"

RTOL = 1e-9
Q = gimbalctl.Quaternion


def begin(g, live, spec):
    """Start the source ``spec``: ("target", ypr deg), ("rate", omega deg/s, frame) or
    ("planned", ypr deg); the PlannedMove of a planned one, else None."""
    kind = spec[0]
    if kind == "target":
        live.set_target(spec[1], degrees=True)
        return None
    if kind == "rate":
        live.set_rate(spec[1], frame=spec[2], degrees=True, timeout_s=10.0)
        return None
    move = g.cycle.planned(g.plan([Q.from_euler("ZYX", spec[1], degrees=True)]))
    g.cycle.post("planned", move)
    return move


def run_switch(g, rec, first, second, n_before, n_after=150):
    """``first`` for ``n_before`` cycles, then ``second`` (until a planned one ends, else
    ``n_after`` cycles): (goals (N, 3) rad, index of the first cycle of ``second``, its
    PlannedMove or None)."""
    with g.live(thread=False) as live:
        begin(g, live, first)
        for _ in range(n_before):
            live.step()
        switch = len(rec.cycles)
        move = begin(g, live, second)
        # a planned move runs to its end (its join, its samples and its settle), at most 10 s
        for _ in range(n_after if move is None else 1000):
            live.step()
            if move is not None and move.done:
                break
        goals = np.array([c.goal for c in rec.cycles])
    return goals, switch, move


def derivatives(goals, dt):
    return (
        np.diff(goals, axis=0) / dt,
        np.diff(goals, 2, axis=0) / dt**2,
        np.diff(goals, 3, axis=0) / dt**3,
    )


def assert_limits(geometry, goals, dt):
    """Speed, acceleration and jerk (the change of acceleration per period over dt) of
    every joint within its limit, throughout."""
    v, a, j = derivatives(goals, dt)
    for x, limit, what in (
        (v, geometry.max_speeds, "speed"),
        (a, geometry.max_accels, "acceleration"),
        (j, geometry.jerk_limits, "jerk"),
    ):
        worst = np.max(np.abs(x) / limit)
        assert worst <= 1 + RTOL, f"{what} at {worst:.6f}x its limit"


def switch_speeds(goals, i, dt):
    """(speed before, speed after) the switch at cycle ``i``, rad/s: over the periods that
    end at cycle i-1 and at cycle i (the first goal of the new source)."""
    v = np.diff(goals, axis=0) / dt
    return float(np.linalg.norm(v[i - 2])), float(np.linalg.norm(v[i - 1]))


def assert_jerk_at_switch(geometry, goals, i, dt):
    """The change of acceleration per period around the switch <= jerk limit x dt."""
    a = np.diff(goals, 2, axis=0) / dt**2
    window = a[max(0, i - 4) : i + 2]
    change = np.abs(np.diff(window, axis=0))
    assert np.all(change <= geometry.jerk_limits * dt * (1 + RTOL)), change


CASES = {
    "planned_mid_target": (("target", (120.0, 40.0, 0.0)), ("planned", (-60.0, -20.0, 30.0)), 30),
    "target_mid_planned": (("planned", (120.0, 40.0, 0.0)), ("target", (-60.0, -20.0, 30.0)), 40),
    "rate_to_target": (("rate", (0.0, 0.0, 60.0), "base"), ("target", (-60.0, -20.0, 30.0)), 60),
    "target_to_rate": (("target", (120.0, 40.0, 0.0)), ("rate", (0.0, 30.0, 60.0), "camera"), 30),
    "planned_to_rate": (("planned", (120.0, 40.0, 0.0)), ("rate", (0.0, 30.0, 60.0), "camera"), 40),
    "planned_mid_rate": (("rate", (0.0, 0.0, 60.0), "base"), ("planned", (-60.0, -20.0, 30.0)), 60),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_switch_mid_motion_keeps_speed_and_the_jerk_limit(gimbal, recorder, case):
    """Catches a switch that restarts from rest or from the old goal instead of the
    commanded state (the speed drops: a planned move entered without its join starts at
    rest), an acceleration step at the switch (jerk above the limit), and any limit broken
    by the new source; a planned move entered mid-motion must say ``report.joined``."""
    first, second, n_before = CASES[case]
    dt = 1 / gimbal.config.control.rate_hz
    goals, i, move = run_switch(gimbal, recorder, first, second, n_before)
    before, after = switch_speeds(goals, i, dt)
    assert before > 0.8  # rad/s: the switch really happens mid-motion
    assert after >= 0.9 * before, (before, after)
    assert_jerk_at_switch(gimbal.geometry, goals, i, dt)
    assert_limits(gimbal.geometry, goals, dt)
    if move is not None:
        assert move.error is None and move.report.joined and not move.report.stopped
        target = np.radians(second[1])
        assert np.array(gimbal.joints()) == pytest.approx(target, abs=math.radians(0.1))


def test_the_hold_after_a_joined_planned_move_keeps_the_jerk_check_right(gimbal):
    """Entered mid-motion, this move's join ends at a plan sample with ~420 °/s² of pitch
    acceleration; the move then ends at its goal and the cycle holds. Catches a stale jerk
    check: the first hold cycle compared its acceleration (0) with the join's last one."""
    with gimbal.live(thread=False) as live:
        live.set_target((120.0, 40.0, 0.0), degrees=True)
        for _ in range(30):
            live.step()
        report = gimbal.move_to((60.0, 60.0, 0.0), degrees=True)
        assert report.joined and not report.stopped
        for _ in range(5):
            live.step()  # BUG: LimitError "idle: commanded jerk 41660.9 deg/s³ above ..."
        assert live.state().fault is None


def test_a_planned_move_posted_mid_planned_move_is_joined_from_where_the_joints_are(
    gimbal, recorder
):
    """Catches a second plan made from a stale start (the online generator's position,
    which a planned move does not advance): it is then joined from the wrong place, or
    refused ("cannot join ... camera would turn at 137.8 deg/s")."""
    dt = 1 / gimbal.config.control.rate_hz
    first, second = ("planned", (120.0, 40.0, 0.0)), ("planned", (-60.0, -20.0, 30.0))
    goals, i, move = run_switch(gimbal, recorder, first, second, 40)
    assert move.error is None, move.error
    assert move.report.joined
    before, after = switch_speeds(goals, i, dt)
    assert after >= 0.9 * before
    assert_limits(gimbal.geometry, goals, dt)


def test_a_small_retarget_while_one_joint_uses_the_whole_cap_goes_on(gimbal):
    """Found by the property below: roll turning at 86 °/s toward 41°, retargeted to pitch
    1°, roll 40°. Catches a retarget that faults the loop instead of turning toward it."""
    with gimbal.live(thread=False) as live:
        live.set_target((0.0, 0.0, 41.0), degrees=True)
        for _ in range(17):
            live.step()
        live.set_target((0.0, 1.0, 40.0), degrees=True)
        assert live.wait(3.0)
    reached = Rotation.from_euler("ZYX", gimbal.joints())
    assert reached.as_euler("ZYX", degrees=True) == pytest.approx([0, 1, 40], abs=0.1)


def test_a_capped_camera_rate_into_a_range_end_brakes_inside_the_range(gimbal, recorder):
    """Found by the property below (target, then a camera-frame rate that rolls toward
    -150°). Catches a rate that drives a joint past its range end instead of braking there
    with a "limit" event."""
    with gimbal.live(thread=False) as live:
        live.set_target((-43.827140187039305, 0.0, 66.38553112022996), degrees=True)
        for _ in range(22):
            live.step()
        live.set_rate(
            (-90.0, -68.32698208021732, 0.9), frame="camera", degrees=True, timeout_s=10.0
        )
        for _ in range(150):
            live.step()
        assert "limit" in recorder.kinds()


# -- property: random pairs of modes, random targets, random switch instants ----------------

YPR = st.tuples(st.floats(-150, 150), st.floats(-80, 80), st.floats(-120, 120)).filter(
    lambda t: np.linalg.norm(t) > 40.0
)
RATE = st.tuples(st.floats(-90, 90), st.floats(-90, 90), st.floats(-90, 90)).filter(
    lambda w: np.linalg.norm(w) > 30.0
)


@st.composite
def source(draw, kind):
    if kind == "rate":
        return ("rate", draw(RATE), draw(st.sampled_from(["camera", "base"])))
    return (kind, draw(YPR))


PAIRS = [(a, b) for a in ("target", "rate", "planned") for b in ("target", "rate", "planned")]


@st.composite
def switch(draw):
    first_kind, second_kind = draw(st.sampled_from(PAIRS))
    return draw(source(first_kind)), draw(source(second_kind)), draw(st.integers(3, 60))


@settings(max_examples=15, deadline=None, derandomize=True, phases=[Phase.generate])
@given(switch())
def test_any_switch_keeps_every_limit_and_does_not_stop(record, spec):
    """Random pairs of sources, targets and switch instants. Catches any limit broken around
    a switch (speed, acceleration, jerk: the change of acceleration per period) and a stop at
    the switch: the speed just after is at least 0.9x the speed just before, or, where the
    joints were already braking harder than that, drops no more than their own deceleration
    plus one period of jerk allows (a restart from rest fails both)."""
    first, second, n_before = spec
    with gimbalctl.open(SIM, clock=simulator.VirtualClock()) as g:
        check_any_switch(g, record(g), first, second, n_before)


def check_any_switch(g, rec, first, second, n_before):
    geometry, dt = g.geometry, 1 / g.config.control.rate_hz
    goals, i, move = run_switch(g, rec, first, second, n_before)
    assert_limits(geometry, goals, dt)
    assert_jerk_at_switch(geometry, goals, i, dt)
    before, after = switch_speeds(goals, i, dt)
    a_before = np.linalg.norm(np.diff(goals, 2, axis=0)[i - 3] / dt**2)
    drop = max(0.1 * before, a_before * dt + np.linalg.norm(geometry.jerk_limits) * dt**2)
    assert after >= before - drop - 1e-9, (before, after, a_before)
    if move is not None:
        if move.error is not None:  # documented: a join the limits refuse changes nothing
            assert "cannot join" in str(move.error)
        else:
            assert not move.report.stopped
            assert move.report.joined == (before > 1e-9)
            reached = Rotation.from_euler("ZYX", g.joints())
            wanted = Rotation.from_euler("ZYX", second[1], degrees=True)
            assert math.degrees((reached.inv() * wanted).magnitude()) < 0.1
