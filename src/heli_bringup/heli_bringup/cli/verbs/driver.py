"""``heli arm|disarm|reset|zero-encoders``: the driver's lifecycle (arm = activate, disarm = deactivate, as
``ros2 lifecycle set heli_driver ...``) and its services (std_srvs), as a person at the rig calls them."""

from __future__ import annotations

import sys

from heli_nodekit.exit_codes import Exit

from ..api import add_domain, add_timeout

#: The verbs (heli_bringup.lifecycle_client.GOALS and services.DRIVER_SERVICES say what each calls).
NAMES = {"arm": "arm the driver: its lifecycle to ACTIVE (configure first if unconfigured; amplifiers on, "
                "commands applied)",
         "disarm": "disarm the driver: its lifecycle to INACTIVE (0 V, amplifiers off, the board stays open)",
         "reset": "clear a latched trip (refused while its cause persists)",
         "zero-encoders": "take the current attitude as pitch = yaw = 0 (disarmed only)"}


def add_arguments(q) -> None:
    q.add_argument("--node", default="heli_driver", help="the driver node's name")
    add_timeout(q, 5.0, "seconds to wait for the service")
    add_domain(q)


def main(args) -> int:
    from ...services import ServiceClient

    with ServiceClient(timeout=args.timeout, domain=args.domain) as c:
        ok, message = c.driver(args.verb, args.node)
    print(f"heli: {args.node}: {message}", file=sys.stdout if ok else sys.stderr)
    return Exit.OK if ok else Exit.FAILED
