"""``heli bench``: the performance targets measured on this machine (or a soak, or the stall faults)."""

from __future__ import annotations

import datetime
import json
import sys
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
    bn.add_argument("--markdown", metavar="DIR", help="instead of measuring: render the results in DIR/*.json (heli "
                    "bench --json) into the performance page (--page)")
    bn.add_argument("--page", default="docs/performance.md", help="with --markdown: the page whose measured part is "
                    "rewritten")


def main(args) -> int:
    from ...bench import run_bench, soak, soak_table, table, verdicts
    from ...bench.runs import machine

    if args.markdown:
        return _markdown(Path(args.markdown), Path(args.page))
    if args.soak is not None:
        res = soak(args.soak)
        text = soak_table(res)
    elif args.faults:
        from ...stalls import fault_rows, fault_table

        res = fault_rows()
        text = fault_table(res)
    else:
        res = run_bench(quick=args.quick)
        res["targets"] = {k: {"value": v, "met": m} for k, (v, m) in verdicts(res).items()}
        text = table(res)
    print(text)
    if args.json:
        res.setdefault("machine", machine())  # the machine and the time of every result (docs/bench/)
        res.setdefault("date", datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"))
        Path(args.json).write_text(json.dumps(res, indent=2, default=lambda v: None) + "\n")
        print(f"wrote {args.json}")
    return Exit.OK


def _markdown(bench_dir: Path, page: Path) -> int:
    from ...bench.page import results, rewrite

    if not bench_dir.is_dir() or not results(bench_dir):
        print(f"heli: {bench_dir}: no bench results (*.json from heli bench --json)", file=sys.stderr)
        return Exit.USAGE
    changed = rewrite(page, bench_dir)
    print(f"heli: {page} {'rewritten' if changed else 'already up to date'} from {len(results(bench_dir))} results "
          f"in {bench_dir}")
    return Exit.OK
