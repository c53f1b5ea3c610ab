"""``heli nodes``: the nodes this host sees in the domain, and the host each runs on (docs/networking.md "Two PCs")."""

from __future__ import annotations

import os
import sys

from heli_nodekit import dds
from heli_nodekit.exit_codes import Exit

from ...graphs import GRAPHS
from ..api import add_domain, add_network, add_timeout

NAME = "nodes"
HELP = "the nodes this host sees in the domain, and the host each runs on (two PCs: run it on both)"


def add_arguments(nd) -> None:
    add_timeout(nd, 3.0, "seconds to listen")
    add_domain(nd, "")
    add_network(nd)


def main(args) -> int:
    """Which nodes this host sees in the domain, and on which host each runs (docs/networking.md "Two PCs")."""
    from ...orchestrate import RunOptions, network_line, ros_environment
    from ...services import graph_nodes

    env = ros_environment(RunOptions(hardware=True, domain=args.domain, discovery=args.discovery, peers=args.peers))
    os.environ.update(env)  # read by rcl and Fast DDS when the node starts (this process only)
    print(f"heli: {network_line(env)}; looking for {args.timeout:g} s", flush=True)
    print(f"heli: Fast DDS uses {dds.udp_ports(int(env.get('ROS_DOMAIN_ID', '0')))} in this domain", flush=True)
    found = graph_nodes(args.timeout)
    for name, host in found:
        print(f"  {name:28s} {('on ' + host) if host else '(no /diagnostics: host unknown)'}")
    names = {n for n, _ in found}
    for graph, nodes in GRAPHS.items():
        have = [n.name for n in nodes if n.name in names]
        if have:
            missing = [n.name for n in nodes if n.name not in names]
            print(f"heli: the {graph} graph: " + (f"missing {', '.join(missing)}" if missing else "every node seen"))
    if not found:
        print("heli: no node seen (same ROS_DOMAIN_ID and discovery on both hosts? firewall: docs/networking.md "
              "'Two PCs')",
              file=sys.stderr)
        return Exit.FAILED
    return Exit.OK
