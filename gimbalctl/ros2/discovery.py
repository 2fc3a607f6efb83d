"""Cyclone DDS discovery settings from ROS 2's environment variables.

``CYCLONEDDS_URI`` set: Cyclone reads it itself and nothing here applies. Otherwise, as ROS 2
(Jazzy and later) reads them:

- ``ROS_AUTOMATIC_DISCOVERY_RANGE``: ``SUBNET`` (default, Cyclone's own multicast discovery),
  ``LOCALHOST`` (the loopback interface only, no multicast, peers on 127.0.0.1), ``OFF`` (the
  loopback interface, no multicast and no peers: no other process finds the node),
  ``SYSTEM_DEFAULT`` (Cyclone's defaults);
- ``ROS_LOCALHOST_ONLY=1`` (ROS 2 Humble's form): ``LOCALHOST`` when the range is not set;
- ``ROS_STATIC_PEERS``: ``;``-separated addresses added as unicast peers;
- ``ROS_DOMAIN_ID``: the domain, unless the config's ``domain_id`` says one (0..232).

The config also matches types by name only (``IgnoreTypeInformation`` for eProsima's vendor id
1.15): Fast DDS 3 (ROS 2 Kilted) peers send type objects for sequences that Cyclone would
otherwise refuse, and ROS 2's own middlewares match on type names anyway.

Owns :func:`cyclone_config` and :func:`domain_id`. Imports only the standard library and the
error tree.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from xml.sax.saxutils import quoteattr

from gimbalctl.errors import InputError

__all__ = ["RANGES", "cyclone_config", "domain_id"]

RANGES = ("SUBNET", "LOCALHOST", "OFF", "SYSTEM_DEFAULT")


def domain_id(configured: int | None, env: Mapping[str, str] | None = None) -> int:
    """The DDS domain: ``configured``, else ``ROS_DOMAIN_ID``, else 0."""
    if configured is not None:
        return configured
    text = (os.environ if env is None else env).get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return 0
    if not text.isdigit() or not 0 <= int(text) <= 232:
        raise InputError(f"ROS_DOMAIN_ID: expected 0..232, got {text!r}")
    return int(text)


def cyclone_config(env: Mapping[str, str] | None = None) -> str | None:
    """The Cyclone DDS XML configuration that ROS 2's variables in ``env`` (default the
    process's) ask for, or None when ``CYCLONEDDS_URI`` is set (Cyclone reads that itself)."""
    env = os.environ if env is None else env
    if env.get("CYCLONEDDS_URI"):
        return None
    scope = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").strip().upper()
    if not scope:  # Humble's older form
        scope = "LOCALHOST" if env.get("ROS_LOCALHOST_ONLY", "").strip() == "1" else "SUBNET"
    if scope not in RANGES:
        raise InputError(
            f"ROS_AUTOMATIC_DISCOVERY_RANGE: {scope!r} is not one of {', '.join(RANGES)}"
        )
    peers = [p.strip() for p in env.get("ROS_STATIC_PEERS", "").split(";") if p.strip()]
    general = discovery = ""
    if scope in ("LOCALHOST", "OFF"):
        general = (
            '<Interfaces><NetworkInterface name="lo"/></Interfaces>'
            "<AllowMulticast>false</AllowMulticast>"
        )
        if scope == "LOCALHOST":
            peers = ["127.0.0.1", *peers]
    if peers:
        discovery = (
            "<ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>32"
            "</MaxAutoParticipantIndex><Peers>"
            + "".join(f"<Peer Address={quoteattr(p)}/>" for p in peers)
            + "</Peers>"
        )
    return (
        "<CycloneDDS><Domain>"
        f"<General>{general}</General>"
        f"<Discovery>{discovery}</Discovery>"
        "<Compatibility><IgnoreTypeInformation>1.15</IgnoreTypeInformation></Compatibility>"
        "</Domain></CycloneDDS>"
    )
