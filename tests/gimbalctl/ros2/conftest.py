"""The network rule of every ROS 2 test that starts DDS: it runs in a private network namespace.

A test marked ``netns`` never runs its body in the test process: the first such test of a
module runs the whole module again under ``unshare -n`` (loopback up, multicast on, nothing
else: every DDS packet stays on ``lo`` of a namespace of its own), in a child pytest with
``GIMBALCTL_TEST_NETNS=1``, and every marked test then reports its own outcome from that run
(junit XML). Inside, a fixture checks that ``lo`` is the only interface. Where the namespace
cannot be made (not root, no ``unshare``), the tests skip and say why.

Fixtures that start DDS must do nothing outside the namespace (:data:`INSIDE` is False there):
fixtures are set up before the body would run.

Also: Fast DDS is kept on UDP (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``, no shared memory) with
intra-process delivery off, so that two participants in one test process still talk through
the loopback interface; the discovery variables of the caller's shell are cleared.
"""

from __future__ import annotations

import functools
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

INSIDE = os.environ.get("GIMBALCTL_TEST_NETNS") == "1"
ROOT = Path(__file__).resolve().parents[3]
INNER_TIMEOUT_S = 600
FASTDDS_XML = """<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <library_settings><intraprocess_delivery>OFF</intraprocess_delivery></library_settings>
</dds>
"""
_CLEARED = ("CYCLONEDDS_URI", "ROS_STATIC_PEERS", "ROS_AUTOMATIC_DISCOVERY_RANGE",
            "ROS_LOCALHOST_ONLY", "RMW_IMPLEMENTATION", "FASTRTPS_DEFAULT_PROFILES_FILE")


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "netns: starts DDS; runs inside a private network namespace (conftest)"
    )


@functools.cache
def netns_problem() -> str | None:
    """Why a private network namespace cannot be made here, or None."""
    for tool in ("unshare", "ip"):
        if shutil.which(tool) is None:
            return f"no {tool!r} command: cannot make a private network namespace"
    try:
        done = subprocess.run(
            ["unshare", "-n", "ip", "link", "set", "lo", "up"],
            capture_output=True, text=True, timeout=30, check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"unshare -n failed: {exc}"
    if done.returncode != 0:
        return f"unshare -n failed (needs root): {done.stderr.strip() or done.returncode}"
    return None


_RESULTS: dict[str, dict[str, tuple[str, str]]] = {}


def _run_module(path: Path) -> dict[str, tuple[str, str]]:
    """Run the test module ``path`` in a private network namespace: test name -> (outcome,
    text)."""
    with tempfile.TemporaryDirectory(prefix="gimbalctl-netns-") as tmp:
        report = Path(tmp) / "report.xml"
        profile = Path(tmp) / "fastdds.xml"
        profile.write_text(FASTDDS_XML)
        env = {k: v for k, v in os.environ.items() if k not in _CLEARED}
        env.update(
            GIMBALCTL_TEST_NETNS="1",
            FASTDDS_BUILTIN_TRANSPORTS="UDPv4",
            FASTRTPS_DEFAULT_PROFILES_FILE=str(profile),
            XDG_STATE_HOME=str(Path(tmp) / "state"),
            ROS_DOMAIN_ID="7",
            ROS_HOME=str(Path(tmp) / "ros"),
            ROS_LOG_DIR=str(Path(tmp) / "ros" / "log"),
        )
        script = 'ip link set lo up && ip link set lo multicast on && exec "$@"'
        cmd = ["unshare", "-n", "sh", "-c", script, "sh", sys.executable, "-m", "pytest", "-q",
               "-p", "no:cacheprovider", "-p", "no:randomly", f"--junitxml={report}",
               str(path)]
        try:
            done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True,
                                  timeout=INNER_TIMEOUT_S, check=False)
            output = done.stdout + done.stderr
        except subprocess.TimeoutExpired as exc:
            output = f"the namespace run timed out after {INNER_TIMEOUT_S} s: {exc.stdout!r}"
        results: dict[str, tuple[str, str]] = {}
        if report.exists():
            for case in ET.parse(report).getroot().iter("testcase"):
                outcome, text = "passed", ""
                for child in case:
                    if child.tag in ("failure", "error"):
                        outcome, text = "failed", (child.text or child.get("message") or "")
                    elif child.tag == "skipped":
                        outcome, text = "skipped", child.get("message") or ""
                results[case.get("name", "")] = (outcome, text)
        results[""] = ("output", output)
        return results


@pytest.hookimpl(tryfirst=True)
def pytest_pyfunc_call(pyfuncitem):
    if INSIDE or pyfuncitem.get_closest_marker("netns") is None:
        return None
    problem = netns_problem()
    if problem is not None:
        pytest.skip(problem)
    path = Path(str(pyfuncitem.path))
    key = str(path)
    if key not in _RESULTS:
        _RESULTS[key] = _run_module(path)
    results = _RESULTS[key]
    outcome, text = results.get(pyfuncitem.name, ("missing", ""))
    if outcome == "skipped":
        pytest.skip(f"(in the namespace) {text}")
    if outcome != "passed":
        tail = results[""][1][-6000:]
        pytest.fail(f"in the network namespace: {outcome}\n{text}\n--- output ---\n{tail}",
                    pytrace=False)
    return True


@pytest.fixture(scope="module")
def isolated():
    """Inside the namespace: assert that ``lo`` is the only interface (socket.if_nameindex,
    which sees this namespace, not the host's /sys/class/net). Outside: nothing."""
    if not INSIDE:
        return False
    names = [name for _, name in socket.if_nameindex()]
    assert names == ["lo"], f"not isolated: interfaces {names}"
    return True
