"""From the box to a working gimbal on the simulator: three factory-fresh servos (ID 1 at
57,600 bps) plugged in one at a time and set up, then calibrated (zero ticks measured with
torque off, directions confirmed by a small guided motion), the config written back with its
comments, and a move that lands on the ticks the calibration predicts."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import gimbalctl
import simulator
from gimbalctl.errors import ConfigError, ServoError
from gimbalctl.formats.configedit import edit_config

ROOT = Path(__file__).resolve().parents[3]
XM = "XM430-W350"
TURN = 4096


@pytest.fixture
def boxed(tmp_path):
    """A gimbal described by a copy of config/sim.toml, with no servo plugged in yet."""
    path = tmp_path / "gimbal.toml"
    shutil.copy(ROOT / "config" / "sim.toml", path)
    g = gimbalctl.open(path, clock=simulator.VirtualClock(), connect=False)
    for servo in list(g.simulator.servos):
        g.simulator.detach(servo)
    yield g, path
    g.close()


# where each servo sits when the camera is level and forward (horns mounted a spline off)
LEVEL = {"yaw": 2048 + 34, "pitch": 2048 - 91, "roll": 2048 + 57}
MOUNTED_REVERSED = {"roll"}  # its horn turns the camera the other way round


def set_up(g):
    setup = g.servo_setup()
    target = g.config.bus.baudrate
    done: list[tuple[int, int]] = []
    plugged = {}
    for joint in g.config.joints:
        plugged[joint.name] = g.simulator.attach(XM, position=LEVEL[joint.name])  # fresh
        found = setup.find_one(ignore=done)  # the ones done stay connected
        assert (found.servo_id, found.baudrate) == (1, 57_600)
        now = setup.assign(found, joint.servo_id, target)
        done.append((now.baudrate, now.servo_id))
    return plugged


def calibrate(g):
    zeros, directions = {}, {}
    with g.calibrator() as cal:
        measured = cal.zero_ticks()  # torque off: the person has set the camera by hand
        for joint in g.config.joints:
            sid = joint.servo_id
            ticks = cal.jog_ticks(sid)
            moved = cal.jog(sid, ticks)
            assert abs(moved - ticks) <= 3
            # the person watching answers: did the joint turn its positive way (yaw left,
            # pitch down, roll left side up)? A servo turning its positive way turns a
            # reversed joint the other way.
            servo_positive = moved > 0
            said_yes = servo_positive != (joint.name in MOUNTED_REVERSED)
            cal.jog_back(sid)
            zeros[joint.name] = measured[sid]
            directions[joint.name] = (1 if servo_positive else -1) * (1 if said_yes else -1)
    return zeros, directions


def test_three_fresh_servos_to_a_calibrated_gimbal_that_moves_to_the_expected_ticks(boxed):
    g, path = boxed
    before = path.read_text()
    plugged = set_up(g)
    assert {n: (s.id, s.baudrate) for n, s in plugged.items()} == {
        "yaw": (1, 1_000_000),
        "pitch": (2, 1_000_000),
        "roll": (3, 1_000_000),
    }
    zeros, directions = calibrate(g)
    assert zeros == LEVEL
    assert directions == {"yaw": 1, "pitch": 1, "roll": -1}
    assert not any(s.torque_enabled for s in plugged.values())
    edit_config(
        path, joints={n: {"zero_tick": zeros[n], "direction": directions[n]} for n in zeros}
    )
    after = path.read_text()
    # only those lines changed; every comment is still there
    changed = [
        (a, b) for a, b in zip(before.splitlines(), after.splitlines(), strict=True) if a != b
    ]
    assert changed == [
        ("zero_tick = 2048", "zero_tick = 2082"),
        ("zero_tick = 2048", "zero_tick = 1957"),
        ("zero_tick = 2048", "zero_tick = 2105"),
        ("direction = 1", "direction = -1"),
    ]
    assert [line for line in before.splitlines() if "#" in line] == [
        line for line in after.splitlines() if "#" in line
    ]
    g.reload_config()
    g.connect()
    ypr = np.radians([30.0, 20.0, -10.0])
    g.move_to(ypr)
    per_rad = TURN / (2 * math.pi)
    for joint, angle in zip(g.config.joints, ypr, strict=True):
        expected = zeros[joint.name] + directions[joint.name] * angle * per_rad
        assert abs(plugged[joint.name].present_position - expected) <= 1.0, joint.name


def test_find_one_ignores_the_servos_already_set_up_but_refuses_an_id_taken_there(boxed):
    g, _ = boxed
    setup = g.servo_setup()
    first = g.simulator.attach(XM)
    setup.assign(setup.find_one(), 1, 1_000_000)
    second = g.simulator.attach(XM)
    found = setup.find_one(ignore=[(1_000_000, 1)])
    with pytest.raises(ServoError, match=r"ID 1 is already taken at 1000000 bps"):
        setup.assign(found, 1, 1_000_000)
    assert (second.id, second.baudrate) == (1, 57_600)  # nothing written
    assert (first.id, first.baudrate) == (1, 1_000_000)


def test_a_zero_tick_too_far_off_for_the_range_is_refused_and_the_file_kept(boxed):
    _g, path = boxed
    before = path.read_text()
    with pytest.raises(ConfigError, match=r"gimbal.toml: joint\[0\].min_deg: -170 deg is tick"):
        edit_config(path, joints={"yaw": {"zero_tick": 300}})
    assert path.read_text() == before
