"""The graph's processes talk DDS over UDP, never through Fast DDS's shared memory (heli_msgs_py/dds.py:
its port health check froze the driver process for 333 ms when a participant appeared, so that the HIL
watchdog expired), and processes with Fast DDS's defaults (a lab user's ros2 topic echo) still hear them."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from heli_msgs_py.dds import LOCALHOST_PROFILE, describe, transport_environment
from conftest import BASE_DOMAIN, PLAIN_ENV, ROOT
from rosutil import NodeProc

RANGE = "ROS_AUTOMATIC_DISCOVERY_RANGE"


@pytest.mark.parametrize("env, want", [
    ({RANGE: "LOCALHOST"}, {RANGE: "SYSTEM_DEFAULT", "FASTRTPS_DEFAULT_PROFILES_FILE": str(LOCALHOST_PROFILE)}),
    ({"ROS_LOCALHOST_ONLY": "1"}, {RANGE: "SYSTEM_DEFAULT", "FASTRTPS_DEFAULT_PROFILES_FILE": str(LOCALHOST_PROFILE)}),
    ({}, {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}),
    ({RANGE: "SUBNET", "ROS_STATIC_PEERS": "10.0.0.2"},
     {RANGE: "SUBNET", "ROS_STATIC_PEERS": "10.0.0.2", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}),
    ({RANGE: "LOCALHOST", "ROS_STATIC_PEERS": "10.0.0.2"}, {RANGE: "LOCALHOST", "ROS_STATIC_PEERS": "10.0.0.2"}),
    ({RANGE: "OFF"}, {RANGE: "OFF"}),
    ({RANGE: "LOCALHOST", "FASTDDS_BUILTIN_TRANSPORTS": "SHM"}, {RANGE: "LOCALHOST", "FASTDDS_BUILTIN_TRANSPORTS": "SHM"}),
    ({"FASTRTPS_DEFAULT_PROFILES_FILE": "/lab/fastdds.xml"}, {"FASTRTPS_DEFAULT_PROFILES_FILE": "/lab/fastdds.xml"}),
])
def test_the_transport_rule_and_a_users_own_choice_wins(env, want):
    assert transport_environment(env) == want
    assert transport_environment(want) == want  # applying it twice changes nothing (a child of a graph process)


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
maps = open(f"/proc/{os.getpid()}/maps").read()
print("heard", any("heli_quantizer" in h for h in heard), "shm", sum("/dev/shm/fastrtps" in l for l in maps.splitlines()))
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
        r = subprocess.run([sys.executable, "-c", _LISTENER], capture_output=True, text=True, timeout=90,
                           env=dict(PLAIN_ENV, ROS_DOMAIN_ID=str(BASE_DOMAIN)))
        assert node.proc.poll() is None, node.output()
        assert _shm_mappings(node.proc.pid) == []
    finally:
        assert node.stop() == 0, node.output()
    assert r.returncode == 0, r.stderr[-2000:]
    heard, shm = r.stdout.split()[1], int(r.stdout.split()[3])
    assert heard == "True", r.stdout + node.output()
    assert shm > 0, r.stdout  # the listener, with Fast DDS's defaults, does map shared memory


def test_every_process_of_a_run_from_a_plain_shell_uses_no_shared_memory(tmp_path):
    """``heli run`` from a lab user's shell: the orchestrator's own node (its environment is the run's only
    until its participant exists) and every node process, recorder included."""
    from rosutil import Proc

    g = Proc([sys.executable, "-m", "heli_bringup", "run", "sim", "--realtime", "--duration", "60", "--record",
              str(tmp_path / "bag")], domain=BASE_DOMAIN, env=PLAIN_ENV)
    children: list[int] = []
    try:
        g.wait_for("graph up", timeout=90)
        children = g.children()
        pids = [g.proc.pid] + children
        assert len(pids) >= 5, g.output()  # the orchestrator, sim, controller, quantizer, recorder
        mapped = {pid: _shm_mappings(pid) for pid in pids}
        assert all(m == [] for m in mapped.values()), mapped
    finally:
        g.stop()
        left = _reap(children)
    assert not left, f"the run left processes behind: {left}\n{g.output()[-2000:]}"


def _reap(pids: list[int], timeout: float = 20.0) -> list[int]:
    """Wait for ``pids`` (the graph's processes) to end; SIGKILL and return those still there after ``timeout``:
    a real-time graph left running would load every test after this one."""
    import os
    import signal
    import time

    end = time.monotonic() + timeout
    alive = list(pids)
    while alive and time.monotonic() < end:
        alive = [p for p in alive if os.path.exists(f"/proc/{p}") and "zombie" not in _state(p)]
        time.sleep(0.1)
    for p in alive:
        try:
            os.kill(p, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return alive


def _state(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/status") as f:
            return next((line for line in f if line.startswith("State:")), "").lower()
    except OSError:
        return "zombie"
