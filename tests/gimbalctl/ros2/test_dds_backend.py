"""The Cyclone DDS backend's receive side, on its own: what it hands the node's handlers. In a
private network namespace (conftest: ``netns``)."""

from __future__ import annotations

import os
import time

import pytest

pytestmark = pytest.mark.netns
INSIDE = os.environ.get("GIMBALCTL_TEST_NETNS") == "1"


class Recorder:
    """Stands in for GimbalNode: records what each handler got."""

    def __init__(self):
        self.got = {"target": [], "rate": [], "trajectory": []}
        self.on_target = lambda m: self.got["target"].append(m) or True
        self.on_rate = lambda m: self.got["rate"].append(m) or True
        self.on_trajectory = lambda m: self.got["trajectory"].append(m) or True

    def static_transforms(self):
        from gimbalctl.ros2 import msgs

        return msgs.TFMessage()


def test_samples_without_data_never_reach_a_handler(isolated):
    if not INSIDE:
        return
    pytest.importorskip("cyclonedds", reason="cyclonedds is not installed")
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    from gimbalctl.formats.ros2config import Ros2Config
    from gimbalctl.ros2 import ddstypes
    from gimbalctl.ros2.dds_backend import DdsBackend

    backend = DdsBackend(Ros2Config(domain_id=11))
    node = Recorder()
    backend.start(node)
    try:
        dp = DomainParticipant(11)
        writer = DataWriter(dp, Topic(dp, "rt/gimbal/target", ddstypes.QuaternionStamped))
        sample = ddstypes.QuaternionStamped(header=ddstypes.Header(frame_id="gimbal_base"))
        end = time.monotonic() + 30
        while writer.get_publication_matched_status().current_count == 0:
            assert time.monotonic() < end, "no match"
            backend.spin(0.05)
        for k, leave in enumerate((writer.dispose, writer.unregister_instance), start=1):
            writer.write(sample)
            end = time.monotonic() + 10
            while len(node.got["target"]) < k and time.monotonic() < end:
                backend.spin(0.05)  # taken: the instance has no unread sample now
            leave(sample)  # -> a sample without data, as when a publisher leaves
            for _ in range(10):
                backend.spin(0.02)
        assert [m.header.frame_id for m in node.got["target"]] == ["gimbal_base"] * 2
        assert node.got["rate"] == node.got["trajectory"] == []
    finally:
        backend.close()
