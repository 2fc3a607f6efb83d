"""What the control cycle reports about a planned move and about itself: a move's own late
cycles and bus counters, Ctrl-C during a planned move, the snapshot's ``moving`` while a servo
lags, a fault event's details and the wrong-rate message (issue 26: these survived mutation).

Truth: the simulator (its servos, its fault injection, its accepted goals), the virtual clock,
the configured limits, docs/control.md's rules (a Ctrl-C brakes every joint to rest through
the same cycle, jerk-limited, holds and re-raises).
"""

from __future__ import annotations

import contextlib
import math

import numpy as np
import pytest

import gimbalctl

Q = gimbalctl.Quaternion


def stall_reads(gimbal, stalls):
    """The cycle's read of present positions sleeps ``stalls[k]`` s (virtual) at its k-th
    call."""
    real, calls = gimbal.bus.read_position_list, []

    def read():
        k = len(calls)
        calls.append(k)
        if k < len(stalls) and stalls[k]:
            gimbal.clock.sleep(stalls[k])
        return real()

    gimbal.bus.read_position_list = read


def test_a_moves_report_counts_its_own_late_cycles_and_bus_retries(gimbal):
    """A first move with two late cycles and a lost reply, then a clean one: the second's
    report has 0 late steps and no retries or timeouts. Catches counts since connect
    reported as the move's, or the counters before the move added instead of taken off."""
    period = 1 / gimbal.config.control.rate_hz
    stall_reads(gimbal, [0] * 10 + [3 * period] + [0] * 10 + [3 * period])
    gimbal.simulator.faults.drop_reply(nth=15)
    first = gimbal.move_to((40.0, 0.0, 0.0), degrees=True)
    assert first.late_steps == 2
    assert first.bus["retries"] >= 1 and first.bus["timeouts"] >= 1
    second = gimbal.move_to((0.0, 0.0, 0.0), degrees=True)
    assert second.late_steps == 0
    assert second.bus == {"retries": 0, "timeouts": 0, "corrupt": 0, "watchdog_rearms": 0}


def test_ctrl_c_during_a_planned_move_brakes_to_rest_jerk_limited_and_reraises(gimbal, recorder):
    """KeyboardInterrupt at step 40 of a 150° yaw move: re-raised, after the cycle braked
    every joint to rest within the limits (speed, acceleration, jerk from the commanded
    goals) short of the goal, with a "stop" event at the step. Catches a Ctrl-C path that
    crashes (a wrong argument), that jumps to rest, or that leaves the joints moving."""
    traj = gimbal.plan([Q.from_euler("ZYX", [150, 0, 0], degrees=True)])

    def interrupt(step, t, ticks):
        if step == 40:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt, match=r"^$"):  # the bare interrupt, re-raised
        gimbal.run(traj, on_step=interrupt)
    stop = [e for e in recorder.events if e.kind == "stop"]
    assert len(stop) == 1 and stop[0].data["step"] == 40
    assert stop[0].t == pytest.approx(recorder.cycles[40].t, abs=1.5e-2)
    goals = np.array([c.goal for c in recorder.cycles])
    dt = 1 / gimbal.config.control.rate_hz
    v = np.diff(goals, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    j = np.diff(a, axis=0) / dt
    g = gimbal.geometry
    assert np.all(np.abs(v) <= g.max_speeds * (1 + 1e-9))
    assert np.all(np.abs(a) <= g.max_accels * (1 + 1e-9))
    assert np.all(np.abs(j) <= g.jerk_limits * (1 + 1e-9))
    assert gimbal.cycle.motion.at_rest and gimbal.cycle.source.mode == "idle"
    assert abs(v[-1][0]) < abs(v[41][0])  # yaw slowed down from the interrupt
    yaw = gimbal.simulator.servo(1).present_position
    assert 2048 + 200 < yaw < round(2048 + math.radians(150) * 4096 / (2 * math.pi)) - 100
    assert len(goals) > 45  # it braked over several cycles, it did not stop dead


def test_the_snapshot_is_moving_while_a_servo_lags_the_commanded_rest(gimbal):
    """The command has reached the target at rest, the yaw servo (Profile Velocity 55 °/s)
    has not: ``state().moving`` stays True until the servo is within the tolerance. Catches
    ``moving`` that only looks at the command."""
    gimbal.simulator.servo(1).poke(112, 4, 40)  # Profile Velocity, 0.229 rev/min units
    with gimbal.live(thread=False) as live:
        live.set_joint_target(np.radians([90.0, 0.0, 0.0]))
        seen = []
        for _ in range(300):
            live.step()
            s = live.state()
            commanded_rest = np.allclose(s.goal, np.radians([90.0, 0, 0]), atol=1e-9) and (
                np.allclose(s.velocities, 0.0, atol=1e-9)
            )
            seen.append((commanded_rest, s.moving))
            if commanded_rest and not s.moving:
                break
    lagging = [moving for rest, moving in seen if rest]
    assert lagging[0] is True  # the command at rest, the servo still on its way
    assert lagging[-1] is False


def test_a_fault_event_names_the_error_and_the_servo(gimbal, recorder):
    """A servo that falls silent mid-live: the "fault" event carries the error's type name
    and the servo's ID (a recording's report shows them). Catches either left out."""
    with gimbal.live(thread=False) as live:
        live.set_target((60.0, 0.0, 0.0), degrees=True)
        for _ in range(10):
            live.step()
        gimbal.simulator.faults.silence(3)
        with pytest.raises(gimbalctl.GimbalError, match=r"servo ID 3: .*no status packet") as info:
            for _ in range(20):
                live.step()
    fault = next(e for e in recorder.events if e.kind == "fault")
    assert fault.data["error"] == type(info.value).__name__
    assert fault.data["servo_id"] == 3 == info.value.servo_id


def test_a_trajectory_planned_at_another_rate_is_refused_naming_both_rates(open_sim):
    """A plan sampled at 50 Hz handed to the 100 Hz cycle: InputError naming 50 Hz and
    100 Hz. Catches the message computing the plan's rate from the wrong samples."""
    slow, _ = open_sim(rate_hz=50)
    traj = slow.plan([Q.from_euler("ZYX", [30, 0, 0], degrees=True)])
    fast, _ = open_sim()
    with pytest.raises(
        gimbalctl.InputError, match=r"sampled at 50 Hz, the control cycle runs at 100 Hz"
    ):
        fast.run(traj)


@pytest.mark.e2e
def test_a_script_that_exits_with_live_control_still_on_does_not_hang():
    """A user script leaves ``live()`` open and returns: the interpreter exits (the cycle's
    thread must not keep the process alive, turning the gimbal on forever; the armed Bus
    Watchdog then stops the servos). Bounded wait; a hang fails the test."""
    import subprocess
    import sys
    from pathlib import Path

    sim = Path(__file__).resolve().parents[3] / "config" / "sim.toml"
    script = (
        "import gimbalctl\n"
        f"g = gimbalctl.open({str(sim)!r})\n"
        "live = g.live()\n"
        "live.set_target((20.0, 0.0, 0.0), degrees=True)\n"
        "print('started', flush=True)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=30, check=False
    )
    assert proc.stdout == "started\n", proc.stderr


def test_a_fault_during_a_posted_planned_move_is_kept_on_the_move(gimbal):
    """A servo latches an overload while a planned move plays inside live: the move ends
    (``done``) keeping that error and its report's fault, for the planned move's caller
    (docs/control.md: the error is kept and raised at the planned move's call). Catches the
    error dropped from the move (a waiter would see a move that ended without a reason)."""
    live = gimbal.live(thread=False)
    move = gimbal.cycle.planned(gimbal.plan([Q.from_euler("ZYX", [60, 0, 0], degrees=True)]))
    gimbal.cycle.post("planned", move)
    for _ in range(5):
        live.step()
    gimbal.simulator.faults.overload(2)
    with pytest.raises(gimbalctl.ServoError, match="servo ID 2"):
        for _ in range(20):
            live.step()
    assert move.done
    assert isinstance(move.error, gimbalctl.ServoError) and move.error.servo_id == 2
    assert move.report.fault == str(move.error)
    with contextlib.suppress(gimbalctl.GimbalError):
        live.close()
