"""More of the public live API's parameters, each shown changing what the real control cycle
does on the virtual clock (issue 26; test_live_parameters.py has the first set).

Each test fails if the loop ignores its parameter. Truth: the simulator's servos and its record
of the goals it accepted (ticks by docs/conventions.md's formula: zero 2048, direction +1 in
config/sim.toml), SciPy for the camera's angular velocity (finite differences of the
commanded orientations, independent of the project's Jacobian), Ruckig's own offline
durations, and the virtual clock.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import gimbalctl
import simulator
from gimbalctl.formats.config import parse_config

TICKS_PER_RAD = 4096 / (2 * math.pi)
IDS = (1, 2, 3)
PROFILE_VELOCITY = 112  # X series, 4 bytes, unit 0.229 rev/min (e-Manual)
RETURN_DELAY_TIME = 9  # X series EEPROM, 1 byte, unit 2 µs (e-Manual)


def goals(rec):
    return np.array([c.goal for c in rec.cycles])


def camera_rates(goal_rows, dt, frame):
    """The camera's angular velocity (rad/s) between consecutive commanded joint rows (ZYX),
    by SciPy: rotvec(R(k+1) R(k)⁻¹)/dt in the base frame, rotvec(R(k)⁻¹ R(k+1))/dt in the
    camera's own."""
    r = Rotation.from_euler("ZYX", goal_rows)
    a, b = r[:-1], r[1:]
    step = b * a.inv() if frame == "base" else a.inv() * b
    return step.as_rotvec() / dt


# -- set_rate: the vector itself, in either frame -------------------------------------------------

OMEGA = st.tuples(*[st.floats(-40.0, 40.0)] * 3).filter(lambda w: np.linalg.norm(w) > 5.0)


@settings(
    max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(OMEGA, st.sampled_from(["base", "camera"]), st.sampled_from([(0, 0, 0), (30, -25, 20)]))
def test_set_rate_turns_the_camera_at_that_angular_velocity(record, omega_deg, frame, start_deg):
    """After the ramp, the commanded camera turns at ``omega`` about ``frame``'s axes, every
    component (SciPy). Catches a component dropped or swapped, a frame ignored, a rate scaled
    without cause (below the 120 °/s cap and every joint's speed limit here)."""
    with gimbalctl.open(
        gimbalctl.formats.config.default_config_path(), clock=simulator.VirtualClock()
    ) as g:
        rec = record(g)
        dt = 1 / g.config.control.rate_hz
        with g.live(thread=False) as live:
            live.set_joint_target(np.radians(start_deg))
            assert live.wait(5.0)
            for _ in range(45):  # 0.45 s: past the ramp (0.1 s to full acceleration)
                live.set_rate(omega_deg, frame=frame, degrees=True)
                live.step()
            rows = goals(rec)[-6:]
        measured = camera_rates(rows, dt, frame)
    want = np.tile(np.radians(omega_deg), (len(measured), 1))
    np.testing.assert_allclose(measured, want, atol=math.radians(0.5))


def test_set_rate_timeout_s_counts_from_the_call_not_from_the_cycle_that_took_it(gimbal, recorder):
    """The dead-man time runs from the call: a rate posted 0.3 s before the next cycle runs
    (the caller's thread held up) with timeout_s=0.5 brakes 0.5 s after the call. Catches a
    deadline counted from the cycle that took the command (0.8 s)."""
    with gimbal.live(thread=False) as live:
        live.step()
        called = gimbal.clock.now()
        live.set_rate((0.0, 0.0, 30.0), frame="base", degrees=True, timeout_s=0.5)
        gimbal.clock.sleep(0.3)
        while "stop" not in recorder.kinds():
            live.step()
            assert gimbal.clock.now() - called < 2.0
    braked = next(e.t for e in recorder.events if e.kind == "stop")
    period = 1 / gimbal.config.control.rate_hz
    assert 0.5 < braked - called <= 0.5 + 1.5 * period


def test_each_set_rate_call_restarts_the_dead_man_time(gimbal, recorder):
    """Calls every 0.1 s for 1 s with the default timeout (0.2 s) keep the camera turning;
    braking starts 0.2 s after the last one. Catches a deadline kept from the first call."""
    with gimbal.live(thread=False) as live:
        last = None
        for k in range(100):
            if k % 10 == 0:
                last = gimbal.clock.now()
                live.set_rate((0.0, 0.0, 20.0), frame="base", degrees=True)
            live.step()
        assert "stop" not in recorder.kinds()
        assert live.state().mode == "rate"
        while "stop" not in recorder.kinds():
            live.step()
    braked = next(e.t for e in recorder.events if e.kind == "stop")
    assert 0.2 < braked - last <= 0.2 + 1.5 / gimbal.config.control.rate_hz


# -- wait, stop ---------------------------------------------------------------------------------


def test_wait_without_a_timeout_waits_until_the_target_is_reached(gimbal):
    """``wait()`` (None: no limit) runs until arrival: True, the servos at the formula's
    ticks, and the clock advanced by the move's time. Catches None read as 0 (False at
    once) or as a short default."""
    with gimbal.live(thread=False) as live:
        t0 = gimbal.clock.now()
        live.set_target((150.0, 0.0, 0.0), degrees=True)
        assert live.wait() is True
        elapsed = gimbal.clock.now() - t0
        ticks = [gimbal.simulator.servo(i).present_position for i in IDS]
    assert ticks == [round(2048 + math.radians(150.0) * TICKS_PER_RAD), 2048, 2048]
    assert 1.0 < elapsed < 3.0


def test_stop_during_a_rate_brakes_to_rest_before_the_dead_man_time(gimbal, recorder):
    """A rate with a 10 s dead-man time, stopped after 0.4 s: at rest within the brake time
    (well under 10 s), mode idle. Catches stop() ignored in rate mode."""
    with gimbal.live(thread=False) as live:
        live.set_rate((0.0, 0.0, 60.0), frame="base", degrees=True, timeout_s=10.0)
        for _ in range(40):
            live.step()
        assert live.state().mode == "rate"
        live.stop()
        for _ in range(60):
            live.step()
        state = live.state()
    assert state.mode == "idle" and not state.moving
    v = np.diff(goals(recorder)[-5:], axis=0)
    assert np.all(v == 0.0)


def test_stop_during_a_planned_move_inside_live_ends_it_stopped(gimbal):
    """A planned move posted inside live control, then stop(): the move ends stopped,
    replaced by the stop, and the joints come to rest short of its goal. Catches stop()
    ignored while a planned move plays."""
    with gimbal.live(thread=False) as live:
        traj = gimbal.plan([gimbalctl.Quaternion.from_euler("ZYX", [150, 0, 0], degrees=True)])
        move = gimbal.cycle.planned(traj)
        gimbal.cycle.post("planned", move)
        for _ in range(40):
            live.step()
        live.stop()
        for _ in range(80):
            live.step()
        assert move.done and move.report.stopped and move.report.replaced_by == "stop"
        assert live.state().mode == "idle"
        yaw = gimbal.simulator.servo(1).present_position
    assert 2048 < yaw < round(2048 + math.radians(150.0) * TICKS_PER_RAD) - 100


# -- loop settings: the camera cap, the tolerance of a planned move, the Return Delay Time -----


def config_with(**control):
    from gimbalctl.formats.tomlreader import read_toml

    data = read_toml(gimbalctl.formats.config.default_config_path())
    data["control"].update(control)
    return parse_config(data, source="test")


@pytest.mark.parametrize("cap_deg_s", [45.0, 90.0])
def test_max_camera_speed_caps_a_single_axis_target_at_that_speed(record, cap_deg_s):
    """A yaw target 120° away: the commanded yaw speed peaks at the cap (not at the joint's
    180 °/s), and the move takes at least 120°/cap. Catches the cap ignored by targets, or
    one cap value used for another."""
    with gimbalctl.open(
        config_with(max_camera_speed_deg_s=cap_deg_s), clock=simulator.VirtualClock()
    ) as g:
        rec = record(g)
        dt = 1 / g.config.control.rate_hz
        with g.live(thread=False) as live:
            t0 = g.clock.now()
            live.set_target((120.0, 0.0, 0.0), degrees=True)
            assert live.wait(10.0)
            elapsed = g.clock.now() - t0
        speeds = np.abs(np.diff(goals(rec)[:, 0])) / dt
    assert math.degrees(speeds.max()) == pytest.approx(cap_deg_s, rel=0.01)
    assert elapsed >= 120.0 / cap_deg_s


@pytest.mark.parametrize("tolerance_deg", [0.5, 8.0])
def test_position_tolerance_deg_sets_when_a_planned_move_counts_as_arrived(tolerance_deg):
    """The yaw servo lags (Profile Velocity 55 °/s against a plan at up to 120 °/s): the
    planned move ends once it is within the tolerance. Catches the tolerance ignored by the
    planned source (the move would wait for the default 0.5°, or time out)."""
    with gimbalctl.open(
        config_with(position_tolerance_deg=tolerance_deg), clock=simulator.VirtualClock()
    ) as g:
        g.simulator.servo(1).poke(PROFILE_VELOCITY, 4, 40)  # 9.2 rev/min = 55 °/s
        traj = g.plan([gimbalctl.Quaternion.from_euler("ZYX", [90, 0, 0], degrees=True)])
        report = g.run(traj)
        final = math.degrees(report.final_error[0])
    assert final <= tolerance_deg
    if tolerance_deg > 1.0:
        assert final > 1.0  # it did end early, not at the default tolerance


@pytest.mark.parametrize("return_delay_us", [0, 100, 250 * 2])
def test_return_delay_us_is_written_to_every_servo(return_delay_us):
    """Catches ``return_delay_us`` ignored at connect: the Return Delay Time item (unit
    2 µs) of each simulated servo holds return_delay_us / 2."""
    with gimbalctl.open(
        config_with(return_delay_us=return_delay_us), clock=simulator.VirtualClock()
    ) as g:
        held = [g.simulator.servo(i).read(RETURN_DELAY_TIME, 1) for i in IDS]
    assert held == [return_delay_us // 2] * 3


# -- live(): on_close ---------------------------------------------------------------------------


def test_closing_live_control_lets_the_gimbal_start_it_again(gimbal):
    """LiveControl's ``on_close``: Gimbal forgets the closed loop, so ``live()`` starts a new
    one and a planned move outside live runs in the caller's thread again. Catches on_close
    not called (live() would say "already on")."""
    live = gimbal.live(thread=False)
    live.close()
    with gimbal.live(thread=False) as again:
        again.set_target((10.0, 0.0, 0.0), degrees=True)
        assert again.wait(3.0)
    report = gimbal.move_to((0.0, 0.0, 0.0), degrees=True)
    assert not report.stopped
