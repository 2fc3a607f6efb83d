"""A recorded planned move read back with the ``mcap`` reader, checked against the simulator's
truth (the goals it received, its servos' present positions) and SciPy's rotations."""

import json

import numpy as np
import pytest
from mcap.reader import make_reader
from scipy.spatial.transform import Rotation

import gimbalctl

TARGETS = [[30.0, 10.0, 0.0], [-20.0, -5.0, 8.0]]


def quats(*ypr):
    return [gimbalctl.Quaternion.from_euler("ZYX", a, degrees=True) for a in ypr]


def record_move(g, path, targets=TARGETS):
    """Plan, then run while recording; returns (trajectory, per step: the present ticks the
    driver read, the simulator's servos' own present positions just after the read)."""
    traj = g.plan(quats(*targets))
    read, truth = [], []

    def on_step(step, t, ticks):
        read.append(ticks.copy())
        truth.append([g.simulator.servo(i).present_position for i in g.config.servo_ids])

    with g.record(path):
        g.run(traj, on_step=on_step, step_ticks=True)
    return traj, np.array(read), np.array(truth)


def test_every_cycle_is_recorded_with_the_plans_goals_and_the_servos_positions(sim, tmp_path):
    path = tmp_path / "move.mcap"
    start = len(sim.simulator.recorder.goals)
    traj, read, truth = record_move(sim, path)
    rec = gimbalctl.read_recording(path)
    n = len(traj.t)
    assert sim.last_report.steps == n
    assert rec.counts["/gimbal/cycle"] == rec.counts["/tf"] == n
    assert rec.source == ("move",) * n
    np.testing.assert_array_equal(rec.goal, traj.joints)  # the plan's samples, exactly
    # the goal ticks are what the simulator received, servo by servo, in order
    received = list(sim.simulator.recorder.goals)[start:]
    for k, sid in enumerate(sim.config.servo_ids):
        got = [r.position for r in received if r.servo_id == sid][:n]
        assert rec.goal_ticks[:, k].tolist() == got
    # the present angles are what was read, and the simulator's servos were there: within the
    # motion of one cycle, as the servo moves on while the reply is on the wire
    np.testing.assert_allclose(rec.present, sim.joints_from_ticks(read), atol=1e-12)
    ticks = np.rint(rec.present * sim.servo_map.ticks_per_rad) + 2048  # sim.toml: zero 2048, +1
    per_cycle = np.abs(np.diff(truth, axis=0, prepend=truth[:1]))
    assert (np.abs(ticks - truth) <= per_cycle + 1).all()
    assert (ticks[-1] == truth[-1]).all()
    # tracking error: present minus the previous cycle's goal
    np.testing.assert_allclose(rec.error[1:], rec.present[1:] - rec.goal[:-1], atol=1e-12)
    assert np.isnan(rec.error[0]).all()
    # times: paced at the control rate on the virtual clock
    assert np.diff(rec.t) == pytest.approx(np.full(n - 1, 0.01), abs=2e-3)


def test_orientations_are_scipys_of_the_joint_angles(sim, tmp_path, decode):
    path = tmp_path / "move.mcap"
    record_move(sim, path)
    rec = gimbalctl.read_recording(path)
    for field, joints in (("quat", rec.present), ("goal_quat", rec.goal)):
        oracle = Rotation.from_euler("ZYX", joints).as_quat()  # x, y, z, w
        same_sign = np.sign(np.sum(oracle * getattr(rec, field), axis=1))[:, None]
        np.testing.assert_allclose(getattr(rec, field), oracle * same_sign, atol=1e-12)
    # the Foxglove transforms, decoded by the protobuf decoder, carry the measured camera frame
    frames = decode(path, "/tf")
    assert len(frames) == len(rec.t)
    rot = np.array([[m.rotation.x, m.rotation.y, m.rotation.z, m.rotation.w] for _, m in frames])
    np.testing.assert_allclose(rot, rec.quat, atol=1e-12)
    assert {(m.parent_frame_id, m.child_frame_id) for _, m in frames} == {("base", "camera")}
    stamps = [m.timestamp.seconds * 10**9 + m.timestamp.nanos for _, m in frames]
    assert stamps == [ns for ns, _ in frames]  # header stamp == MCAP log time
    assert np.diff(stamps) / 1e9 == pytest.approx(np.diff(rec.t), abs=1e-6)


def test_the_file_is_valid_mcap_with_the_schemas_foxglove_expects(sim, tmp_path):
    path = tmp_path / "move.mcap"
    record_move(sim, path)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()  # summary section, index and statistics
    assert summary is not None and summary.statistics is not None
    by_topic = {c.topic: c for c in summary.channels.values()}
    schema = {t: summary.schemas[c.schema_id] for t, c in by_topic.items()}
    assert schema["/tf"].name == "foxglove.FrameTransform"
    assert schema["/log"].name == "foxglove.Log"
    assert {schema[t].encoding for t in ("/tf", "/log")} == {"protobuf"}
    assert {by_topic[t].message_encoding for t in ("/tf", "/log")} == {"protobuf"}
    for topic in ("/gimbal/cycle", "/gimbal/health", "/gimbal/events"):
        assert schema[topic].encoding == "jsonschema"
        assert by_topic[topic].message_encoding == "json"
        assert json.loads(schema[topic].data)["type"] == "object"
    counts = summary.statistics.channel_message_counts
    rec = gimbalctl.read_recording(path)
    assert {c.topic: counts[cid] for cid, c in summary.channels.items()} == rec.counts


def test_events_health_and_the_plan_are_recorded(sim, tmp_path, decode):
    path = tmp_path / "move.mcap"
    traj, _, _ = record_move(sim, path)
    rec = gimbalctl.read_recording(path)
    kinds = [e["kind"] for e in rec.events]
    assert kinds == ["plan", "move_start", "move_end"]
    plan = rec.events[0]["data"]
    assert plan["samples"] == len(traj.t) and plan["duration_s"] == traj.duration
    ends = [int(np.flatnonzero(traj.waypoint == w)[-1]) for w in np.unique(traj.waypoint)]
    assert plan["waypoint_t"] == pytest.approx(traj.t[ends].tolist())
    assert rec.waypoint_times == pytest.approx((rec.events[0]["t"] + traj.t[ends]).tolist())
    end = rec.events[-1]["data"]
    assert end["steps"] == len(traj.t) and end["stopped"] is False
    # health every status period (5 Hz at 100 Hz: every 20th step), every servo
    assert rec.counts["/gimbal/health"] == sim.last_report.health_checks
    assert {s["id"] for h in rec.health for s in h["servos"]} == set(sim.config.servo_ids)
    temps = {s["temperature_c"] for h in rec.health for s in h["servos"]}
    assert temps == {float(sim.simulator.servo(i).temperature) for i in sim.config.servo_ids}
    logs = decode(path, "/log")
    assert [m.message.split(":")[0] for _, m in logs] == kinds


def test_a_fault_mid_move_is_recorded_and_the_file_is_complete(sim, tmp_path, decode):
    path = tmp_path / "fault.mcap"
    traj = sim.plan(quats(TARGETS[0]))

    def on_step(step, t, ticks):
        if step == 15:
            sim.simulator.faults.overheat(1)

    with pytest.raises(gimbalctl.ServoAlarmError, match="overheat"), sim.record(path):
        sim.run(traj, on_step=on_step)
    rec = gimbalctl.read_recording(path)  # closed properly despite the exception
    faults = [e for e in rec.events if e["kind"] == "fault"]
    assert len(faults) == 1 and "overheating" in faults[0]["text"]
    assert faults[0]["data"] == {"step": 16, "error": "ServoAlarmError", "servo_id": 1}
    assert rec.events[-1]["kind"] == "move_end" and rec.events[-1]["data"]["stopped"]
    levels = {m.message.split(":")[0]: m.level for _, m in decode(path, "/log")}
    assert levels["fault"] == 4 and levels["plan"] == 2  # foxglove.Log ERROR, INFO
    assert len(rec.t) == sim.cycle.last_report.steps == 16  # steps 0-15 streamed


def test_ctrl_c_braking_goals_are_recorded_as_cycles_of_the_move(sim, tmp_path):
    """Issue 20: the brake after a Ctrl-C runs through the one control cycle (before, a loop of
    its own wrote goals without reading), so its cycles read the servos back too."""
    path = tmp_path / "stop.mcap"
    traj = sim.plan(quats(TARGETS[0]))

    def on_step(step, t, ticks):
        if step == 40:
            raise KeyboardInterrupt("Ctrl-C at step 40")

    start = len(sim.simulator.recorder.goals)
    with pytest.raises(KeyboardInterrupt, match="Ctrl-C at step 40"), sim.record(path):
        sim.run(traj, on_step=on_step)
    rec = gimbalctl.read_recording(path)
    assert [e["kind"] for e in rec.events] == ["plan", "move_start", "stop", "move_end"]
    assert not np.isnan(rec.present).any() and len(rec.t) > 41
    speed = np.abs(np.diff(rec.goal, axis=0)).max(axis=1)  # rad per cycle, fastest joint
    assert speed[-1] < 1e-4 < speed[41] and np.all(np.diff(speed[41:]) <= 1e-12)  # to rest
    received = [r.position for r in list(sim.simulator.recorder.goals)[start:] if r.servo_id == 1]
    assert rec.goal_ticks[:, 0].tolist() == received[: len(rec.t)]


def test_nothing_is_recorded_outside_the_block_and_two_files_stay_apart(sim, tmp_path):
    first, second = tmp_path / "a.mcap", tmp_path / "b.mcap"
    with sim.record(first):
        sim.move_to(np.radians([10.0, 0.0, 0.0]))
    sim.move_to(np.radians([0.0, 0.0, 0.0]))  # not recorded
    assert not sim.telemetry.active
    with sim.record(second):
        sim.move_to(np.radians([-10.0, 5.0, 0.0]))
    a, b = gimbalctl.read_recording(first), gimbalctl.read_recording(second)
    assert np.degrees(a.goal[-1]) == pytest.approx([10.0, 0.0, 0.0], abs=1e-9)
    assert np.degrees(b.goal[-1]) == pytest.approx([-10.0, 5.0, 0.0], abs=1e-9)
    assert a.metadata["gimbal"]["names"] == '["yaw", "pitch", "roll"]'
    assert a.metadata["recording"]["cycles"] == str(len(a.t))


def test_an_unwritable_path_is_refused_before_anything_moves(sim, tmp_path):
    goals = len(sim.simulator.recorder.goals)
    with pytest.raises(gimbalctl.InputError, match="cannot create"):  # noqa: SIM117
        with sim.record(tmp_path / "no" / "such" / "dir.mcap"):
            sim.move_to(np.radians([10.0, 0.0, 0.0]))
    assert len(sim.simulator.recorder.goals) == goals
    assert not sim.telemetry.active
