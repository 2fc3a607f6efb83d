"""What the CLI needs of the Gimbal API, usable by any script: run a planned trajectory with a
per-step callback, read the simulator's received goals and the servos' tick limits, and the one
translation of a bad simulator description into ConfigError."""

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import gimbalctl
import simulator
from gimbalctl.cli.dispatch import EXIT_FAULT, EXIT_REFUSED, EXIT_USAGE, exit_code
from gimbalctl.formats.config import parse_config

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "config" / "sim.toml"


def open_sim(**kwargs):
    return gimbalctl.open(SIM, clock=simulator.VirtualClock(), **kwargs)


def test_run_streams_a_planned_trajectory_and_reports_every_step():
    with open_sim() as g:
        traj = g.plan([gimbalctl.Quaternion.from_euler("ZYX", [20, 10, 0], degrees=True)])
        seen = []
        report = g.run(traj, on_step=lambda step, t, joints: seen.append((step, t, joints.copy())))
        assert g.last_report is report and report.steps == len(traj.t) == len(seen)
        assert [s for s, _, _ in seen] == list(range(len(traj.t)))
        assert [t for _, t, _ in seen] == traj.t.tolist()
        final = np.degrees(seen[-1][2])
        assert final == pytest.approx([20, 10, 0], abs=1.0)


def test_run_and_follow_send_the_same_goals():
    target = gimbalctl.Quaternion.from_euler("ZYX", [-30, 15, 5], degrees=True)
    goals = []
    for use_run in (True, False):
        with open_sim() as g:
            if use_run:
                g.run(g.plan([target]))
            else:
                g.follow([target])
            goals.append(g.simulated_goals())
    assert goals[0] == goals[1] and goals[0]


def test_simulated_goals_are_the_recorders_and_within_the_tick_limits():
    with open_sim() as g:
        g.move_to(np.radians([40.0, -20.0, 10.0]))
        goals = g.simulated_goals()
        assert goals == [(r.servo_id, r.position) for r in g.simulator.recorder.goals]
        limits = g.tick_limits
        assert set(limits) == set(g.config.servo_ids) == {sid for sid, _ in goals}
        assert all(limits[sid][0] <= tick <= limits[sid][1] for sid, tick in goals)
        lo, hi = limits[1]
        assert lo < 2048 < hi and isinstance(lo, int) and isinstance(hi, int)


def test_simulated_goals_refuse_a_port_that_is_not_the_simulator():
    g = gimbalctl.open(SIM, port="socket://127.0.0.1:9", connect=False)
    assert g.simulator is None
    with pytest.raises(gimbalctl.InputError, match="not the in-process simulator"):
        g.simulated_goals()


def test_joints_from_ticks_inverts_the_tick_formula():
    g = open_sim(connect=False)
    ticks = [2048 + round(math.radians(a) * 4096 / (2 * math.pi)) for a in (30, -20, 10)]
    assert np.degrees(g.joints_from_ticks(ticks)) == pytest.approx([30, -20, 10], abs=0.1)


def test_a_bad_simulator_section_is_a_config_error_naming_file_and_key():
    data = tomllib.loads(SIM.read_text())
    data["simulator"]["wire_timing"] = "yes"
    config = parse_config(data, source="bad.toml", env={})
    with pytest.raises(
        gimbalctl.ConfigError, match=r"bad\.toml: simulator\.wire_timing: "
    ) as caught:
        gimbalctl.Gimbal(config, clock=simulator.VirtualClock())
    exc = caught.value
    assert (exc.path, exc.key) == ("bad.toml", "simulator.wire_timing")
    assert str(exc) == "bad.toml: simulator.wire_timing: 'yes' must be true or false"


@pytest.mark.parametrize(
    ("error", "code"),
    [
        (gimbalctl.errors.UsageError("x"), EXIT_USAGE),
        (gimbalctl.ConfigError("x"), EXIT_USAGE),
        (gimbalctl.InputError("x"), EXIT_USAGE),
        (gimbalctl.PlanError("x"), EXIT_REFUSED),
        (gimbalctl.LimitError("x"), EXIT_REFUSED),
        (gimbalctl.BusTimeoutError("x", servo_id=2), EXIT_FAULT),
        (gimbalctl.ServoAlarmError("x", servo_id=1), EXIT_FAULT),
        (gimbalctl.GimbalError("x"), EXIT_FAULT),
    ],
)
def test_exit_codes(error, code):
    assert exit_code(error) == code
