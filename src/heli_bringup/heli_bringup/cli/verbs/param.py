"""``heli param list|get|set|dump NODE``: a running node's parameters through its standard services (like
ros2 param)."""

from __future__ import annotations

import sys

from heli_nodekit.exit_codes import Exit

from ..api import add_domain, add_timeout, sub_parser

NAME = "param"
HELP = "a running node's parameters (like ros2 param), through its standard services"


def add_arguments(pa) -> None:
    ps = pa.add_subparsers(dest="param_cmd", required=True, metavar="ACTION")
    for name, text in (("list", "the node's parameter names"), ("get", "parameter values"),
                       ("set", "set one parameter live (the node may refuse, with its reason)"),
                       ("dump", "every parameter, as a params file (YAML)")):
        q = sub_parser(ps, name, help=text)
        q.add_argument("node", help="node name, e.g. heli_controller")
        add_timeout(q, 5.0)
        add_domain(q)
        q.add_argument("--direct", action="store_true",
                       help="call the node's services from this process over DDS, not through the running heli "
                            "run's relay (heli_bringup/relay.py; the default when one serves this domain)")
        if name == "list":
            q.add_argument("--describe", action="store_true", help="with descriptions and allowed ranges")
        elif name == "get":
            q.add_argument("names", nargs="+", metavar="NAME")
        elif name == "set":
            q.add_argument("name")
            q.add_argument("value", help="YAML, as ros2 param set takes it: 0.05, true, \"[12.0, 12.0]\"")


def main(args) -> int:
    from ...relay import RelayClient, Refusal, find_relay

    relay = None if args.direct else find_relay(args.domain)
    checked = None
    if args.param_cmd == "set" and relay is None:  # refused in the start-time checks' words, before any DDS
        from ...overrides import check_live

        try:
            checked = check_live(args.node, args.name, args.value)
        except ValueError as e:
            print(f"heli: {e}", file=sys.stderr)
            return Exit.USAGE
    try:
        return _call(RelayClient(relay, args.timeout) if relay else _direct(args), args, checked)
    except Refusal as e:  # the relay's check_live: the same words
        print(f"heli: {e}", file=sys.stderr)
        return Exit.USAGE


def _direct(args):
    from ...services import ServiceClient

    return ServiceClient(timeout=args.timeout, domain=args.domain)


def _call(client, args, checked) -> int:
    """The action through ``client`` (a relay's or this process's own): what is printed, the exit code."""
    from ...relay import RelayClient

    with client as c:
        if args.param_cmd == "list":
            names = c.list_parameters(args.node)
            if args.describe:
                for name, d in c.describe(args.node, names).items():
                    ro = " (read-only)" if d.read_only else ""
                    print(f"  {name}{ro}: {d.description}  {d.additional_constraints}".rstrip())
            else:
                print("\n".join(f"  {n}" for n in names))
        elif args.param_cmd == "get":
            values = c.get_parameters(args.node, args.names)
            missing = [n for n, v in values.items() if v is None]
            for n, v in values.items():
                if v is not None:
                    print(f"{n}: {v}" if len(args.names) > 1 else v)
            if missing:
                print(f"heli: {args.node} has no parameter {', '.join(missing)}", file=sys.stderr)
                return Exit.USAGE
        elif args.param_cmd == "set":
            if isinstance(c, RelayClient):  # the relay checks the text as check_live does, then sets it
                r = c.set_checked(args.node, args.name, args.value)
            else:
                r = (c.set_parameter(args.node, args.name, args.value) if checked is None
                     else c.set_value(args.node, args.name, checked))
            if not r.successful:
                print(f"heli: {args.node} refused {args.name}: {r.reason or 'no reason given'}", file=sys.stderr)
                return Exit.FAILED
            print(f"Set parameter {args.name} successful")
        else:  # dump
            import yaml

            print(yaml.safe_dump(c.dump(args.node), sort_keys=False), end="")
    return Exit.OK
