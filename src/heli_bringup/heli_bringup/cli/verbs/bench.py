"""``heli bench``: the performance targets measured on this machine (or a soak, or the stall faults)."""

from __future__ import annotations

import json
from pathlib import Path

from heli_nodekit.exit_codes import Exit

from ..api import minutes

NAME = "bench"
HELP = "measure the graph, the controllers and the recorder on this machine"


def add_arguments(bn) -> None:
    bn.add_argument("--quick", action="store_true", help="4 s per graph run instead of 20 s")
    bn.add_argument("--json", metavar="FILE", help="also write every figure to FILE")
    bn.add_argument("--soak", type=minutes, metavar="MINUTES", help="instead: the composed emulated hardware "
                    "graph with the recorder for MINUTES (freshness per minute, RSS, bag size, losses)")
    bn.add_argument("--faults", action="store_true", help="instead: stalls of 0.2, 1 and 3 s of each loop process "
                    "of the emulated separate hardware graph (tripped? RMS |z1| after the resume against a run "
                    "without a stall)")


def main(args) -> int:
    from ...bench import run_bench, soak, soak_table, table, verdicts

    if args.soak is not None:
        res = soak(args.soak)
        print(soak_table(res))
    elif args.faults:
        from ...stalls import fault_rows, fault_table

        res = fault_rows()
        print(fault_table(res))
    else:
        res = run_bench(quick=args.quick)
        res["targets"] = {k: {"value": v, "met": m} for k, (v, m) in verdicts(res).items()}
        print(table(res))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2, default=lambda v: None) + "\n")
        print(f"wrote {args.json}")
    return Exit.OK
