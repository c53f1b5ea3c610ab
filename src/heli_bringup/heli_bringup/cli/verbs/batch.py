"""``heli batch``: the paper's Section IV reproduced by the batch loop (no ROS)."""

from __future__ import annotations

import sys
from pathlib import Path

from heli_control import CONTROLLERS
from heli_control.experiment import LOOPS
from heli_nodekit.exit_codes import Exit
from heli_sim.model import VOLTAGE_LIMIT
from heli_sim.sensor import SENSORS

from ..api import add_report_options, duration, preset, voltage

NAME = "batch"
HELP = "batch reproduction of the paper's Section IV (no ROS)"


def add_arguments(b) -> None:
    b.add_argument("--case", type=int, choices=(1, 2), default=2, help="uncertainty case")
    b.add_argument("--controller", choices=(*CONTROLLERS, "all"), default="all", help="controller(s) to run")
    b.add_argument("--duration", type=duration, default=30.0, help="simulated seconds")
    b.add_argument("--voltage-limit", type=voltage, default=VOLTAGE_LIMIT, help="V before the quantizer; inf for none")
    b.add_argument("--preset", type=preset, default="paper", metavar="NAME|FILE",
                   help="plant parameters: paper, aero2 or a preset file (config/presets/*.yaml shows the form)")
    b.add_argument("--sensor", choices=tuple(SENSORS), default=None,
                   help="what the controller measures: ideal (the exact state) or aero2 (the rig's encoders and "
                        "software tachometer); default: the preset's (paper: ideal, aero2: aero2)")
    b.add_argument("--set", nargs="+", default=[], metavar="heli_controller.PARAM=VALUE", dest="sets",
                   help="IRLC/ANNC/RLC parameters, as for run --set, e.g. heli_controller.angle_filter_bandwidth=5.0")
    b.add_argument("--warm-start", metavar="BAG|FILE", dest="warm_start",
                   help="the IRLC family starts from the learned state of a bag (its last /heli/controller/learned) or "
                        "a heli-learned/1 file, its networks' shape checked (PD runs as always)")
    b.add_argument("--loop", choices=LOOPS, default="auto",
                   help="the batch loop: compiled (heli_control.batch_kernel), python (the reference it is checked "
                        "against), auto: compiled unless the scenario needs Python (said in the output)")
    b.add_argument("--out", help="output directory (default: runs/batch-case<N>-<time>/ in the current directory)")
    add_report_options(b, batch=True)


def main(args) -> int:
    from heli_control.experiment import Scenario

    from ...batch import controller_overrides, run_batch
    from ...paths import new_run_dir
    from ...results import limit_text
    from ...tables import format_table
    from ...verdict import verdict_lines

    names = list(CONTROLLERS) if args.controller == "all" else [args.controller]
    scenario = Scenario(case=args.case, preset=args.preset, duration=args.duration, voltage_limit=args.voltage_limit,
                        sensor=args.sensor)
    out = Path(args.out) if args.out else new_run_dir(f"batch-case{args.case}-")
    try:
        overrides = controller_overrides(args.sets)
        learned = None
        if args.warm_start:
            from ...warm import warm_start

            learned = warm_start(args.warm_start)
    except ValueError as e:
        print(f"heli batch: {e}", file=sys.stderr)
        return Exit.USAGE
    try:
        rows, paths = run_batch(names, scenario, out, windows=args.windows, overrides=overrides, loop=args.loop,
                                warm_start=learned)
    except ValueError as e:  # --loop compiled where the scenario needs Python
        print(f"heli batch: {e}", file=sys.stderr)
        return Exit.USAGE
    loops = sorted({r["loop"] for r in rows})
    print(f"case {args.case}, preset {args.preset}, sensor {scenario.sensor_model().name}, {args.duration:g} s, "
          f"voltage limit {limit_text(args.voltage_limit)}; loop {', '.join(loops)}, "
          f"{sum(r['wall_s'] for r in rows):.2f} s for {len(rows)} run{'s' * (len(rows) != 1)}"
          + (f"; warm start from {learned.source}" if learned is not None else ""))
    print(format_table(rows))
    case = args.case if args.preset == "paper" else None
    print("\n".join(verdict_lines(rows, [r["controller"].upper() for r in rows], case, period=scenario.period)))
    print(f"wrote {out / 'metrics.json'} and " + ", ".join(p.name for p in paths) + f" in {out}")
    return Exit.OK if all(r["finite"] for r in rows) else Exit.FAILED
