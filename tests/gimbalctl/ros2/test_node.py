"""The node's logic in one process: the real live control of the in-process simulator on its
virtual clock (``Gimbal.live(thread=False)``), messages handed in as the backends do, the
published messages captured.

Truth is independent of gimbalctl: the servos' positions come from the simulator's control
table (Present Position) and become angles by docs/conventions.md's formula (config/sim.toml:
tick = 2048 + angle·4096/2π), orientations by SciPy (intrinsic ZYX, REP 103).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import gimbalctl
import simulator
from gimbalctl.errors import GimbalError
from gimbalctl.formats.ros2config import Ros2Config
from gimbalctl.ros2 import msgs
from gimbalctl.ros2.node import OPTICAL_XYZW, GimbalNode, NodeHooks

SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"
TICK = 2 * math.pi / 4096


def header(frame="gimbal_base", sec=0, nanosec=0):
    return NS(frame_id=frame, stamp=NS(sec=sec, nanosec=nanosec))


def target(xyzw, frame="gimbal_base"):
    x, y, z, w = xyzw
    return NS(header=header(frame), quaternion=NS(x=x, y=y, z=z, w=w))


def rate(w, frame="gimbal_base"):
    return NS(
        header=header(frame),
        twist=NS(linear=NS(x=0.0, y=0.0, z=0.0), angular=NS(x=w[0], y=w[1], z=w[2])),
    )


def dur(t):
    return NS(sec=int(t), nanosec=round((t - int(t)) * 1e9))


def trajectory(names, points):
    return NS(
        header=header(""),
        joint_names=names,
        points=[NS(positions=p, velocities=v, time_from_start=dur(t)) for t, p, v in points],
    )


class Harness:
    def __init__(self, settings=None):
        self.clock = simulator.VirtualClock()
        self.gimbal = gimbalctl.open(SIM, clock=self.clock)
        self.live = self.gimbal.live(thread=False)
        self.sent = []
        self.moves = []
        self.node = GimbalNode(
            self.live,
            self.gimbal.geometry,
            settings or Ros2Config(),
            joint_names=self.gimbal.servo_map.names,
            servo_ids=self.gimbal.config.servo_ids,
            rate_hz=self.gimbal.settings.loop.rate_hz,
            clock=self.clock,
            publish=lambda key, m: self.sent.append((key, m)),
            hooks=NodeHooks(
                run_trajectory=self.moves.append,
                home=lambda: self.live.set_target(self.gimbal.home_orientation),
                torque=self.gimbal.torque,
                counters=lambda: {"timeouts": 0},
            ),
            wall=lambda: 1_700_000_000.25 + self.clock.now(),
        )

    def run(self, seconds):
        end = self.clock.now() + seconds
        while self.clock.now() < end - 1e-9:
            self.live.step()
            self.node.tick()

    def present(self):
        ticks = [self.gimbal.simulator.servo(i).present_position for i in (1, 2, 3)]
        return (np.array(ticks, dtype=float) - 2048) * TICK

    def goals(self):
        return [self.gimbal.simulator.servo(i).item_value("Goal Position") for i in (1, 2, 3)]

    def last(self, key):
        return [m for k, m in self.sent if k == key][-1]

    def close(self):
        self.live.close()
        self.gimbal.close()


@pytest.fixture
def h():
    harness = Harness()
    yield harness
    harness.close()


def test_a_target_reaches_the_ticks_its_orientation_asks_for(h):
    ypr = np.radians([40.0, -20.0, 10.0])
    xyzw = Rotation.from_euler("ZYX", ypr).as_quat()
    assert h.node.on_target(target(xyzw))
    h.run(3.0)
    expected = [2048 + round(a / TICK) for a in ypr]
    ticks = [h.gimbal.simulator.servo(i).present_position for i in (1, 2, 3)]
    assert np.all(np.abs(np.array(ticks) - expected) <= 2), (ticks, expected)
    js = h.last("joint_states_topic")
    assert js.name == ["gimbal_yaw", "gimbal_pitch", "gimbal_roll"]
    assert np.allclose(js.position, h.present(), atol=1e-9)


def test_joint_states_and_tf_agree_with_the_servos_and_fk(h):
    h.node.on_target(target(Rotation.from_euler("ZYX", [0.3, 0.2, -0.1]).as_quat()))
    h.run(0.4)  # mid-move
    js, tf = h.last("joint_states_topic"), h.last("tf_topic")
    assert np.allclose(js.position, h.present(), atol=1e-9)
    (t,) = tf.transforms
    assert (t.header.frame_id, t.child_frame_id) == ("gimbal_base", "gimbal_camera")
    r = t.transform.rotation
    fk = Rotation.from_euler("ZYX", js.position)
    assert (Rotation.from_quat([r.x, r.y, r.z, r.w]).inv() * fk).magnitude() < 1e-9
    assert js.header.stamp == t.header.stamp
    assert js.header.stamp.sec == 1_700_000_000


def test_tf_translation_is_the_camera_offset_turned_by_fk():
    """camera_offset_m is the camera frame's origin in camera axes: /tf carries it in the base
    frame, turned by the orientation of the published joints (SciPy's FK, intrinsic ZYX)."""
    offset = (0.12, -0.03, 0.09)
    harness = Harness(Ros2Config(camera_offset_m=offset))
    try:
        harness.node.on_target(target(Rotation.from_euler("ZYX", [0.5, -0.3, 0.4]).as_quat()))
        harness.run(2.0)
        js, tf = harness.last("joint_states_topic"), harness.last("tf_topic")
        (t,) = tf.transforms
        v = t.transform.translation
        fk = Rotation.from_euler("ZYX", js.position)
        assert np.allclose([v.x, v.y, v.z], fk.apply(offset), atol=1e-9)
        assert np.linalg.norm(fk.apply(offset) - offset) > 0.01  # it did turn
    finally:
        harness.close()


def test_state_is_published_at_its_rate_and_diagnostics_at_theirs(h):
    h.run(2.0)
    keys = [k for k, _ in h.sent]
    assert keys.count("joint_states_topic") == pytest.approx(100, abs=2)  # 50 Hz
    assert keys.count("tf_topic") == keys.count("joint_states_topic")
    assert keys.count("diagnostics_topic") in (2, 3)  # 1 Hz


def test_the_optical_frame_is_rep_103(h):
    (t,) = h.node.static_transforms().transforms
    assert (t.header.frame_id, t.child_frame_id) == ("gimbal_camera", "gimbal_camera_optical")
    r = t.transform.rotation
    m = Rotation.from_quat([r.x, r.y, r.z, r.w]).as_matrix()
    # columns: the optical axes in the camera frame: x right (-y), y down (-z), z forward (x)
    assert np.allclose(m, [[0, 0, 1], [-1, 0, 0], [0, -1, 0]])
    assert tuple(OPTICAL_XYZW) == (r.x, r.y, r.z, r.w)


def test_a_rate_turns_the_camera_and_stops_after_the_dead_man_time(h):
    assert h.node.on_rate(rate([0.0, 0.0, 0.5]))  # yaw left, 0.5 rad/s, base frame
    h.run(0.15)
    assert h.live.state().mode == "rate"
    before = h.present()[0]
    assert before > 0.01
    h.run(0.05 + 0.02)  # past the dead-man time 0.2 s (no new rate): braking
    h.run(1.0)
    state = h.live.state()
    assert state.mode in ("idle", "stopping") and not state.moving
    stopped = h.present()[0]
    h.run(0.5)
    assert h.present()[0] == stopped  # at rest
    assert stopped < 0.5 * 0.2 + 0.05  # no more than the dead-man time at the rate, + braking


def test_a_rate_in_the_camera_frame(h):
    h.node.on_target(target(Rotation.from_euler("ZYX", [0, 0, 0.5]).as_quat()))  # roll 0.5
    h.run(2.0)
    assert h.node.on_rate(rate([0.0, 0.3, 0.0], frame="gimbal_camera"))
    h.run(0.1)
    st = h.live.state()
    assert st.mode == "rate"


def test_a_joint_trajectory_is_played_through_its_points(h):
    names = ["gimbal_pitch", "gimbal_yaw"]  # a subset, in another order: roll holds
    msg = trajectory(names, [(1.0, [0.2, 0.4], []), (2.0, [-0.1, 0.6], []), (3.0, [0.0, 0.0], [])])
    assert h.node.on_trajectory(msg)
    (traj,) = h.moves
    assert traj.t[1] - traj.t[0] == pytest.approx(1 / h.gimbal.settings.loop.rate_hz)
    for t, (pitch, yaw) in [(1.0, (0.2, 0.4)), (2.0, (-0.1, 0.6)), (3.0, (0.0, 0.0))]:
        k = int(np.argmin(np.abs(traj.t - t)))
        assert traj.joints[k] == pytest.approx([yaw, pitch, 0.0], abs=1e-9)
    report = h.gimbal.run(traj)  # what serve's hook does (on the live thread there)
    assert not report.stopped
    assert np.allclose(h.present(), [0, 0, 0], atol=2 * TICK)


def test_trajectory_velocities_are_kept(h):
    msg = trajectory(["gimbal_yaw"], [(1.0, [0.3], [0.2]), (2.0, [0.5], [])])
    assert h.node.on_trajectory(msg)
    traj = h.moves[0]
    k = int(np.argmin(np.abs(traj.t - 1.0)))
    assert traj.velocities[k][0] == pytest.approx(0.2, abs=1e-9)
    assert np.all(traj.velocities[-1] == 0)


BAD_TARGETS = [
    (target([0, 0, 0, 1], frame="map"), "header.frame_id: 'map'"),
    (target([0, 0, 0, 1], frame=""), "header.frame_id: ''"),
    (target([math.nan, 0, 0, 1]), "not finite"),
    (target([0, 0, 0, 2.0]), "norm 2"),
    (target([0, 0, 0, 0.0]), "norm 0"),
    (target(Rotation.from_euler("ZYX", [0, 0, 3.0]).as_quat()), "no admissible joint solution"),
    (NS(header=header()), "malformed message"),
    (None, "malformed message"),
]


@pytest.mark.parametrize(("msg", "why"), BAD_TARGETS)
def test_a_bad_target_moves_nothing_and_is_logged_once_and_shown(h, caplog, msg, why):
    h.run(0.1)
    goals = h.goals()
    with caplog.at_level(logging.WARNING, logger="gimbalctl.ros2.node"):
        assert h.node.on_target(msg) is False
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1 and why in lines[0] and "/gimbal/target" in lines[0], lines
    h.run(1.1)
    assert h.goals() == goals
    diag = h.last("diagnostics_topic")
    control = diag.status[-1]
    assert control.level == msgs.DiagnosticStatus.WARN
    assert why in dict((kv.key, kv.value) for kv in control.values)["last_refusal"]


BAD_RATES = [
    (rate([0, 0, 0.1], frame="odom"), "header.frame_id: 'odom'"),
    (rate([0, math.inf, 0.1]), "not finite"),
    (NS(header=header(), twist=None), "malformed"),
]


@pytest.mark.parametrize(("msg", "why"), BAD_RATES)
def test_a_bad_rate_moves_nothing(h, caplog, msg, why):
    h.run(0.1)
    goals = h.goals()
    with caplog.at_level(logging.WARNING, logger="gimbalctl.ros2.node"):
        assert h.node.on_rate(msg) is False
    assert len(caplog.records) == 1 and why in caplog.records[0].getMessage()
    h.run(0.5)
    assert h.goals() == goals


BAD_TRAJECTORIES = [
    (trajectory(["gimbal_tilt"], [(1.0, [0.1], [])]), "unknown joint 'gimbal_tilt'"),
    (trajectory(["gimbal_yaw", "gimbal_yaw"], [(1.0, [0.1, 0.1], [])]), "named twice"),
    (trajectory(["gimbal_yaw"], [(1.0, [0.1], []), (0.5, [0.2], [])]), "points[1].time_from"),
    (trajectory(["gimbal_yaw"], [(0.0, [0.1], [])]), "points[0].time_from_start"),
    (trajectory(["gimbal_roll"], [(1.0, [2.7], [])]), "points[0].positions"),
    (trajectory(["gimbal_yaw"], [(1.0, [0.1, 0.2], [])]), "2 values for 1 joint names"),
    (trajectory(["gimbal_yaw"], [(1.0, [math.nan], [])]), "not a finite number"),
    (trajectory(["gimbal_yaw"], [(0.05, [1.5], [])]), "exceeds the limit"),
    (trajectory(["gimbal_yaw"], []), "no point"),
]


@pytest.mark.parametrize(("msg", "why"), BAD_TRAJECTORIES)
def test_a_bad_trajectory_moves_nothing(h, caplog, msg, why):
    with caplog.at_level(logging.WARNING, logger="gimbalctl.ros2.node"):
        assert h.node.on_trajectory(msg) is False
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1 and why in lines[0] and "/gimbal/joint_trajectory" in lines[0], lines
    assert h.moves == []


def test_after_a_refusal_the_next_good_message_is_taken(h):
    assert not h.node.on_target(target([0, 0, 0, 5]))
    assert h.node.on_target(target(Rotation.from_euler("ZYX", [0.2, 0, 0]).as_quat()))
    h.run(2.0)
    assert h.present()[0] == pytest.approx(0.2, abs=2 * TICK)
    assert h.node.counters == {"refused": 1, "target": 1}


def test_diagnostics_carry_every_servo_and_the_bus_counters(h):
    h.run(1.1)
    diag = h.last("diagnostics_topic")
    servos = diag.status[:3]
    for st, sid in zip(servos, (1, 2, 3), strict=True):
        values = {kv.key: kv.value for kv in st.values}
        assert values["servo_id"] == str(sid)
        truth = h.gimbal.simulator.servo(sid)
        assert float(values["temperature_c"]) == truth.item_value("Present Temperature")
        assert values["hardware_error"] == "0" and values["torque"] == "on"
        assert st.level == msgs.DiagnosticStatus.OK
    control = {kv.key: kv.value for kv in diag.status[3].values}
    assert control["timeouts"] == "0" and int(control["cycles"]) > 0


def test_services_home_and_torque(h):
    h.node.on_target(target(Rotation.from_euler("ZYX", [0.5, 0, 0]).as_quat()))
    h.run(2.0)
    assert h.node.call_home() == (True, "homing")
    h.run(2.0)
    assert np.allclose(h.present(), h.gimbal.home_joints, atol=2 * TICK)
    assert h.node.call_set_torque(False)[0]
    assert not any(h.gimbal.simulator.servo(i).torque_enabled for i in (1, 2, 3))
    assert h.node.call_set_torque(True)[0]
    assert all(h.gimbal.simulator.servo(i).torque_enabled for i in (1, 2, 3))


def test_a_fault_of_the_loop_is_shown_not_raised(h):
    h.node.on_target(target(Rotation.from_euler("ZYX", [0.5, 0, 0]).as_quat()))
    h.gimbal.simulator.detach(h.gimbal.simulator.servo(2))
    with pytest.raises(GimbalError, match="servo ID 2"):
        for _ in range(200):
            h.live.step()
    assert h.node.on_target(target([0, 0, 0, 1])) is False
    h.node.tick()
    h.clock.sleep(1.1)
    h.node.tick()
    control = h.last("diagnostics_topic").status[-1]
    assert control.level == msgs.DiagnosticStatus.ERROR
    assert "servo ID 2" in control.message
    assert h.node.counters["refused"] == 0  # a fault is not the message's fault
