"""What a run is asked to do (:class:`RunOptions`), checked, and the environment its processes get."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from heli_nodekit import dds

from ..graphs import GRAPHS, LIVE, RECORDER, node_names

__all__ = ["RunOptions", "Refused", "check_free_space", "ros_environment", "network_line", "graph_of", "split",
           "RT_PRIORITY", "RECORDER_GRACE", "SPLIT_COMMAND_LOSS_TRIP"]


@dataclass
class RunOptions:
    case: int = 2
    controller: str = "irlc"
    duration: float = 30.0
    lockstep: bool = True
    composed: bool = False
    params: list[str] = field(default_factory=list)
    sets: list[str] = field(default_factory=list)  # node.param=value
    wait_for_subscribers: int = 1
    discovery_timeout: float = 30.0
    record: str | None = None  # bag directory (heli_recorder runs as its own process)
    hardware: bool = False  # the driver instead of the sim (real time only, the driver in its own process)
    emulated: bool = False  # hardware graph on the emulated board
    arm: bool = False  # hardware graph: arm the driver at start
    wait_for_reset: bool = False  # hardware graph with a duration: a trip does not end the run
    rt: bool = False  # hardware graph: the board loop at SCHED_FIFO 50 with its memory locked
    timeout: float | None = None  # wall seconds before the run is aborted as failed
    domain: int | None = None  # ROS_DOMAIN_ID for every process (None: the environment's)
    preflight: float = 2.0  # s to look for another graph in the domain before starting anything (0: none)
    live: int | None = None  # port of the live view (heli_foxglove), None: none
    live_host: str = "127.0.0.1"  # its bind address
    only: tuple[str, ...] = ()  # the graph's nodes this run starts (--only; empty: all); the others run elsewhere
    discovery: str | None = None  # subnet | localhost: ROS_AUTOMATIC_DISCOVERY_RANGE (None: the environment's)
    peers: tuple[str, ...] = ()  # ROS_STATIC_PEERS (hosts discovered by unicast)


#: ``--rt``: the board loop's SCHED_FIFO priority (ros2_control's controller_manager default).
RT_PRIORITY = 50
#: The recorder's time to drain on the way out (its drain_timeout) plus a margin, before SIGKILL, s.
RECORDER_GRACE = 20.0
#: Plant seconds a recording is assumed to last when the run has no duration (the hardware graph).
UNBOUNDED_RECORDING_S = 600.0
#: The driver's command_loss_trip when the rest of the loop runs elsewhere (--only): 100 periods without a command
#: latch a trip, so a link that comes back does not hand the helicopter back to the other host by itself.
SPLIT_COMMAND_LOSS_TRIP = 0.2


def check_free_space(bag: Path, opt: RunOptions) -> None:
    """Refuse a recording the disk cannot hold (heli_bag.storage.bytes_needed: twice the measured rate)."""
    import shutil

    from heli_bag.storage import bytes_needed

    where = next(p for p in [bag, *bag.parents] if p.exists())
    free = shutil.disk_usage(where).free
    seconds = opt.duration if opt.duration > 0 else UNBOUNDED_RECORDING_S
    need = bytes_needed(seconds)
    if free < need:
        raise ValueError(f"--record: {where} has {free / 2**20:.1f} MiB free; {seconds:g} s of recording needs "
                         f"about {need / 2**20:.0f} MiB: free some space or record elsewhere")


class Refused(RuntimeError):
    """The run was refused before (or stopped during) its start: the domain is not ours alone."""


def ros_environment(opt: RunOptions, base: dict | None = None) -> dict:
    """The environment of every process of the run: ``--domain`` as ROS_DOMAIN_ID, ``--discovery`` as
    ROS_AUTOMATIC_DISCOVERY_RANGE, ``--peers`` as ROS_STATIC_PEERS; a whole sim graph needs no network, so
    it discovers on this machine only unless the range is set (a graph split with --only: the network's)."""
    env = dict(os.environ if base is None else base)
    if opt.domain is not None:
        env["ROS_DOMAIN_ID"] = str(opt.domain)
    if opt.discovery is not None:
        env = dds.own_settings_removed(env)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = opt.discovery.upper()
    if opt.peers:
        env["ROS_STATIC_PEERS"] = ";".join(opt.peers)
    if not opt.hardware and not opt.only and not env.get("ROS_AUTOMATIC_DISCOVERY_RANGE"):
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def network_line(env: dict) -> str:
    """What the start-up line says about the network: domain, discovery range and transport."""
    peers = f", static peers {env['ROS_STATIC_PEERS']}" if env.get("ROS_STATIC_PEERS") else ""
    return f"ROS_DOMAIN_ID {env.get('ROS_DOMAIN_ID', '0')}, discovery {dds.describe(env)}{peers}"


def graph_of(opt: RunOptions):
    return GRAPHS["hardware" if opt.hardware else "sim"]


def split(opt: RunOptions) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``(here, elsewhere)``: the graph's nodes this run starts and those another orchestrator runs
    (``--only``, checked: ValueError naming what is wrong)."""
    names = node_names(graph_of(opt))
    if not opt.only:
        return names, ()
    observers = {RECORDER.name: (opt.record, "--record DIR"), LIVE.name: (opt.live is not None, "--live")}
    for n in opt.only:
        if n in observers and not observers[n][0]:
            raise ValueError(f"--only {n}: it needs {observers[n][1]} (which starts it on this side)")
        if n not in names and n not in observers:
            raise ValueError(f"--only: unknown node {n!r} (this graph's: {', '.join([*names, *observers])})")
    here = tuple(n for n in names if n in opt.only)
    if opt.composed:
        raise ValueError("--only runs each node in its own process: drop --composed")
    if not here and not opt.record and opt.live is None:
        raise ValueError("--only: no node of the graph to run here")
    return here, tuple(n for n in names if n not in here)
