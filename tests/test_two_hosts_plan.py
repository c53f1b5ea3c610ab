"""A graph split across hosts, before anything starts: --only checked, the plan, the environment, the
firewall's ports, the other side's nodes."""

from __future__ import annotations

import pytest

from conftest import heli_in_process as heli
from heli_nodekit import dds


@pytest.mark.parametrize("argv, message", [
    (["hardware", "--only", "heli_drver"], "--only: unknown node 'heli_drver' (this graph's: heli_driver, "
                                           "heli_controller, heli_quantizer, heli_recorder, heli_foxglove)"),
    (["hardware", "--only", "heli_sim"], "--only: unknown node 'heli_sim'"),
    (["hardware", "--only", "heli_recorder"], "--only heli_recorder: it needs --record DIR"),
    (["hardware", "--only", "heli_driver", "--composed"], "--only runs each node in its own process"),
    (["sim", "--only", "heli_sim", "--composed"], "--only runs each node in its own process"),
])
def test_only_is_checked_before_anything_starts(argv, message, capsys):
    code, out, err = heli(capsys, "run", *argv, "--preflight", "0")
    assert code == 2 and message in err and err.count("\n") == 1, err
    assert "[heli_" not in out and "graph up" not in out


def test_only_starts_its_nodes_and_tells_the_driver_what_runs_elsewhere(tmp_path):
    """--only heli_driver: one process, told which nodes are on the other host and to latch a trip when their
    commands stop (command_loss_trip); the other side gets no driver.  A --set still wins."""
    from heli_bringup.orchestrate import RunOptions, plan
    from heli_bringup.orchestrate.options import SPLIT_COMMAND_LOSS_TRIP

    def build_children(opt):
        return plan(opt).children

    drv = build_children(RunOptions(hardware=True, lockstep=False, only=("heli_driver",)))
    assert [c.name for c in drv] == ["heli_driver"]
    assert "remote_nodes:=heli_controller,heli_quantizer" in drv[0].argv
    assert f"command_loss_trip:={SPLIT_COMMAND_LOSS_TRIP!r}" in drv[0].argv
    ctl = build_children(RunOptions(hardware=True, lockstep=False, only=("heli_controller", "heli_quantizer"),
                                    record=str(tmp_path / "bag")))
    assert [c.name for c in ctl] == ["heli_controller", "heli_quantizer", "heli_recorder"]
    mine = build_children(RunOptions(hardware=True, lockstep=False, only=("heli_driver",),
                                     sets=["heli_driver.command_loss_trip=0.5"]))[0].argv
    assert mine.index("command_loss_trip:=0.5") > mine.index(f"command_loss_trip:={SPLIT_COMMAND_LOSS_TRIP!r}")
    with_quantizer = build_children(RunOptions(hardware=True, lockstep=False, only=("heli_driver", "heli_quantizer")))
    assert f"command_loss_trip:={SPLIT_COMMAND_LOSS_TRIP!r}" in with_quantizer[0].argv  # its input is elsewhere
    from heli_driver.driver_node import command_source

    assert "heli_controller runs on the other host" in command_source("heli_controller")
    assert "heli_quantizer, which runs on the other host" in command_source("heli_controller,heli_quantizer")
    assert command_source("") == " from heli_quantizer"
    whole = build_children(RunOptions(hardware=True, lockstep=False, composed=False))
    assert not any("remote_nodes" in a or "command_loss_trip" in a for c in whole for a in c.argv)


def test_discovery_and_peers_reach_every_process_and_the_start_up_line():
    from heli_bringup.orchestrate import RunOptions, network_line, ros_environment

    base = {"ROS_DOMAIN_ID": "7"}
    env = ros_environment(RunOptions(hardware=True, discovery="localhost", peers=("10.0.0.2", "rig-pc")), base)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env["ROS_STATIC_PEERS"] == "10.0.0.2;rig-pc"
    assert network_line(env).endswith("static peers 10.0.0.2;rig-pc")
    assert ros_environment(RunOptions(), base)["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"  # a whole sim graph
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE" not in ros_environment(RunOptions(only=("heli_sim",)), base)  # split
    sub = ros_environment(RunOptions(discovery="subnet"), base)
    assert sub["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and "SUBNET (UDP)" in network_line(sub)
    # started by a heli process (its LOCALHOST transport in the environment): --discovery still holds
    nested = dds.transport_environment({**base, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    assert "SUBNET (UDP)" in network_line(ros_environment(RunOptions(discovery="subnet"), nested))


def test_the_firewall_ports_of_a_domain_are_rtps_well_known_ports():
    """RTPS 9.6.1.1: PB 7400 + DG 250 * domain (+ d0 0 / d2 1 multicast, d1 10 / d3 11 + PG 2 * i unicast)."""
    assert dds.udp_ports(0, 3) == ("UDP 7400 and 7401 (discovery and user multicast, group 239.255.0.1), 7410-7415 "
                                   "(unicast, two per process, for 3 processes)")
    assert "UDP 12650 and 12651" in dds.udp_ports(21) and "12660-12699" in dds.udp_ports(21)


def test_the_other_sides_nodes_are_read_from_its_orchestrators_name():
    from heli_bringup.orchestrate import RunOptions
    from heli_bringup.orchestrate.plan import plant_waits_for
    from heli_bringup.orchestrate.sides import ORCHESTRATOR, other_sides

    names = ["heli_driver", f"{ORCHESTRATOR}_driver", f"{ORCHESTRATOR}_controller_quantizer_recorder"]
    remote = other_sides(names, me=f"{ORCHESTRATOR}_driver")
    assert remote == {"heli_controller", "heli_quantizer", "heli_recorder"}
    assert other_sides(names[:2], me=f"{ORCHESTRATOR}_driver") is None  # not up yet
    assert plant_waits_for(RunOptions(lockstep=True), remote) == ["wait_for_subscribers:=2", "wait_for_recorder:=true"]
    assert plant_waits_for(RunOptions(lockstep=True), {"heli_controller"}) == []
