"""The graph's processes talk DDS over UDP, never through Fast DDS's shared memory (heli_nodekit/dds.py:
its port health check froze the driver process for 333 ms when a participant appeared, so that the HIL
watchdog expired), and processes with Fast DDS's defaults (a lab user's ros2 topic echo) still hear them."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from conftest import BASE_DOMAIN, PLAIN_ENV, ROOT
from heli_nodekit.dds import LOCALHOST_PROFILE, WRITERS_PROFILE, describe, own_settings_removed, transport_environment
from rosutil import NodeProc

RANGE = "ROS_AUTOMATIC_DISCOVERY_RANGE"


@pytest.mark.parametrize("env, want", [
    ({RANGE: "LOCALHOST"}, {RANGE: "SYSTEM_DEFAULT", "FASTRTPS_DEFAULT_PROFILES_FILE": str(LOCALHOST_PROFILE)}),
    ({"ROS_LOCALHOST_ONLY": "1"}, {RANGE: "SYSTEM_DEFAULT", "FASTRTPS_DEFAULT_PROFILES_FILE": str(LOCALHOST_PROFILE)}),
    ({}, {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "FASTRTPS_DEFAULT_PROFILES_FILE": str(WRITERS_PROFILE)}),
    ({RANGE: "SUBNET", "ROS_STATIC_PEERS": "10.0.0.2"},
     {RANGE: "SUBNET", "ROS_STATIC_PEERS": "10.0.0.2", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
      "FASTRTPS_DEFAULT_PROFILES_FILE": str(WRITERS_PROFILE)}),
    ({RANGE: "LOCALHOST", "ROS_STATIC_PEERS": "10.0.0.2"}, {RANGE: "LOCALHOST", "ROS_STATIC_PEERS": "10.0.0.2"}),
    ({RANGE: "OFF"}, {RANGE: "OFF"}),
    ({RANGE: "LOCALHOST", "FASTDDS_BUILTIN_TRANSPORTS": "SHM"}, {RANGE: "LOCALHOST",
                                                                 "FASTDDS_BUILTIN_TRANSPORTS": "SHM"}),
    ({"FASTRTPS_DEFAULT_PROFILES_FILE": "/lab/fastdds.xml"}, {"FASTRTPS_DEFAULT_PROFILES_FILE": "/lab/fastdds.xml"}),
])
def test_the_transport_rule_and_a_users_own_choice_wins(env, want):
    assert transport_environment(env) == want
    assert transport_environment(want) == want  # applying it twice changes nothing (a child of a graph process)
    left = own_settings_removed(want)  # a child told another range keeps none of this process's own profiles
    assert left.get("FASTRTPS_DEFAULT_PROFILES_FILE") not in (str(LOCALHOST_PROFILE), str(WRITERS_PROFILE)), left


def test_the_line_says_which_transport():
    assert describe({RANGE: "LOCALHOST"}) == "LOCALHOST (UDP)"
    assert describe({}) == "SUBNET (the default) (UDP)"
    assert describe({RANGE: "LOCALHOST", "FASTDDS_BUILTIN_TRANSPORTS": "SHM"}) == \
        "LOCALHOST (Fast DDS transports as configured)"


def test_the_localhost_profile_is_udp_on_loopback_only():
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    root = ET.parse(LOCALHOST_PROFILE).getroot()
    assert [t.text for t in root.iterfind(".//f:transport_descriptor/f:type", ns)] == ["UDPv4"]
    assert [a.text for a in root.iterfind(".//f:interfaceWhiteList/f:address", ns)] == ["127.0.0.1"]
    assert root.find(".//f:participant/f:rtps/f:useBuiltinTransports", ns).text == "false"
    assert [a.text for a in root.iterfind(".//f:initialPeersList//f:address", ns)] == ["127.0.0.1"]


def _default_periods(element: str, path: str) -> list[tuple[int, int]]:
    """(sec, nanosec) at ``path`` under the default ``element`` profile of each Fast DDS profile file."""
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    out = []
    for profile in (LOCALHOST_PROFILE, WRITERS_PROFILE):
        (e,) = ET.parse(profile).getroot().iterfind(f".//f:{element}", ns)
        assert e.get("is_default_profile") == "true"
        period = e.find("/".join(f"f:{part}" for part in path.split("/")), ns)
        out.append((int(period.find("f:sec", ns).text), int(period.find("f:nanosec", ns).text)))
    return out


def test_both_profiles_give_every_writer_the_same_100_ms_heartbeat():
    """A reader acknowledges when a heartbeat asks: Fast DDS's 3 s default made each node's way out wait up to 3 s
    for its final report's acknowledgement (heli_nodekit/dds.py)."""
    assert _default_periods("data_writer", "times/heartbeatPeriod") == [(0, 100_000_000)] * 2


def test_both_profiles_announce_every_participant_every_500_ms():
    """A new participant (a `heli param` call) learns of the running ones from their announcements: with Fast
    DDS's 3 s period a call waited 0-2 s for its service (bimodal, measured), with 500 ms at most ~0.5 s; a graph's
    start-up discovery is quicker for the same reason (heli_nodekit/dds.py)."""
    periods = _default_periods("participant", "rtps/builtin/discovery_config/leaseAnnouncement")
    assert periods == [(0, 500_000_000)] * 2


#: In a probe script: how many of Fast DDS's shared-memory files its own process maps.
_SHM_COUNT = 'sum("/dev/shm/fastrtps" in line for line in open(f"/proc/{os.getpid()}/maps"))'

_LISTENER = """
import os, sys, time, rclpy
from diagnostic_msgs.msg import DiagnosticArray
from heli_msgs_py.interface import DIAGNOSTICS_QOS, TOPICS
rclpy.init()
node = rclpy.create_node("plain_listener")
heard = set()
node.create_subscription(DiagnosticArray, TOPICS["diagnostics"], lambda m: heard.update(s.name for s in m.status),
                         DIAGNOSTICS_QOS)
end = time.monotonic() + 40.0
while time.monotonic() < end and not any("heli_quantizer" in h for h in heard):
    rclpy.spin_once(node, timeout_sec=0.1)
print("heard", any("heli_quantizer" in h for h in heard), "shm", SHM_COUNT)
"""


def _shm_mappings(pid: int) -> list[str]:
    with open(f"/proc/{pid}/maps") as f:
        return [line.split()[-1] for line in f if "/dev/shm/fastrtps" in line]


def test_a_node_started_from_a_plain_localhost_shell_uses_no_shared_memory_and_is_heard_by_one_that_does():
    """The node gets the shell's plain LOCALHOST environment: its own start-up (the runner) makes it UDP.
    The listener keeps Fast DDS's defaults (shared memory mapped: the check sees it where it is)."""
    node = NodeProc("heli_control.quantizer_node", "--params-file", str(ROOT / "config" / "quantizer.yaml"),
                    domain=BASE_DOMAIN, env=PLAIN_ENV)
    try:
        r = subprocess.run([sys.executable, "-c", _LISTENER.replace("SHM_COUNT", _SHM_COUNT)],
                           capture_output=True, text=True, timeout=90,
                           env=dict(PLAIN_ENV, ROS_DOMAIN_ID=str(BASE_DOMAIN)))
        assert node.proc.poll() is None, node.output()
        assert _shm_mappings(node.proc.pid) == []
    finally:
        assert node.stop() == 0, node.output()
    assert r.returncode == 0, r.stderr[-2000:]
    heard, shm = r.stdout.split()[1], int(r.stdout.split()[3])
    assert heard == "True", r.stdout + node.output()
    assert shm > 0, r.stdout  # the listener, with Fast DDS's defaults, does map shared memory


_MONITOR = """
import os
from heli_bringup.orchestrate.monitor import Monitor
m = Monitor(env={"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
print("shm", SHM_COUNT)
m.close()
"""


def test_the_orchestrators_own_node_from_a_plain_shell_uses_no_shared_memory():
    """The orchestrator's node gets the run's environment only while it starts (heli_bringup/orchestrate/monitor.py,
    Monitor); Fast DDS reads the transport profile when that node creates the participant, so the
    environment must hold until then (it did not: shared memory, and Fast DDS's default discovery)."""
    r = subprocess.run([sys.executable, "-c", _MONITOR.replace("SHM_COUNT", _SHM_COUNT)],
                       capture_output=True, text=True, timeout=60,
                       env=dict(PLAIN_ENV, ROS_DOMAIN_ID=str(BASE_DOMAIN)))
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["shm", "0"], r.stdout
