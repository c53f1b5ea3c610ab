"""``heli sweep``: controllers x scenarios through the batch loop, in parallel, resumable (no ROS)."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from heli_control import CONTROLLERS
from heli_nodekit.exit_codes import Exit

from ..api import workers

NAME = "sweep"
HELP = "controllers x scenarios through the batch loop, in parallel, resumable (no ROS)"


def add_arguments(sw) -> None:
    src = sw.add_mutually_exclusive_group(required=True)
    src.add_argument("--grid", nargs="+", metavar="NAME=VALUES",
                     help="axes: NAME=a:b:n (n points), NAME=a:b (a range, with --samples), NAME=v1,v2,... or "
                          "NAME=[...] (e.g. x0=[[0,0],[0.25,-0.2]]); a scenario value or an IRLC parameter")
    src.add_argument("--file", help="a YAML sweep file: axes: {NAME: VALUES, ...}, controllers, samples, seed, fixed")
    src.add_argument("--study", choices=("robustness",), help="a named study (docs/batch-and-sweeps.md 'Sweeps')")
    sw.add_argument("--controllers", default=",".join(CONTROLLERS), help="comma-separated controllers")
    sw.add_argument("--samples", type=int, default=0, help="random draws of the range axes (a:b)")
    sw.add_argument("--seed", type=int, default=0, help="the draws' seed")
    sw.add_argument("--axes", nargs=2, metavar=("X", "Y"), help="the heat maps' axes (default: the first two)")
    sw.add_argument("--workers", type=workers, help="local processes (default: every core)")
    sw.add_argument("--scheduler", metavar="tcp://HOST:8786", help="run on this Dask distributed cluster instead")
    sw.add_argument("--out", help="output directory (default: runs/sweep-<study or the sweep's key>: the same "
                                  "command resumes there)")


def main(args) -> int:
    from ... import sweep as sw
    from ...paths import runs_dir

    try:
        if args.study:
            spec = sw.STUDIES[args.study]
        else:
            spec = sw.sweep_from(args.grid, args.file, args.controllers, args.samples, args.seed)
        jobs = sw.jobs_of(spec)
    except (ValueError, OSError) as e:
        print(f"heli: {e}", file=sys.stderr)
        return Exit.USAGE
    out = Path(args.out) if args.out else runs_dir() / f"sweep-{args.study or sw.sweep_key(jobs, spec)}"
    done = len(sw.read_journal(out / sw.JOURNAL))
    print(f"heli: sweep of {len(jobs)} jobs ({', '.join(spec.controllers)}) into {out}"
          + (f"; {done} done before: resuming" if done else "")
          + (f"; on {args.scheduler}" if args.scheduler else f"; {_processes(args.workers or os.cpu_count())}"),
          flush=True)
    t0 = time.monotonic()
    try:
        rows = sw.run_sweep(spec, out, workers=args.workers, scheduler=args.scheduler)
    except KeyboardInterrupt:
        left = len(jobs) - len(sw.read_journal(out / sw.JOURNAL))
        print(f"heli: sweep interrupted, {left} jobs left: the same command resumes it", file=sys.stderr)
        return Exit.INTERRUPTED
    except (RuntimeError, OSError) as e:  # no Dask, a scheduler that cannot be reached, a full disk
        print(f"heli: sweep stopped: {e}; the finished jobs are in {out / sw.JOURNAL}", file=sys.stderr)
        return Exit.FAILED
    wall = time.monotonic() - t0
    paths = sw.write_outputs(rows, spec, out, args.axes, title=args.study or "")
    print(sw.format_summary(rows))
    if args.study == "robustness":
        print(sw.bound_text(spec))
    failed = sum("error" in r for r in rows)
    print(f"heli: {len(rows)} jobs ({failed} failed) in {wall:.1f} s this time; wrote "
          + ", ".join(p.name for p in paths) + f" in {out}")
    return Exit.OK if failed == 0 else Exit.FAILED


def _processes(n: int) -> str:
    return f"{n} process" if n == 1 else f"{n} processes"
