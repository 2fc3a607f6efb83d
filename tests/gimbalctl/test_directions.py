"""Reversed joints (``direction = -1``) away from their zero: ticks out, angles back, next move.

Truth is docs/conventions.md's formula, written here independently of ``servo_map`` and ``models``:
tick = zero_tick + direction · angle · 4096 / 2π (XM430: 4096 ticks per turn, e-Manual), and
its inverse angle = direction · (tick − zero_tick) · 2π / 4096. What the servos hold and every
goal they were sent come from the simulator (its control table and recorder), not our driver.
"""

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gimbalctl
import simulator
from gimbalctl.formats.config import parse_config
from gimbalctl.servo_map import ServoMap

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "config" / "sim.toml"
TICKS_PER_TURN = 4096  # XM430-W350, e-Manual
TICK_RAD = 2 * math.pi / TICKS_PER_TURN
PRESENT_POSITION = 132


def config_with(directions, zeros=(2048, 2048, 2048), limit_deg=(90.0, 90.0, 90.0)):
    data = tomllib.loads(SIM.read_text())
    for joint, d, z, lim in zip(data["joint"], directions, zeros, limit_deg, strict=True):
        joint.update(direction=d, zero_tick=z, min_deg=-lim, max_deg=lim)
    return parse_config(data, source="directions.toml", env={})


def true_ticks(angles, zeros, directions):
    """The tick formula (docs/conventions.md), rounded to the nearest tick."""
    return [
        int(np.rint(z + d * a / TICK_RAD))
        for a, z, d in zip(angles, zeros, directions, strict=True)
    ]


def true_angles(ticks, zeros, directions):
    return [d * (t - z) * TICK_RAD for t, z, d in zip(ticks, zeros, directions, strict=True)]


directions = st.tuples(*[st.sampled_from([1, -1])] * 3)
zeros = st.tuples(*[st.integers(1100, 3000)] * 3)


@settings(max_examples=200, deadline=None)
@given(directions, zeros, st.lists(st.floats(-80.0, 80.0), min_size=3, max_size=3))
def test_ticks_and_angles_round_trip_for_mixed_directions(dirs, zero, angles_deg):
    servo_map = ServoMap.from_joints(config_with(dirs, zero).joints)
    angles = np.radians(angles_deg)
    ticks = servo_map.to_ticks(angles)
    assert ticks.tolist() == true_ticks(angles, zero, dirs)
    back = servo_map.to_rad(ticks)
    assert back == pytest.approx(true_angles(ticks.tolist(), zero, dirs), abs=1e-12)
    # to_rad(to_ticks(a)) ≈ a within half a tick, whatever the direction
    assert np.max(np.abs(back - angles)) <= TICK_RAD / 2 + 1e-12


@settings(max_examples=100, deadline=None)
@given(directions, zeros, st.lists(st.integers(-900, 900), min_size=3, max_size=3))
def test_a_reading_maps_to_the_angle_of_its_direction(dirs, zero, offsets):
    servo_map = ServoMap.from_joints(config_with(dirs, zero).joints)
    ticks = [z + o for z, o in zip(zero, offsets, strict=True)]
    got = servo_map.to_rad(np.array(ticks))
    assert got == pytest.approx(true_angles(ticks, zero, dirs), abs=1e-12)
    # the sign: a tick above zero is a positive angle exactly when the direction is +1
    for o, d, a in zip(offsets, dirs, got, strict=True):
        assert np.sign(a) == np.sign(o) * d


@pytest.mark.parametrize("dirs", [(-1, 1, 1), (1, -1, -1), (-1, -1, -1)])
def test_two_moves_with_reversed_joints_report_the_right_sign_and_do_not_jump(dirs):
    zero = (1500, 2048, 2600)
    cfg = config_with(dirs, zero)
    first, second = np.radians([30.0, 20.0, -25.0]), np.radians([40.0, 10.0, -15.0])
    with gimbalctl.open(cfg, clock=simulator.VirtualClock()) as g:
        g.move_to(first)
        held = [g.simulator.servo(i).read(PRESENT_POSITION, 4, signed=True) for i in (1, 2, 3)]
        assert held == true_ticks(first, zero, dirs)
        status = g.status()
        for name, want in zip(("yaw", "pitch", "roll"), (30.0, 20.0, -25.0), strict=True):
            assert status.joints_deg[name] == pytest.approx(want, abs=math.degrees(TICK_RAD))
        assert g.joints() == pytest.approx(first, abs=TICK_RAD)

        before = len(g.simulator.recorder.goals)
        g.move_to(second)
        sent = list(g.simulator.recorder.goals)[before:]
        # the first goal of the second move starts where the servo is (one control step of
        # travel at most), not at the mirror image of its angle
        step_ticks = g.geometry.max_speeds / g.config.control.rate_hz / TICK_RAD + 1.0
        for k, servo_id in enumerate((1, 2, 3)):
            goals = [r.position for r in sent if r.servo_id == servo_id]
            assert goals, f"no goal sent to servo {servo_id}"
            assert abs(goals[0] - held[k]) <= step_ticks[k], (servo_id, goals[0], held[k])
            assert goals[-1] == true_ticks(second, zero, dirs)[k]
        held2 = [g.simulator.servo(i).read(PRESENT_POSITION, 4, signed=True) for i in (1, 2, 3)]
        assert held2 == true_ticks(second, zero, dirs)


@pytest.mark.parametrize("pitch_deg", [100.0, -100.0])
def test_a_move_to_a_joint_limit_itself_is_not_refused(pitch_deg):
    # sim.toml: pitch ±100°, i.e. 2048 ± 1137.8 ticks; the goal is the nearest tick
    with gimbalctl.open(SIM, clock=simulator.VirtualClock()) as g:
        g.move_to(np.radians([0.0, pitch_deg, 0.0]))
        held = g.simulator.servo(2).read(PRESENT_POSITION, 4, signed=True)
        assert held == true_ticks([math.radians(pitch_deg)], [2048], [1])[0]
        assert held == (3186 if pitch_deg > 0 else 910)
