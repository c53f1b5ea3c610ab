"""``heli report``: the metrics table and figures of recorded runs, from the bags alone."""

from __future__ import annotations

import sys
from pathlib import Path

from heli_nodekit.exit_codes import Exit

from ..api import add_report_options, open_bag

NAME = "report"
HELP = "metrics table and figures of recorded runs, from the bags alone (several: overlaid, e.g. hardware against sim)"


def add_arguments(rp) -> None:
    rp.add_argument("bags", nargs="+", metavar="BAG")
    rp.add_argument("--out", help="output directory (default: the first BAG/report)")
    add_report_options(rp)
    rp.add_argument("--csv", action="store_true", help="also export each trajectory as CSV")
    rp.add_argument("--mat", action="store_true", help="also export each trajectory as a MATLAB .mat file")


def main(args) -> int:
    return report_bags(args.bags, args.out, allow_gaps=args.allow_gaps, windows=args.windows,
                   export=[k for k in ("csv", "mat") if getattr(args, k)])


def report_bags(bag_names, out, *, allow_gaps: bool, windows, export=()) -> int:
    """The metrics table and figures of the bags (``heli report``, and ``heli run --report`` after its run)."""
    from ...bag_tools import GapsError, report
    from ...tables import format_table
    from ...verdict import verdict_lines

    bags = [open_bag(b) for b in bag_names]
    first = bags[0]
    out = Path(out) if out else (first if first.is_dir() else first.parent) / "report"
    try:
        r = report(bags, out, allow_gaps=allow_gaps, windows=windows, export=list(export))
    except GapsError as e:
        print(f"heli: report refused: {e}", file=sys.stderr)
        return Exit.FAILED
    for bag, steps in zip(bags, r.steps):
        print(f"{steps} steps from {bag}")
        for line in r.non_defaults[str(bag)]:
            print(f"  recorded, not the default: {line}")
    for bag, gaps in r.gaps.items():
        print(f"heli: {bag} has gaps; the metrics are over the steps present (see the steps rows):", file=sys.stderr)
        for g in gaps:
            print(f"  {g}", file=sys.stderr)
    for bag, lines in r.incomplete.items():
        print(f"heli: {bag}: some steps were never complete in the run; the metrics are over the complete ones "
              f"(see the steps rows):")
        for line in lines:
            print(f"  {line}")
    print(format_table(r.metrics, r.labels))
    print("\n".join(verdict_lines(r.metrics, r.labels, r.case, r.notes)))
    print(f"wrote {out / 'metrics.json'} and " + ", ".join(p.name for p in r.figures + r.exports) + f" in {out}")
    return Exit.OK
