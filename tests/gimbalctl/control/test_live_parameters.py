"""Every public parameter of the live API and every loop setting of the config reaches the
control cycle: one test each, which fails if the loop ignored it.

Truth: the simulator's own servos and records (Present Position, the Bus Watchdog item of
the control table, the goals it accepted), docs/conventions.md's tick formula and the virtual clock.
``control.max_camera_speed_deg_s`` is covered by test_drifts.py (drift c).
"""

import math
import threading

import numpy as np
import pytest

import gimbalctl

TICKS_PER_RAD = 4096 / (2 * math.pi)
BUS_WATCHDOG = 98  # X series control table, 1 byte, unit 20 ms (e-Manual)
PROFILE_VELOCITY = 112  # X series, 4 bytes, unit 0.229 rev/min
IDS = (1, 2, 3)


def formula_ticks(angles_rad):
    return [round(2048 + a * TICKS_PER_RAD) for a in angles_rad]


def present(g):
    return [g.simulator.servo(i).present_position for i in IDS]


def test_set_target_degrees_is_read_as_degrees(gimbal):
    """Catches ``degrees=`` ignored: (30, -20, 10) as rad is refused (beyond one turn hint)
    or lands elsewhere; as degrees it lands on the formula's ticks."""
    with gimbal.live(thread=False) as live:
        live.set_target((30.0, -20.0, 10.0), degrees=True)
        assert live.wait(3.0)
        assert present(gimbal) == formula_ticks(np.radians([30.0, -20.0, 10.0]))
        live.set_target((0.3, -0.2, 0.1))  # the default: rad
        assert live.wait(3.0)
        assert present(gimbal) == formula_ticks([0.3, -0.2, 0.1])


def test_set_joint_target_goes_to_those_joint_angles(gimbal):
    """Catches joint angles read as an orientation or reordered: a pose where the IK's
    nearest branch would differ from the joints given is not needed, the ticks are exact."""
    joints = [-1.2, 0.4, 0.9]
    with gimbal.live(thread=False) as live:
        live.set_joint_target(joints)
        assert live.wait(3.0)
    assert present(gimbal) == formula_ticks(joints)


@pytest.mark.parametrize("frame, joint", [("base", 0), ("camera", 1)])
def test_set_rate_frame_picks_the_axes(gimbal, frame, joint):
    """With the camera rolled 90°, 20 °/s about z is yaw in the base frame and (minus)
    pitch in the camera frame. Catches ``frame=`` ignored (both would turn the same joint)."""
    with gimbal.live(thread=False) as live:
        live.set_joint_target(np.radians([0.0, 0.0, 90.0]))
        assert live.wait(3.0)
        for _ in range(30):
            live.set_rate((0.0, 0.0, 20.0), frame=frame, degrees=True)
            live.step()
        v = live.state().velocities
    assert abs(v[joint]) == pytest.approx(math.radians(20.0), abs=1e-6)
    assert abs(v[1 - joint]) == pytest.approx(0.0, abs=1e-6)


def test_set_rate_degrees_scales_the_rate(gimbal):
    """Catches ``degrees=`` ignored in set_rate: 10 (deg/s) read as rad/s would run into the
    speed limit; 0.1 rad/s without it is 0.1 rad/s."""
    with gimbal.live(thread=False) as live:
        for _ in range(30):
            live.set_rate((0.0, 0.0, 10.0), frame="base", degrees=True)
            live.step()
        assert live.state().velocities[0] == pytest.approx(math.radians(10.0))
        for _ in range(30):
            live.set_rate((0.0, 0.0, 0.1), frame="base")
            live.step()
        assert live.state().velocities[0] == pytest.approx(0.1)


@pytest.mark.parametrize("timeout_s", [None, 0.5, 1.0])
def test_set_rate_timeout_s_sets_the_dead_man_time(gimbal, recorder, timeout_s):
    """One call, then no more: braking starts after ``timeout_s`` (default 0.2 s) on the
    virtual clock, not before and not at the default. Catches ``timeout_s`` ignored."""
    with gimbal.live(thread=False) as live:
        called = gimbal.clock.now()
        live.set_rate((0.0, 0.0, 30.0), frame="base", degrees=True, timeout_s=timeout_s)
        while "stop" not in recorder.kinds():
            live.step()
            assert gimbal.clock.now() - called < 3.0
    braked = next(e.t for e in recorder.events if e.kind == "stop")
    expected = 0.2 if timeout_s is None else timeout_s
    period = 1 / gimbal.config.control.rate_hz
    assert expected < braked - called <= expected + 2 * period


def test_stop_brakes_and_holds(gimbal):
    """Catches ``stop()`` ignored: the target would be reached instead."""
    with gimbal.live(thread=False) as live:
        live.set_target((150.0, 0.0, 0.0), degrees=True)
        for _ in range(30):
            live.step()
        live.stop()
        for _ in range(100):
            live.step()
        assert live.state().mode == "idle" and not live.state().moving
        held = present(gimbal)
    assert 2048 < held[0] < formula_ticks([math.radians(150.0)])[0] - 100


def test_wait_timeout_returns_false_after_that_time_on_the_virtual_clock(gimbal):
    """A target 150° away takes over a second: wait(0.3) returns False 0.3 s later (virtual
    clock, within one period). Catches ``timeout`` ignored (waiting until arrival: True)."""
    with gimbal.live(thread=False) as live:
        live.set_target((150.0, 0.0, 0.0), degrees=True)
        t0 = gimbal.clock.now()
        assert live.wait(0.3) is False
        elapsed = gimbal.clock.now() - t0
        assert 0.3 <= elapsed <= 0.3 + 1.5 / gimbal.config.control.rate_hz
        assert live.wait(5.0) is True


def test_look_at_points_at_the_point(gimbal):
    """Catches ``look_at`` that ignores its point (see test_drifts for the SciPy check of
    the camera axis): two points, two different poses, each by plain trigonometry."""
    with gimbal.live(thread=False) as live:
        for point in ((1.0, 1.0, 0.0), (1.0, 0.0, -1.0)):
            live.look_at(point)
            assert live.wait(3.0)
            x, y, z = point
            yaw, pitch = math.atan2(y, x), -math.atan2(z, math.hypot(x, y))
            assert present(gimbal) == formula_ticks([yaw, pitch, 0.0])


def test_live_thread_true_runs_the_cycles_on_a_background_thread(gimbal):
    """Catches ``thread=`` ignored: threaded, the cycles run without step() on another
    thread (and step() refuses); stepped, no cycle runs until step()."""
    seen = []

    class Probe:
        def on_cycle(self, sample):
            seen.append(threading.current_thread())

        def on_health(self, t, health):
            pass

        def on_event(self, event):
            pass

    gimbal.telemetry.subscribe(Probe())
    with gimbal.live(thread=False) as live:
        gimbal.clock.sleep(0.5)
        assert live.cycles == 0 and not seen
        live.step()
        assert seen == [threading.current_thread()]
    seen.clear()
    with gimbal.live() as live:
        live.set_target((20.0, 0.0, 0.0), degrees=True)
        assert live.wait(5.0)
        with pytest.raises(gimbalctl.InputError, match="own thread"):
            live.step()
        threads = set(seen)
    assert threading.current_thread() not in threads and len(threads) == 1


# -- loop settings from the config ------------------------------------------------------------


@pytest.mark.parametrize("rate_hz", [50, 200])
def test_rate_hz_spaces_the_cycles_on_the_clock(open_sim, rate_hz):
    """Catches ``rate_hz`` ignored: cycles (telemetry) and the simulator's accepted Sync
    Writes are 1/rate_hz apart on the virtual clock."""
    g, rec = open_sim(rate_hz=rate_hz)
    with g.live(thread=False) as live:
        live.set_target((40.0, 0.0, 0.0), degrees=True)
        for _ in range(50):
            live.step()
    t = np.array([c.t for c in rec.cycles])
    assert np.diff(t) == pytest.approx(1 / rate_hz, abs=1e-9)
    writes = np.array([r.t for r in g.simulator.recorder.goals if r.servo_id == 1][-40:])
    assert np.median(np.diff(writes)) == pytest.approx(1 / rate_hz, rel=0.02)


@pytest.mark.parametrize("status_rate_hz", [2, 10, 25])
def test_status_rate_hz_sets_the_health_reads_per_cycle(open_sim, status_rate_hz):
    """100 cycles at 100 Hz (1 s) read health status_rate_hz times. Catches
    ``status_rate_hz`` ignored (the default 5 Hz would give 5)."""
    g, rec = open_sim(status_rate_hz=status_rate_hz)
    with g.live(thread=False) as live:
        for _ in range(100):
            live.step()
        assert len(rec.health) == status_rate_hz


@pytest.mark.parametrize("tolerance_deg", [0.5, 5.0])
def test_position_tolerance_deg_sets_when_wait_returns(open_sim, tolerance_deg):
    """The yaw servo's speed is capped in the simulator (Profile Velocity) so it lags its
    goals; wait() returns True once within the tolerance. Catches ``position_tolerance_deg``
    ignored: the larger tolerance returns earlier."""
    times = {}
    for tol in (0.5, tolerance_deg):
        g, _ = open_sim(position_tolerance_deg=tol)
        g.simulator.servo(1).poke(PROFILE_VELOCITY, 4, 40)  # 9.2 rev/min = 55 °/s
        with g.live(thread=False) as live:
            for _ in range(2):
                live.step()
            t0 = g.clock.now()
            live.set_target((90.0, 0.0, 0.0), degrees=True)
            assert live.wait(5.0)
            times[tol] = g.clock.now() - t0
            err = abs(present(g)[0] - formula_ticks([math.radians(90.0)])[0]) / TICKS_PER_RAD
            assert math.degrees(err) <= tol
    if tolerance_deg > 0.5:
        assert times[tolerance_deg] < times[0.5]


@pytest.mark.parametrize("settle_timeout_s", [0.5, 1.5])
def test_settle_timeout_s_is_how_long_a_blocked_servo_is_waited_for(open_sim, settle_timeout_s):
    """The yaw servo cannot reach its goal (its Profile Velocity set to 1 unit in the
    simulator's control table). The planned move raises ServoError about settle_timeout_s
    after its last sample, on the virtual clock. Catches ``settle_timeout_s`` ignored (the
    default 2 s)."""
    g, _ = open_sim(settle_timeout_s=settle_timeout_s)
    traj = g.plan([gimbalctl.Quaternion.from_euler("ZYX", [30.0, 0.0, 0.0], degrees=True)])
    g.simulator.servo(1).poke(PROFILE_VELOCITY, 4, 1)  # 0.229 rev/min = 1.4 °/s: never there
    t0 = g.clock.now()
    with pytest.raises(gimbalctl.ServoError, match="yaw") as info:
        g.run(traj)
    assert info.value.servo_id == 1
    after_last_sample = g.clock.now() - t0 - traj.duration
    period = 1 / g.config.control.rate_hz
    assert after_last_sample == pytest.approx(settle_timeout_s, abs=3 * period)


def test_watchdog_ms_is_the_bus_watchdog_armed_during_live(open_sim):
    """The Bus Watchdog item (98, unit 20 ms) of every simulated servo holds watchdog_ms/20
    while live control runs, also after a planned move inside it, and 0 after. Catches
    ``watchdog_ms`` ignored, and a planned move that disarms live control's watchdog."""
    for watchdog_ms in (60, 200):
        g, _ = open_sim(watchdog_ms=watchdog_ms)

        def armed(g=g):
            return [g.simulator.servo(i).read(BUS_WATCHDOG, 1) for i in IDS]

        assert armed() == [0, 0, 0]
        with g.live(thread=False) as live:
            live.step()
            assert armed() == [watchdog_ms // 20] * 3
            g.move_to((10.0, 0.0, 0.0), degrees=True)
            assert armed() == [watchdog_ms // 20] * 3
            live.step()
        assert armed() == [0, 0, 0]
