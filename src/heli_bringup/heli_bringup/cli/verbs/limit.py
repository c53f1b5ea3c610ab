"""``heli limit V``: every voltage limit of the running loop set, in the order the nodes accept."""

from __future__ import annotations

import sys

from heli_nodekit.exit_codes import Exit

from ..api import add_domain, add_timeout, voltage

NAME = "limit"
HELP = "set every voltage limit of the running loop (controller, quantizer, driver) in the order they accept"


def add_arguments(lim) -> None:
    lim.add_argument("volts", type=voltage, help="V (inf: none; the driver allows at most 24)")
    add_timeout(lim, 5.0, "seconds to wait for the nodes")
    add_domain(lim)


def main(args) -> int:
    from ...services import ServiceClient

    with ServiceClient(timeout=args.timeout, domain=args.domain) as c:
        results = c.set_voltage_limit(args.volts)
    for r in results:
        print(f"heli: {r.name} = {args.volts:g} V" if r.successful else f"heli: {r.name} refused: {r.reason}",
              file=sys.stdout if r.successful else sys.stderr)
    return Exit.OK if all(r.successful for r in results) else Exit.FAILED
