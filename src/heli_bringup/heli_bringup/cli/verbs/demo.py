"""``heli demo``: the main job — ``heli run`` with fixed arguments, through run's own parser."""

from __future__ import annotations

from ..api import build_parser
from . import run

NAME = "demo"
HELP = ("the main job: case 2 IRLC through the graph in lockstep, recorded to runs/<time>/, metrics and figures "
        "from the bag")

#: What ``heli demo`` runs: a ``heli run`` command line, parsed by the same parser as the user's own (so the
#: demo cannot drift from ``run``: README "Quick start").
DEMO_ARGV = ("run", "sim", "--case", "2", "--controller", "irlc", "--lockstep", "--duration", "30", "--report")


def add_arguments(_p) -> None:
    pass


def main(_args) -> int:
    print(f"heli: demo = heli {' '.join(DEMO_ARGV)}", flush=True)
    args = build_parser([run]).parse_args(list(DEMO_ARGV))
    return args.func(args)
