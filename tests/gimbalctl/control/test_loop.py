"""LiveControl on the in-process simulator, stepped on its virtual clock (thread=False).

Truth: the goal ticks the simulator recorded (its own recorder, written from the e-Manual),
docs/conventions.md's tick formula, the configured limits, and Ruckig's own trajectories.
"""

import math
import time
import tracemalloc

import numpy as np
import pytest
from ruckig import InputParameter, Ruckig, Trajectory

import gimbalctl

TICKS_PER_RAD = 4096 / (2 * math.pi)
PRESENT_POSITION = 132


def expected_ticks(angles_deg):
    return [round(2048 + math.radians(a) * TICKS_PER_RAD) for a in angles_deg]


def held_ticks(g):
    return [g.simulator.servo(i).read(PRESENT_POSITION, 4, signed=True) for i in (1, 2, 3)]


def goal_rows(g, since=0):
    """The simulator's recorded goals as rows of (servo 1, 2, 3) ticks, one per Sync Write."""
    goals = list(g.simulator.recorder.goals)[since:]
    rows = [[r.position for r in goals[k : k + 3]] for k in range(0, len(goals) - 2, 3)]
    assert all([r.servo_id for r in goals[k : k + 3]] == [1, 2, 3] for k in range(0, len(goals), 3))
    return np.array(rows)


def test_set_target_in_degrees_arrives_at_the_ticks_of_the_formula(gimbal):
    with gimbal.live(thread=False) as live:
        live.set_target((30.0, -20.0, 10.0), degrees=True)
        assert live.wait(3.0)
        state = live.state()
        assert held_ticks(gimbal) == expected_ticks([30, -20, 10])
        assert not state.moving and state.mode == "target"
        assert np.degrees(state.joints) == pytest.approx([30, -20, 10], abs=0.1)
        ypr = state.orientation.as_euler("ZYX", degrees=True)
        assert ypr == pytest.approx([30, -20, 10], abs=0.1)


def test_a_quaternion_target_and_a_joint_target(gimbal):
    with gimbal.live(thread=False) as live:
        live.set_target(gimbalctl.Quaternion.from_euler("ZYX", [-45, 30, 0], degrees=True))
        assert live.wait(3.0)
        assert held_ticks(gimbal) == expected_ticks([-45, 30, 0])
        live.set_joint_target(np.radians([10.0, 5.0, -20.0]))
        assert live.wait(3.0)
        assert held_ticks(gimbal) == expected_ticks([10, 5, -20])


def test_radians_beyond_one_turn_are_refused_with_a_hint_and_nothing_moves(gimbal):
    before = len(gimbal.simulator.recorder.goals)
    with pytest.raises(gimbalctl.InputError, match=r"beyond one turn.*degrees=True"):
        gimbal.move_to((0, 120, 0))
    assert len(gimbal.simulator.recorder.goals) == before
    report = gimbal.move_to((0, 20, 0), degrees=True)
    assert not report.stopped and held_ticks(gimbal) == expected_ticks([0, 20, 0])
    with gimbal.live(thread=False) as live:
        with pytest.raises(gimbalctl.InputError, match=r"set_target.*degrees=True"):
            live.set_target((0, 120, 0))
        with pytest.raises(gimbalctl.InputError, match=r"set_rate.*degrees=True"):
            live.set_rate((0, 0, 30))


def test_bad_and_unreachable_targets_raise_at_the_call_and_the_motion_carries_on(gimbal):
    with gimbal.live(thread=False) as live:
        live.set_target((40.0, 10.0, 0.0), degrees=True)
        for _ in range(10):
            live.step()
        with pytest.raises(gimbalctl.InputError, match="finite"):
            live.set_target((math.nan, 0.0, 0.0))
        with pytest.raises(gimbalctl.LimitError, match="pitch") as info:
            live.set_joint_target(np.radians([0.0, 120.0, 0.0]))
        assert info.value.joint == "pitch"
        with pytest.raises(gimbalctl.InputError, match="3 finite joint angles"):
            live.set_joint_target([0.0, 1.0])
        with pytest.raises(gimbalctl.InputError, match="frame"):
            live.set_rate((0, 0, 0.1), frame="world")
        with pytest.raises(gimbalctl.InputError, match="timeout_s"):
            live.set_rate((0, 0, 0.1), timeout_s=0)
        assert live.wait(3.0)
        assert held_ticks(gimbal) == expected_ticks([40, 10, 0])


def test_latest_target_wins(gimbal, recorder):
    with gimbal.live(thread=False) as live:
        for yaw in range(-50, 51, 5):
            live.set_target((yaw, 0.0, 0.0), degrees=True)
        assert live.wait(3.0)
        assert held_ticks(gimbal) == expected_ticks([50, 0, 0])
        retargets = [e for e in recorder.events if e.kind == "retarget"]
        assert len(retargets) == 1 and retargets[0].data["joints_deg"][0] == pytest.approx(50)


def test_retargeting_at_random_instants_keeps_every_limit_and_never_stops(gimbal, recorder):
    geometry = gimbal.geometry
    rng = np.random.default_rng(10)
    switches = sorted(rng.choice(np.arange(5, 400), size=20, replace=False).tolist())
    start = len(gimbal.simulator.recorder.goals)
    with gimbal.live(thread=False) as live:
        for k in range(420):
            if k in switches:
                live.set_target(rng.uniform([-150, -80, -120], [150, 80, 120]), degrees=True)
            live.step()
        live.wait(5.0)
    goals = np.array([c.goal for c in recorder.cycles if c.source == "live"])
    ticks = goal_rows(gimbal, start)
    dt = gimbal.config.control.rate_hz**-1
    # the simulator received exactly the rounded goals, and their range is respected
    assert np.array_equal(ticks[: len(goals)], np.rint(2048 + goals * TICKS_PER_RAD))
    lo, hi = zip(*gimbal.tick_limits.values(), strict=True)
    assert np.all((ticks >= lo) & (ticks <= hi))
    v = np.diff(goals, axis=0) / dt
    a = np.diff(goals, 2, axis=0) / dt**2
    j = np.diff(goals, 3, axis=0) / dt**3
    ratios = [
        np.max(np.abs(x) / lim)
        for x, lim in (
            (v, geometry.max_speeds),
            (a, geometry.max_accels),
            (j, geometry.jerk_limits),
        )
    ]
    assert max(ratios) <= 1.0 + 1e-9, ratios
    # the motion really used the limits: a joint's speed limit, or the camera speed cap that
    # the joints' speeds share (their sum bounds the camera's angular speed)
    cap = gimbal.config.control.max_camera_speed
    assert np.max(np.abs(v).sum(axis=1)) <= cap * (1 + 1e-9)
    assert max(ratios[0], np.max(np.abs(v).sum(axis=1)) / cap) > 0.9
    # the simulator's ticks: the same limits up to the rounding of one tick per sample
    tick = 1 / TICKS_PER_RAD
    assert np.all(np.abs(np.diff(ticks, axis=0)) * tick / dt <= geometry.max_speeds + tick / dt)
    # no stop at a switch: the speed just after a switch is continuous with the one before
    cycle_of = {round(c.t, 9): i for i, c in enumerate(recorder.cycles)}
    events = [e for e in recorder.events if e.kind == "retarget"]
    assert len(events) == 20
    for e in events:
        i = cycle_of[round(e.t, 9)]
        if 2 <= i < len(v):
            before, after = v[i - 2], v[i - 1]
            assert np.all(np.abs(after - before) <= geometry.max_accels * dt + 1e-9)
            if np.linalg.norm(before) > 0.5:
                assert np.linalg.norm(after) > 0.5 * np.linalg.norm(before) - 1e-9


def test_rest_to_rest_duration_is_ruckigs_own(open_sim):
    """Without a camera speed cap (with one, the joints share it: see test_camera_cap)."""
    gimbal, recorder = open_sim(max_camera_speed_deg_s=0)
    geometry = gimbal.geometry
    target = np.radians([80.0, -40.0, 30.0])
    with gimbal.live(thread=False) as live:
        start = np.array(live.state().goal)
        live.set_joint_target(target)
        assert live.wait(5.0)
    inp = InputParameter(3)
    inp.current_position, inp.target_position = start.tolist(), target.tolist()
    inp.max_velocity = geometry.max_speeds.tolist()
    inp.max_acceleration = geometry.max_accels.tolist()
    inp.max_jerk = geometry.jerk_limits.tolist()
    traj = Trajectory(3)
    Ruckig(3).calculate(inp, traj)
    goals = np.array([c.goal for c in recorder.cycles])
    moving = np.flatnonzero(np.any(np.abs(goals - target) > 1e-12, axis=1))
    cycles = moving[-1] - moving[0] + 2  # from the first cycle to the first one at the target
    assert cycles == math.ceil(traj.duration * gimbal.config.control.rate_hz - 1e-9)


def run_with_retarget(open_sim, retarget_at, cycles=80):
    """Cycles of a fresh gimbal moving to yaw 150°, retargeted to yaw -60° before cycle
    ``retarget_at`` (None: never); its telemetry samples and the simulator's goal records.
    Without the camera speed cap: under it, yaw levels off at the cap with the same jerk that
    the retarget's brake starts with, so the first changed goal would come later."""
    g, rec = open_sim(max_camera_speed_deg_s=0)
    called = None
    with g.live(thread=False) as live:
        live.set_target((150.0, 0.0, 0.0), degrees=True)
        for k in range(cycles):
            if k == retarget_at:
                g.clock.sleep(0.0037)  # the call lands between two cycles
                called = g.clock.now()
                live.set_target((-60.0, 0.0, 0.0), degrees=True)
            live.step()
    return rec.cycles, list(g.simulator.recorder.goals), called


@pytest.mark.parametrize("retarget_at", [3, 17, 45])
def test_a_set_target_changes_the_goal_of_the_very_next_cycle(open_sim, retarget_at):
    """Against a twin run without the call (the simulator is deterministic on its clock)."""
    twin, _, _ = run_with_retarget(open_sim, None)
    cycles, goals, called = run_with_retarget(open_sim, retarget_at)
    changed = [
        k
        for k, (a, b) in enumerate(zip(cycles, twin, strict=False))
        if not np.array_equal(a.goal, b.goal)
    ]
    assert changed[0] == retarget_at  # the first cycle after the call
    assert 0 < cycles[retarget_at].t - called <= 0.01  # within one period, on the sim clock
    written = [r.t for r in goals if r.servo_id == 1 and r.t >= called]
    assert 0 < written[0] - called <= 0.01 + 1e-3  # the Sync Write of that cycle
    # jerk-limited: the change in one cycle is far below a tick (J dt³/6 = 0.014 tick); it
    # passes one tick within 5 cycles (J (5 dt)³/6 = 1.7 ticks) where the old path had no jerk
    ticks = [c.goal_ticks[0] for c in cycles]
    twin_ticks = [c.goal_ticks[0] for c in twin]
    first_tick = next(k for k, (a, b) in enumerate(zip(ticks, twin_ticks, strict=True)) if a != b)
    assert retarget_at <= first_tick <= retarget_at + 4
    assert [r.position for r in goals if r.servo_id == 1][-len(cycles) :] == ticks


def test_rate_mode_turns_the_right_way_and_the_dead_man_stops_it(gimbal, recorder):
    geometry = gimbal.geometry
    with gimbal.live(thread=False) as live:
        for _ in range(30):
            live.set_rate((0.0, 0.0, 30.0), frame="base", degrees=True)
            live.step()
        state = live.state()
        assert state.mode == "rate" and state.velocities[0] == pytest.approx(math.radians(30))
        assert state.velocities[1:] == pytest.approx([0, 0], abs=1e-9)
        last_call = gimbal.clock.now()
        while live.state().mode != "idle":
            live.step()
        stopped = live.state().t
        brake = (
            math.radians(30) / geometry.max_accels[0]
            + geometry.max_accels[0] / geometry.jerk_limits[0]
        )
        assert stopped - last_call <= 0.2 + brake + 2 / gimbal.config.control.rate_hz
        assert live.state().velocities == pytest.approx([0, 0, 0], abs=1e-9)
        assert "stop" in recorder.kinds()
        assert live.wait(2.0)
    assert held_ticks(gimbal)[0] > 2048  # positive yaw rate about the base z axis


def test_camera_frame_rate_is_about_the_cameras_axes(gimbal):
    with gimbal.live(thread=False) as live:
        live.set_joint_target(np.radians([0.0, 0.0, 90.0]))  # camera rolled 90°
        assert live.wait(3.0)
        for _ in range(20):
            live.set_rate((0.0, 0.0, 20.0), frame="camera", degrees=True)  # camera z = base -y
            live.step()
        v = live.state().velocities
    assert v[1] == pytest.approx(math.radians(-20.0), abs=1e-6)  # pitch, not yaw
    assert v[0] == pytest.approx(0.0, abs=1e-6)


def test_rate_into_a_joint_limit_brakes_there_and_reports_it(gimbal, recorder):
    hi = gimbal.tick_limits[1][1]
    with gimbal.live(thread=False) as live:
        for _ in range(300):
            live.set_rate((0.0, 0.0, 170.0), frame="base", degrees=True)
            live.step()
        state = live.state()
        assert state.at_limit == (True, False, False)
        assert state.velocities == pytest.approx([0, 0, 0], abs=1e-9)
        assert "limit" in recorder.kinds()
    yaw = [r.position for r in gimbal.simulator.recorder.goals if r.servo_id == 1]
    assert max(yaw) <= hi and max(yaw) >= hi - 2


def test_stop_brakes_to_rest_and_holds(gimbal):
    with gimbal.live(thread=False) as live:
        live.set_target((150.0, 0.0, 0.0), degrees=True)
        for _ in range(40):
            live.step()
        assert live.state().moving
        live.stop()
        for _ in range(60):
            live.step()
        state = live.state()
        assert state.mode == "idle" and not state.moving
        held = held_ticks(gimbal)
        assert 2048 < held[0] < expected_ticks([150, 0, 0])[0]
        gimbal.clock.sleep(1.0)
        assert held_ticks(gimbal) == held


def test_a_fault_in_the_loop_stops_the_servos_and_is_raised_at_the_next_call(gimbal, recorder):
    live = gimbal.live(thread=False)
    live.set_target((120.0, 50.0, 0.0), degrees=True)
    for _ in range(20):
        live.step()
    gimbal.simulator.faults.silence(2)
    with pytest.raises(gimbalctl.BusTimeoutError, match=r"servo ID 2") as info:
        for _ in range(50):
            live.step()
    assert info.value.servo_id == 2
    assert "fault" in recorder.kinds()
    assert live.state().fault is not None and "ID 2" in live.state().fault
    with pytest.raises(gimbalctl.BusTimeoutError, match="ID 2"):
        live.set_target((0.0, 0.0, 0.0))
    before = {i: gimbal.simulator.servo(i).present_position for i in (1, 3)}
    gimbal.clock.sleep(1.0)
    assert {i: gimbal.simulator.servo(i).present_position for i in (1, 3)} == before
    live.close()  # already raised: close does not raise it again


def test_a_fault_in_the_background_thread_reaches_the_caller(gimbal):
    live = gimbal.live()
    live.set_target((100.0, 0.0, 0.0), degrees=True)
    gimbal.simulator.faults.silence(3)
    with pytest.raises(gimbalctl.BusTimeoutError, match="ID 3"):
        live.wait(10.0)
    with pytest.raises(gimbalctl.BusTimeoutError, match="ID 3"):
        live.stop()
    live.close()


def test_threaded_loop_follows_and_closes_cleanly(gimbal):
    with gimbal.live() as live:
        live.set_target((-30.0, 15.0, 5.0), degrees=True)
        assert live.wait(5.0)
        with pytest.raises(gimbalctl.InputError, match="own thread"):
            live.step()
    assert held_ticks(gimbal) == expected_ticks([-30, 15, 5])
    with pytest.raises(gimbalctl.InputError, match="closed"):
        live.set_target((0.0, 0.0, 0.0))


def test_only_one_live_loop_and_planned_moves_run_inside_it(gimbal):
    """Issue 20: a planned move inside live() used to raise "close() it first"; now the one
    control cycle plays it (here in the caller's thread: thread=False) and live goes on."""
    with gimbal.live(thread=False) as live:
        with pytest.raises(gimbalctl.InputError, match="already on"):
            gimbal.live()
        report = gimbal.move_to((0.1, 0.0, 0.0))
        assert not report.stopped
        assert held_ticks(gimbal) == expected_ticks([math.degrees(0.1), 0, 0])
        bus_watchdog = 98  # e-Manual: Bus Watchdog, RAM, 1 byte, unit 20 ms
        watchdog = [gimbal.simulator.servo(i).read(bus_watchdog, 1) for i in (1, 2, 3)]
        assert watchdog == [5, 5, 5]  # still armed (100 ms) for the rest of the live session
        live.set_target((-10.0, 0.0, 0.0), degrees=True)
        assert live.wait(3.0)
        assert held_ticks(gimbal) == expected_ticks([-10, 0, 0])
    gimbal.move_to((0.1, 0.0, 0.0))  # after close, outside live control as before


def test_move_to_without_waiting_returns_a_handle_to_wait_on_or_cancel(gimbal):
    handle = gimbal.move_to((20.0, 10.0, 0.0), degrees=True, wait=False)
    assert handle.wait(5.0) and handle.done
    assert held_ticks(gimbal) == expected_ticks([20, 10, 0])
    first = gimbal.move_to((-100.0, 10.0, 0.0), degrees=True, wait=False)
    second = gimbal.move_to((100.0, 10.0, 0.0), degrees=True, wait=False)
    assert first.superseded and not first.wait(1.0)
    second.cancel()
    assert second.wait(5.0)
    assert held_ticks(gimbal)[0] < expected_ticks([100, 0, 0])[0]
    with pytest.raises(gimbalctl.InputError, match="need wait=True"):
        gimbal.move_to((0.0, 0.0, 0.0), duration=2.0, wait=False)
    report = gimbal.move_to((0.0, 0.0, 0.0))  # a planned move ends the background loop
    assert not report.stopped and held_ticks(gimbal) == expected_ticks([0, 0, 0])


def test_every_cycle_is_published_as_a_live_sample(gimbal, recorder):
    with gimbal.live(thread=False) as live:
        live.set_target((10.0, 0.0, 0.0), degrees=True)
        for _ in range(30):
            live.step()
    samples = recorder.cycles
    assert len(samples) >= 30 and {s.source for s in samples} == {"live"}
    assert all(s.present is not None and s.goal_ticks.shape == (3,) for s in samples)
    assert np.all(np.diff([s.t for s in samples]) > 0)
    assert recorder.health and set(recorder.health[0][1]) == {1, 2, 3}


def test_a_flood_of_targets_keeps_memory_flat_and_the_latest_wins(gimbal):
    rng = np.random.default_rng(1)
    targets = rng.uniform([-90, -45, -45], [90, 45, 45], size=(10_000, 3))
    gimbal.simulator.recorder.enabled = False  # the simulator's own record would grow
    with gimbal.live(thread=False) as live:
        tracemalloc.start()
        for k in range(0, 10_000, 10):  # ten targets per 10 ms cycle: 1 kHz
            for target in targets[k : k + 10]:
                live.set_target(target, degrees=True)
            live.step()
            if k == 2_000:
                early = tracemalloc.get_traced_memory()[0]
        late = tracemalloc.get_traced_memory()[0]
        tracemalloc.stop()
        assert late - early < 200_000, (early, late)
        assert live.wait(5.0)
    assert held_ticks(gimbal) == expected_ticks(targets[-1])


def test_threaded_wait_right_after_set_target_waits_for_that_target(gimbal):
    """A cycle in progress while a target is posted must not report the old arrival."""
    rng = np.random.default_rng(5)
    with gimbal.live() as live:
        for _ in range(8):
            target = rng.uniform([-90, -45, -45], [90, 45, 45])
            live.set_target(target, degrees=True)
            assert live.wait(5.0)
            assert held_ticks(gimbal) == expected_ticks(target)


def test_a_cycle_in_progress_does_not_report_an_arrival_for_a_newer_command(gimbal):
    """Deterministic form of the race above: a target posted while a cycle runs (here from
    an observer, which runs inside the cycle) is not 'arrived' by that cycle's end state."""
    live = gimbal.live(thread=False)
    seen = []

    class Probe:
        def on_cycle(self, sample):
            if not seen:
                live.set_target((60.0, 0.0, 0.0), degrees=True)
            seen.append(live.wait(0.0))

        def on_health(self, t, health):
            pass

        def on_event(self, event):
            pass

    gimbal.telemetry.subscribe(Probe())
    live.step()
    live.step()
    assert seen == [False, False]
    live.close()


def test_a_stall_between_write_and_read_that_trips_the_watchdog_is_recovered(gimbal, recorder):
    """A host descheduled for 150 ms right after a Sync Write (seen under load: the servos'
    Bus Watchdog tripped and they ignored every later goal) is re-armed and the move goes on."""
    real_read = gimbal.bus.read_position_list
    stalls = []

    def stalled_read():
        if len(stalls) == 1:
            gimbal.clock.sleep(0.15)  # longer than watchdog_ms = 100: the servos trip
        stalls.append(gimbal.clock.now())
        return real_read()

    with gimbal.live(thread=False) as live:
        live.set_target((50.0, 0.0, 0.0), degrees=True)
        live.step()
        gimbal.bus.read_position_list = stalled_read
        assert live.wait(5.0)
        assert live.watchdog_rearms == 1 and "watchdog" in recorder.kinds()
    assert held_ticks(gimbal) == expected_ticks([50, 0, 0])


def test_a_stall_awaiting_a_reply_then_another_before_the_next_write_is_recovered(gimbal):
    """Seen under load (MAVLink bench and e2e tests, load 13-16): the host descheduled 40 ms
    while a Sync Read's reply was awaited, then 65 ms before the next Sync Write. The servos
    heard nothing for 105 ms (> watchdog_ms = 100) and tripped; the silence check measured
    only 65 ms from the end of the read, so nothing re-armed and every later goal was
    ignored, with no fault. The silence is counted from when the packet went out."""
    bus, clock = gimbal.bus, gimbal.clock
    port = bus.link.require_port()
    real_read, real_write, real_port_read = bus.read_position_list, bus.write_goals, port.readPort
    reads, stall = [0], {"reply": False, "write": False}

    def read_port(length):
        if stall["reply"]:
            stall["reply"] = False
            clock.sleep(0.040)  # after the Sync Read went out, before its reply is read
        return real_port_read(length)

    def read_positions():
        reads[0] += 1
        stall["reply"] = reads[0] == 5
        out = real_read()
        stall["write"] = reads[0] == 5
        return out

    def write_goals(ticks):
        if stall["write"]:
            stall["write"] = False
            clock.sleep(0.065)  # and again before the next Sync Write
        return real_write(ticks)

    with gimbal.live(thread=False) as live:
        live.set_target((50.0, 0.0, 0.0), degrees=True)
        port.readPort, bus.read_position_list, bus.write_goals = (
            read_port,
            read_positions,
            write_goals,
        )
        arrived = live.wait(5.0)
        tripped = [gimbal.simulator.servo(i).watchdog_tripped for i in (1, 2, 3)]
        assert arrived and reads[0] > 5, f"servos tripped: {tripped}"
        assert bus.stats.watchdog_rearms >= 1
    assert held_ticks(gimbal) == expected_ticks([50, 0, 0])


def test_a_fault_never_waited_on_is_raised_by_gimbal_close_and_the_port_released(gimbal):
    handle = gimbal.move_to((120.0, 0.0, 0.0), degrees=True, wait=False)
    gimbal.simulator.faults.silence(1)
    deadline = time.monotonic() + 60.0
    while not handle.live.closed:  # the background loop runs into the fault on its own
        assert time.monotonic() < deadline, "no fault within 60 s"
        handle.live.state()
    with pytest.raises(gimbalctl.BusTimeoutError, match="ID 1"):
        gimbal.close()
    with pytest.raises(gimbalctl.InputError, match="not connected"):
        gimbal.bus  # noqa: B018
