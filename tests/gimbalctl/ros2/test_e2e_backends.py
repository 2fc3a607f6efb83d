"""End to end over DDS: a real rclpy node (the ``ros-jazzy-*`` wheels, Fast DDS 2.14; or, in
CI's second venv, the ``ros-kilted-*`` wheels, Fast DDS 3.2) talks to ``Gimbal.serve_ros2`` on
the in-process simulator (wall clock), for both backends: rclpy and Cyclone DDS. Everything
runs in a private network namespace (conftest: ``netns``).

Truth is independent of gimbalctl: the servos' positions come from the simulator's control
table (tick = 2048 + angle·4096/2π for config/sim.toml, docs/conventions.md), orientations from
SciPy (intrinsic ZYX), message type hashes from rclpy's own view of the graph and from
``rosbags``, the graph from rclpy. Every wait is on a condition with a bounded timeout.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.netns
INSIDE = os.environ.get("GIMBALCTL_TEST_NETNS") == "1"
SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"
TICK = 2 * math.pi / 4096
WAIT_S = 30.0  # bound of every wait for a condition (a loaded 2-core host)
NAMES = ["gimbal_yaw", "gimbal_pitch", "gimbal_roll"]

if INSIDE:
    rclpy = pytest.importorskip("rclpy", reason="the ros-jazzy-rclpy wheels are not installed")
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import QuaternionStamped, TwistStamped
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from scipy.spatial.transform import Rotation
    from sensor_msgs.msg import JointState
    from std_srvs.srv import SetBool, Trigger
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    import gimbalctl


def wait_for(cond, timeout=WAIT_S, step=None):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if step is not None:
            step()
        if cond():
            return True
        if step is None:
            time.sleep(0.01)
    return bool(cond())


class Served:
    """``gimbal.serve_ros2`` in a background thread of this process."""

    def __init__(self, backend):
        self.backend = backend
        self.gimbal = gimbalctl.open(SIM)
        self.stop, self.ready = threading.Event(), threading.Event()
        self.logic, self.error = None, None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        assert self.ready.wait(WAIT_S), "the node did not start"
        assert self.error is None, self.error

    def _run(self):
        def ready(node, backend):
            self.logic = node
            self.ready.set()

        try:
            self.gimbal.serve_ros2(
                backend=self.backend, ready=ready, should_stop=self.stop.is_set
            )
        except BaseException as exc:  # shown by the test that waits on ready
            self.error = exc
            self.ready.set()

    def ticks(self):
        return [self.gimbal.simulator.servo(i).present_position for i in (1, 2, 3)]

    def present(self):
        return (np.array(self.ticks(), dtype=float) - 2048) * TICK

    def close(self):
        self.stop.set()
        self.thread.join(WAIT_S)
        assert not self.thread.is_alive()
        self.gimbal.close()


class Peer:
    """A plain rclpy node, as a robot's software would be."""

    def __init__(self):
        self.ctx = Context()
        rclpy.init(context=self.ctx, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("peer", context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.joint_states = deque(maxlen=500)
        self.diagnostics = deque(maxlen=50)
        self.node.create_subscription(
            JointState, "/joint_states", lambda m: self.joint_states.append(m), 10
        )
        self.node.create_subscription(
            DiagnosticArray, "/diagnostics", lambda m: self.diagnostics.append(m), 10
        )
        self.target = self.node.create_publisher(QuaternionStamped, "/gimbal/target", 10)
        self.rate = self.node.create_publisher(TwistStamped, "/gimbal/cmd_rate", 10)
        self.trajectory = self.node.create_publisher(
            JointTrajectory, "/gimbal/joint_trajectory", 10
        )

    def spin(self, seconds=0.02):
        self.executor.spin_once(timeout_sec=seconds)

    def until(self, cond, timeout=WAIT_S):
        return wait_for(cond, timeout, step=self.spin)

    def matched(self, publisher):
        return self.until(lambda: publisher.get_subscription_count() > 0)

    def send_target(self, ypr, frame="gimbal_base"):
        msg = QuaternionStamped()
        msg.header.frame_id = frame
        x, y, z, w = Rotation.from_euler("ZYX", ypr).as_quat()
        msg.quaternion.x, msg.quaternion.y, msg.quaternion.z, msg.quaternion.w = x, y, z, w
        assert self.matched(self.target)
        self.target.publish(msg)

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.ctx.try_shutdown()


@pytest.fixture(scope="module", params=["rclpy", "dds"])
def served(request, isolated, peer):
    if not INSIDE:
        yield None
        return
    s = Served(request.param)
    warm_up(s, peer)
    yield s
    s.close()


def warm_up(served, peer):
    """Send each command topic's first message until the node has taken one: a best-effort
    sample sent while the gimbal's reader is still matching the peer's writer is lost (the
    first one, now and then, on a loaded host), as it would be for any ROS node."""
    counters = served.logic.counters
    hold = TwistStamped()
    hold.header.frame_id = "gimbal_base"
    for publisher, message, key in [
        (peer.rate, hold, "rate"),
    ]:
        assert peer.matched(publisher)
        deadline = time.monotonic() + WAIT_S
        while counters[key] == 0 and time.monotonic() < deadline:
            publisher.publish(message)
            peer.until(lambda k=key: counters[k] > 0, 0.2)
        assert counters[key] > 0, f"the node never took a {key} message"
    deadline = time.monotonic() + WAIT_S
    while counters["target"] == 0 and time.monotonic() < deadline:
        peer.send_target(list(served.present()))
        peer.until(lambda: counters["target"] > 0, 0.2)
    assert counters["target"] > 0, "the node never took a target"
    names, here = ["gimbal_yaw"], [float(served.present()[0])]
    deadline = time.monotonic() + WAIT_S
    while counters["trajectory"] == 0 and time.monotonic() < deadline:
        msg = JointTrajectory(joint_names=names)
        point = JointTrajectoryPoint(positions=here)
        point.time_from_start.nanosec = 300_000_000
        msg.points.append(point)
        peer.trajectory.publish(msg)
        peer.until(lambda: counters["trajectory"] > 0, 0.2)
    assert counters["trajectory"] > 0, "the node never took a trajectory"
    settle(served, peer)


@pytest.fixture(scope="module")
def peer(isolated):
    if not INSIDE:
        yield None
        return
    p = Peer()
    yield p
    p.close()


def settle(served, peer, timeout=WAIT_S):
    """Wait until the servos stand still (the same ticks for 0.3 s)."""
    last = {"ticks": None, "since": time.monotonic()}

    def still():
        ticks = served.ticks()
        if ticks != last["ticks"]:
            last["ticks"], last["since"] = ticks, time.monotonic()
        return time.monotonic() - last["since"] > 0.3

    assert peer.until(still, timeout)


def hash_text(type_hash):
    return f"RIHS01_{bytes(type_hash.value).hex()}"


def peer_loses_cyclone_participants():
    """True when the peer's rmw files a remote endpoint under the participant GUID carried in
    the endpoint's own discovery data (rmw_fastrtps 9, ROS 2 Kilted, Fast DDS 3). Cyclone DDS
    does not send that parameter and Fast DDS 3.2 leaves it unknown, so such a peer attributes
    every endpoint of a Cyclone participant to ``_CREATED_BY_BARE_DDS_APP_`` (docs/ros2.md,
    "Kilted"). rmw_fastrtps 8 (Jazzy) takes the endpoint GUID's prefix: the right node."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        major = int(version("ros-rmw-fastrtps-shared-cpp").split(".")[0])
    except PackageNotFoundError:  # a sourced ROS install, not the wheels
        return os.environ.get("ROS_DISTRO", "jazzy") not in ("humble", "jazzy")
    return major >= 9


def tf_node(served):
    """The node that publishes /tf: /gimbal, except for the rclpy backend without tf2_msgs
    (the PyPI wheels), which publishes it through a Cyclone participant listed as
    /gimbal_tf."""
    if served.backend == "dds":
        return "gimbal"
    try:
        import tf2_msgs.msg  # noqa: F401
    except ImportError:
        return "gimbal_tf"
    return "gimbal"


def test_gimbal_is_in_the_graph_with_its_topics_and_hashes(served, peer):
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    n = peer.node
    def listed(node, kind):  # a node's topics as the peer's graph has them so far
        if (node, "/") not in n.get_node_names_and_namespaces():
            return {}  # not discovered yet: asking for its topics would raise
        by_node = (
            n.get_publisher_names_and_types_by_node
            if kind == "pub"
            else n.get_subscriber_names_and_types_by_node
        )
        return dict(by_node(node, "/"))

    assert peer.until(lambda: {"/joint_states", "/diagnostics"} <= set(listed("gimbal", "pub")))
    wanted = {"/gimbal/target", "/gimbal/cmd_rate", "/gimbal/joint_trajectory"}
    assert peer.until(lambda: wanted <= set(listed("gimbal", "sub")))
    subs = listed("gimbal", "sub")
    assert subs["/gimbal/target"] == ["geometry_msgs/msg/QuaternionStamped"]
    assert subs["/gimbal/cmd_rate"] == ["geometry_msgs/msg/TwistStamped"]
    assert subs["/gimbal/joint_trajectory"] == ["trajectory_msgs/msg/JointTrajectory"]
    tf = tf_node(served)
    assert peer.until(lambda: {"/tf", "/tf_static"} <= set(listed(tf, "pub")))
    for topic, ros_type, node in [
        ("/joint_states", "sensor_msgs/msg/JointState", "gimbal"),
        ("/tf", "tf2_msgs/msg/TFMessage", tf),
        ("/tf_static", "tf2_msgs/msg/TFMessage", tf),
        ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "gimbal"),
    ]:
        by_cyclone = served.backend == "dds" or node == "gimbal_tf"
        if by_cyclone and peer_loses_cyclone_participants():  # upstream: docs/ros2.md
            node = "_CREATED_BY_BARE_DDS_APP_"

        def theirs(t=topic):
            return [i for i in n.get_publishers_info_by_topic(t) if i.node_name != "peer"]

        # one publisher, its node known (ros_discovery_info may come after the endpoint)
        assert peer.until(
            lambda nd=node: len(theirs()) == 1 and theirs()[0].node_name == nd
        ), (topic, node, [(i.node_name, i.node_namespace) for i in theirs()])
        (info,) = theirs()
        assert hash_text(info.topic_type_hash) == store.hash_rihs01(ros_type), topic
    # the peer's own subscription hash (rclpy's generated type) equals the gimbal's
    (mine,) = n.get_subscriptions_info_by_topic("/joint_states")[:1] or [None]
    theirs = [i for i in n.get_publishers_info_by_topic("/joint_states")]
    assert mine is not None and hash_text(mine.topic_type_hash) == hash_text(
        theirs[0].topic_type_hash
    )


def test_joint_states_equal_the_servos_positions(served, peer):
    peer.send_target([0.4, -0.3, 0.2])
    assert peer.until(lambda: np.abs(served.present() - [0.4, -0.3, 0.2]).max() < 2 * TICK)
    settle(served, peer)
    peer.joint_states.clear()
    assert peer.until(lambda: len(peer.joint_states) >= 3)
    msg = peer.joint_states[-1]
    assert list(msg.name) == NAMES
    assert np.abs(np.array(msg.position) - served.present()).max() < 1e-3
    assert msg.header.stamp.sec > 1_600_000_000  # wall-clock stamps


def test_a_target_reaches_the_expected_ticks(served, peer):
    ypr = np.radians([-35.0, 25.0, -15.0])
    peer.send_target(ypr)
    expected = [2048 + round(a / TICK) for a in ypr]
    assert peer.until(
        lambda: max(abs(t - e) for t, e in zip(served.ticks(), expected, strict=True)) <= 2
    ), (served.ticks(), expected, served.logic.counters, served.logic.last_refusal)


def test_tf_agrees_with_joint_states_by_fk(served, peer):
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from gimbalctl.ros2 import ddstypes
    from gimbalctl.ros2.ddsnode import QOS

    dp = DomainParticipant(7)
    reader = DataReader(dp, Topic(dp, "rt/tf", ddstypes.TFMessage))
    latched = Qos(*QOS["latched"], Policy.History.KeepLast(1))
    static = DataReader(dp, Topic(dp, "rt/tf_static", ddstypes.TFMessage), qos=latched)
    peer.send_target([0.7, 0.2, -0.4])
    tfs = {}
    states = {}

    def matched_pair():
        for m in reader.take(N=64):
            (t,) = m.transforms
            tfs[(t.header.stamp.sec, t.header.stamp.nanosec)] = t
        for js in list(peer.joint_states):
            states[(js.header.stamp.sec, js.header.stamp.nanosec)] = js
        return len(set(tfs) & set(states)) >= 20

    assert peer.until(matched_pair)
    for key in sorted(set(tfs) & set(states)):
        t, js = tfs[key], states[key]
        assert (t.header.frame_id, t.child_frame_id) == ("gimbal_base", "gimbal_camera")
        r = t.transform.rotation
        fk = Rotation.from_euler("ZYX", list(js.position))
        assert (Rotation.from_quat([r.x, r.y, r.z, r.w]).inv() * fk).magnitude() < 1e-9
    assert peer.until(lambda: len(static.read(N=1)) == 1)  # late joiner: transient local
    (opt,) = static.read(N=1)[0].transforms
    assert (opt.header.frame_id, opt.child_frame_id) == ("gimbal_camera", "gimbal_camera_optical")
    q = opt.transform.rotation
    assert np.allclose(
        Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix(), [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]
    )


def test_rates_stop_after_the_dead_man_time_plus_braking(served, peer):
    peer.send_target([0.0, 0.0, 0.0])
    assert peer.until(lambda: np.abs(served.present()).max() < 2 * TICK)
    settle(served, peer)
    assert peer.matched(peer.rate)
    msg = TwistStamped()
    msg.header.frame_id = "gimbal_base"
    msg.twist.angular.z = 0.6  # yaw left, rad/s
    start = served.present()[0]
    end = time.monotonic() + 0.8
    while time.monotonic() < end:
        peer.rate.publish(msg)
        peer.spin(0.04)
    last_sent = time.monotonic()
    moved = served.present()[0] - start
    assert moved > 0.2, moved
    last = {"ticks": served.ticks(), "t": time.monotonic()}

    def at_rest():
        ticks = served.ticks()
        if ticks != last["ticks"]:
            last["ticks"], last["t"] = ticks, time.monotonic()
        return time.monotonic() - last["t"] > 0.5

    assert peer.until(at_rest, 10.0)
    stopped_after = last["t"] - last_sent
    # dead-man 0.2 s + a jerk-limited brake from 0.6 rad/s (< 0.3 s) + delivery on a loaded host
    assert stopped_after < 0.2 + 0.3 + 0.5, stopped_after
    assert served.present()[0] - start < moved + 0.6 * (0.2 + 0.3 + 0.5)


def test_a_bad_target_moves_nothing_and_diagnostics_show_it(served, peer):
    settle(served, peer)
    before = served.ticks()
    peer.diagnostics.clear()
    peer.send_target([0.5, 0.0, 0.0], frame="map")
    assert peer.until(
        lambda: any(
            "map" in kv.value
            for d in peer.diagnostics
            for st in d.status
            for kv in st.values
            if kv.key == "last_refusal"
        )
    )
    assert served.ticks() == before
    assert served.logic.counters["refused"] >= 1
    assert peer.until(lambda: len(peer.diagnostics) >= 2)  # one more after the refusal
    control = [st for st in peer.diagnostics[-1].status if st.name == "gimbal: control"]
    assert control and control[0].level == b"\x01"  # WARN, as rclpy decodes a ROS byte
    servos = [st for st in peer.diagnostics[-1].status if st.name.startswith("gimbal: servo")]
    assert len(servos) == 3 and all(st.level == b"\x00" for st in servos)


def test_a_joint_trajectory_is_followed_to_its_last_point(served, peer):
    msg = JointTrajectory()
    msg.joint_names = ["gimbal_roll", "gimbal_yaw"]
    for t, (roll, yaw) in [(0.8, (0.3, -0.2)), (1.6, (-0.2, 0.5))]:
        p = JointTrajectoryPoint()
        p.positions = [roll, yaw]
        p.time_from_start.sec, p.time_from_start.nanosec = int(t), round((t % 1) * 1e9)
        msg.points.append(p)
    pitch = served.present()[1]
    assert peer.matched(peer.trajectory)
    peer.trajectory.publish(msg)
    expected = [2048 + round(a / TICK) for a in (0.5, pitch, -0.2)]
    assert peer.until(
        lambda: max(abs(t - e) for t, e in zip(served.ticks(), expected, strict=True)) <= 2
    ), (served.ticks(), expected)


def test_services_home_and_set_torque(served, peer):
    if served.backend != "rclpy":
        pytest.skip("services need rclpy: a bare DDS service cannot answer rclpy clients")
    home = peer.node.create_client(Trigger, "/gimbal/home")
    torque = peer.node.create_client(SetBool, "/gimbal/set_torque")
    assert peer.until(lambda: home.service_is_ready() and torque.service_is_ready())
    peer.send_target([0.6, 0.0, 0.0])
    assert peer.until(lambda: abs(served.present()[0] - 0.6) < 2 * TICK)

    def call(client, request):
        future = client.call_async(request)
        assert peer.until(future.done)
        return future.result()

    reply = call(home, Trigger.Request())
    assert reply.success, reply.message
    assert peer.until(lambda: np.abs(served.present()).max() < 2 * TICK)
    reply = call(torque, SetBool.Request(data=False))
    assert reply.success, reply.message
    assert not any(served.gimbal.simulator.servo(i).torque_enabled for i in (1, 2, 3))
    reply = call(torque, SetBool.Request(data=True))
    assert reply.success, reply.message
    assert all(served.gimbal.simulator.servo(i).torque_enabled for i in (1, 2, 3))
    peer.send_target([-0.3, 0.0, 0.0])  # it still moves after torque came back
    assert peer.until(lambda: abs(served.present()[0] + 0.3) < 2 * TICK)


def test_parameters(served, peer):
    if served.backend != "rclpy":
        pytest.skip("parameters need rclpy")
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    client = peer.node.create_client(SetParameters, "/gimbal/set_parameters")
    assert peer.until(client.service_is_ready)

    def set_rate(value):
        p = Parameter(name="state_rate_hz", value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=value))
        future = client.call_async(SetParameters.Request(parameters=[p]))
        assert peer.until(future.done)
        return future.result().results[0]

    assert not set_rate(1e6).successful
    assert set_rate(10.0).successful
    peer.joint_states.clear()
    assert peer.until(lambda: len(peer.joint_states) >= 6)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in peer.joint_states]
    assert np.median(np.diff(stamps)) == pytest.approx(0.1, rel=0.2)
    assert set_rate(50.0).successful

