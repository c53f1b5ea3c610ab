"""The middleware settings every process of the graph starts with: DDS over UDP, never Fast DDS's
shared memory (SHM).

Why.  Fast DDS 2.14 checks a peer's SHM port the first time it sends to it, and a failed check holds the
send locks for 333 ms while rclpy holds the GIL: the whole process freezes (the driver's HIL watchdog
expired that way).  UDP has no such check (docs/design-notes.md, "The middleware").

How.  ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` makes rmw_fastrtps add an SHM transport whatever
the environment says, so that range becomes ``SYSTEM_DEFAULT`` with the Fast DDS profile next to this
file (UDPv4 on 127.0.0.1, unicast discovery to 127.0.0.1: the same reach); any other range (SUBNET,
the default, with or without ROS_STATIC_PEERS) keeps rmw's discovery and gets
``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` and the profile with only the writers' setting below.  Processes
with the default Fast DDS settings (a lab user's ``ros2 topic echo``) still talk to the graph: over UDP,
as they would with a process on another host.
A user's own ``FASTDDS_BUILTIN_TRANSPORTS`` or Fast DDS profile file is kept as it is.

The writers' heartbeat.  Both profiles make every reliable writer send its heartbeat every 100 ms instead of
Fast DDS's 3 s: a reader acknowledges what it has when a heartbeat asks, so a node's way out
(``wait_for_all_acked`` on its final report, heli_nodekit.runner) waited up to 3 s per node for that question
(1.2-1.8 s measured per node, 4 s of a 2 s lockstep run's 15 s), and a lost last sample is repaired within
100 ms rather than 3 s.  A heartbeat goes out only while a writer has samples not yet acknowledged.

The participants' announcement.  Both profiles announce each participant every 500 ms instead of 3 s.  A process
that joins a running graph (``heli param``, ``heli nodes``, a test's probe) learns of the running participants
from their announcements: with 3 s, a ``heli param get`` waited 0 or ~2 s for the node's service (bimodal, 10
calls each way: 1.5-4.1 s a call), with 500 ms at most 0.5 s; a graph's own start-up is quicker for the same
reason.  The cost: a ~300-byte packet per participant and peer port every 500 ms.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

__all__ = ["LOCALHOST_PROFILE", "WRITERS_PROFILE", "transport_environment", "own_settings_removed", "describe",
           "udp_ports", "apply", "init"]

#: The Fast DDS profile of a LOCALHOST graph without SHM.
LOCALHOST_PROFILE = Path(__file__).with_name("fastdds_localhost_udp.xml")
#: ... of any other range: the writers' setting only (rmw's discovery, UDP by FASTDDS_BUILTIN_TRANSPORTS).
WRITERS_PROFILE = Path(__file__).with_name("fastdds_writers_udp.xml")

_RANGE = "ROS_AUTOMATIC_DISCOVERY_RANGE"
_USER_CHOICES = ("FASTDDS_BUILTIN_TRANSPORTS", "FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def _localhost(env: Mapping[str, str]) -> bool:
    """LOCALHOST discovery as rcl reads it (the deprecated ROS_LOCALHOST_ONLY=1 forces it)."""
    return env.get(_RANGE) == "LOCALHOST" or (env.get("ROS_LOCALHOST_ONLY") == "1" and not env.get(_RANGE))


def transport_environment(env: Mapping[str, str]) -> dict[str, str]:
    """``env`` with the graph's transport settings added (a copy; see the module's text)."""
    out = dict(env)
    if any(out.get(k) for k in _USER_CHOICES):
        return out  # the user chose the transports
    if _localhost(out):
        if out.get("ROS_STATIC_PEERS"):
            return out  # LOCALHOST with extra peers: rmw's own setting is the only one that has them
        out.pop("ROS_LOCALHOST_ONLY", None)
        out[_RANGE] = "SYSTEM_DEFAULT"
        out["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(LOCALHOST_PROFILE)
    elif out.get(_RANGE, "SUBNET") in ("", "SUBNET"):
        out["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
        out["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(WRITERS_PROFILE)
    return out


def own_settings_removed(env: Mapping[str, str]) -> dict[str, str]:
    """``env`` without what :func:`transport_environment` put there (a copy): a process started by a heli
    process, told another discovery range, must not keep its parent's LOCALHOST profile."""
    out = dict(env)
    if out.get("FASTRTPS_DEFAULT_PROFILES_FILE") == str(WRITERS_PROFILE):
        del out["FASTRTPS_DEFAULT_PROFILES_FILE"]
        if out.get("FASTDDS_BUILTIN_TRANSPORTS") == "UDPv4":
            del out["FASTDDS_BUILTIN_TRANSPORTS"]
    if out.get("FASTRTPS_DEFAULT_PROFILES_FILE") == str(LOCALHOST_PROFILE):
        del out["FASTRTPS_DEFAULT_PROFILES_FILE"]
        if out.get(_RANGE) == "SYSTEM_DEFAULT":
            del out[_RANGE]
    return out


def describe(env: Mapping[str, str]) -> str:
    """The discovery range and transport that ``env`` gives a process of the graph, in words."""
    eff = transport_environment(env)
    if eff.get("FASTRTPS_DEFAULT_PROFILES_FILE") == str(LOCALHOST_PROFILE):
        return "LOCALHOST (UDP)"
    rng = eff.get(_RANGE) or "SUBNET (the default)"
    if eff.get("FASTDDS_BUILTIN_TRANSPORTS") == "UDPv4":
        return f"{rng} (UDP)"
    return f"{rng} (Fast DDS transports as configured)"


def udp_ports(domain: int, participants: int = 20) -> str:
    """The UDP ports Fast DDS uses in ``domain`` (the RTPS well-known ports: PB 7400, DG 250, PG 2, offsets
    d0..d3 = 0, 10, 1, 11), for ``participants`` processes on a host -- what a lab's firewall must let through."""
    base = 7400 + 250 * domain
    return (f"UDP {base} and {base + 1} (discovery and user multicast, group 239.255.0.1), "
            f"{base + 10}-{base + 11 + 2 * (participants - 1)} (unicast, two per process, for {participants} "
            f"processes)")


def apply(environ=os.environ) -> None:
    """Put the graph's transport settings into ``environ`` (this process's environment by default)."""
    new = transport_environment(environ)
    for k in set(environ) - set(new):
        del environ[k]
    environ.update(new)


def init(**kwargs) -> None:
    """``rclpy.init(**kwargs)`` with the graph's transport settings in this process's environment
    (rmw reads them when the context's first node creates its participant)."""
    import rclpy

    apply()
    rclpy.init(**kwargs)
