"""A Cyclone DDS participant that the ROS 2 graph lists as a node.

ROS 2's DDS-based middlewares (rmw_fastrtps, rmw_cyclonedds, rmw_connextdds) build their graph
from three things, and a participant shows as node ``/<ns>/<name>`` only with all three:

- participant USER_DATA ``enclave=/;``;
- each reader's and writer's USER_DATA ``typehash=RIHS01_<64 hex>;`` (else the type hash shows
  as invalid);
- a sample on the DDS topic ``ros_discovery_info`` (no ``rt/`` prefix; type
  ``rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_``; reliable, transient local, keep
  last 1) holding the participant's gid and, per node, its namespace, name and the gids (the
  16-byte DDS GUIDs, Jazzy and later) of its readers and writers.

ROS topic ``/x`` is DDS topic ``rt/x``. Discovery follows ROS 2's environment
(:mod:`.discovery`).

Owns :class:`DdsNode`. Imports ``cyclonedds``, the ROS 2 wing's DDS types, messages (type
hashes) and discovery settings.
"""

from __future__ import annotations

import logging
from typing import Any

from cyclonedds.core import DDSException, Policy, Qos
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from gimbalctl.ros2 import ddstypes
from gimbalctl.ros2.discovery import cyclone_config
from gimbalctl.ros2.msgs import TYPE_HASHES

__all__ = ["QOS", "DdsNode"]

log = logging.getLogger(__name__)

QOS = {
    "reliable": (Policy.Reliability.Reliable(duration(milliseconds=100)),
                 Policy.Durability.Volatile),
    "best_effort": (Policy.Reliability.BestEffort, Policy.Durability.Volatile),
    "latched": (Policy.Reliability.Reliable(duration(milliseconds=100)),
                Policy.Durability.TransientLocal),
}
"""QoS kinds: ``reliable`` (volatile), ``best_effort``, ``latched`` (reliable, transient
local)."""


_DOMAINS: dict[int, Any] = {}  # domain id -> the Domain made with our configuration


def _configure(domain_id: int) -> None:
    """Make the process's Cyclone domain ``domain_id`` with the discovery settings of ROS 2's
    environment (once; a domain the process already has keeps its own settings)."""
    if domain_id in _DOMAINS:
        return
    config = cyclone_config()
    if config is None:  # CYCLONEDDS_URI: Cyclone reads it itself
        return
    try:
        _DOMAINS[domain_id] = Domain(domain_id, config)
    except DDSException:  # another participant of this process made it first
        log.info("ros2: Cyclone domain %d already exists in this process: its settings apply",
                 domain_id)


def _gid(guid: Any) -> Any:
    return ddstypes.Gid(data=list(guid.bytes))


class DdsNode:
    """One DDS participant announced as ROS 2 node ``namespace/name`` on ``domain_id``."""

    def __init__(self, name: str, namespace: str, domain_id: int) -> None:
        self.name, self.namespace = name, namespace
        _configure(domain_id)
        self.participant = DomainParticipant(domain_id, qos=Qos(Policy.Userdata(b"enclave=/;")))
        self._topics: dict[str, Any] = {}
        self.writers: dict[str, Any] = {}
        self.readers: dict[str, Any] = {}
        info_topic = Topic(self.participant, "ros_discovery_info",
                           ddstypes.ParticipantEntitiesInfo)
        self._info = DataWriter(
            self.participant,
            info_topic,
            qos=Qos(*QOS["latched"], Policy.History.KeepLast(1),
                    Policy.Userdata(_typehash("rmw_dds_common/msg/ParticipantEntitiesInfo"))),
        )

    def _topic(self, ros_name: str, ros_type: str) -> Any:
        if ros_name not in self._topics:
            self._topics[ros_name] = Topic(
                self.participant, "rt" + ros_name, ddstypes.BY_ROS_TYPE[ros_type]
            )
        return self._topics[ros_name]

    def writer(self, ros_name: str, ros_type: str, qos: str = "reliable", depth: int = 10) -> Any:
        """A writer on ROS topic ``ros_name`` (absolute) of ``ros_type``."""
        w = DataWriter(
            self.participant,
            self._topic(ros_name, ros_type),
            qos=Qos(*QOS[qos], Policy.History.KeepLast(depth),
                    Policy.Userdata(_typehash(ros_type))),
        )
        self.writers[ros_name] = w
        return w

    def reader(self, ros_name: str, ros_type: str, qos: str = "best_effort",
               depth: int = 10) -> Any:
        """A reader on ROS topic ``ros_name`` (absolute) of ``ros_type``."""
        r = DataReader(
            self.participant,
            self._topic(ros_name, ros_type),
            qos=Qos(*QOS[qos], Policy.History.KeepLast(depth),
                    Policy.Userdata(_typehash(ros_type))),
        )
        self.readers[ros_name] = r
        return r

    def announce(self) -> None:
        """Publish the node and its endpoints on ``ros_discovery_info`` (call after the last
        reader or writer is made)."""
        node = ddstypes.NodeEntitiesInfo(
            node_namespace=self.namespace,
            node_name=self.name,
            reader_gid_seq=[_gid(r.guid) for r in self.readers.values()],
            writer_gid_seq=[_gid(w.guid) for w in self.writers.values()],
        )
        self._info.write(
            ddstypes.ParticipantEntitiesInfo(
                gid=_gid(self.participant.guid), node_entities_info_seq=[node]
            )
        )

    def close(self) -> None:
        """Leave the graph: every endpoint, then the participant, deleted now (not when the
        garbage collector gets to them: a late delete would leave the node listed)."""
        entities = [*self.readers.values(), *self.writers.values(), self._info,
                    *self._topics.values(), self.participant]
        self.writers, self.readers, self._topics = {}, {}, {}
        for entity in entities:
            if entity is not None:
                entity.__del__()  # cyclonedds: dds_delete, once (it forgets the handle)
        self.participant = None

def _typehash(ros_type: str) -> bytes:
    return f"typehash={TYPE_HASHES[ros_type]};".encode()
