"""scripts/heli: the project's user commands (bootstrapped by scripts/heli).

    heli demo                      case 2 IRLC through the graph (lockstep), recorded; metrics and figures
    heli batch [options]           batch reproduction of Section IV (no ROS)
    heli run sim [options]         the simulated graph (--record DIR, --report)
    heli run hardware [options]    the Aero 2 graph (--emulated: on the emulated board)
    heli report | rerun | replay BAG, heli bag info | recover BAG
    heli bench [--quick] [--json FILE]   measurements against the performance targets
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict
from pathlib import Path

from heli_control.controllers import CONTROLLERS
from heli_control.experiment import METRIC_WINDOWS, Scenario, metrics, run

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))  # orchestrate.py, heli_bag.py

import heli_bag  # noqa: E402


def _voltage(text: str) -> float:
    v = float(text)
    if not v > 0.0:
        raise argparse.ArgumentTypeError(f"voltage limit must be > 0 (or inf), got {text}")
    return v


def _duration(text: str) -> float:
    v = float(text)
    if not (0.0 < v <= 3600.0):
        raise argparse.ArgumentTypeError(f"duration must be in (0, 3600] s, got {text}")
    return v


def _armed_duration(text: str) -> float:
    v = float(text)
    if not (0.0 <= v <= 1e6):
        raise argparse.ArgumentTypeError(f"duration must be in [0, 1e6] s (0: until stopped), got {text}")
    return v


def format_table(rows: list[dict]) -> str:
    """The metrics table printed by batch (one row per controller)."""
    cols = [("controller", "ctrl", "{}")]
    for a, b in METRIC_WINDOWS:
        tag = f"{a:g}_{b:g}"
        cols += [(f"rms_z1_pitch_{tag}", f"rms p [{a:g},{b:g}]", "{:.5f}"),
                 (f"rms_z1_yaw_{tag}", f"rms y [{a:g},{b:g}]", "{:.5f}"),
                 (f"max_z1_pitch_{tag}", f"max p [{a:g},{b:g}]", "{:.5f}"),
                 (f"max_z1_yaw_{tag}", f"max y [{a:g},{b:g}]", "{:.5f}")]
    cols += [("constraint_held", "|x1|<Kc", "{}"), ("min_margin_pitch", "margin p", "{:.4f}"),
             ("min_margin_yaw", "margin y", "{:.4f}"), ("max_abs_u", "max|u|", "{:.2f}"),
             ("max_abs_h", "max|H|", "{:.2f}"), ("quantizer_changes_per_s_pitch", "chg/s p", "{:.1f}"),
             ("quantizer_changes_per_s_yaw", "chg/s y", "{:.1f}"), ("saturated_fraction", "sat", "{:.3f}"),
             ("controller_us_median", "us/step", "{:.1f}")]
    def cell(v, fmt):
        return "n/a" if isinstance(v, float) and math.isnan(v) else fmt.format(v)

    cells = [[h for _, h, _ in cols]] + [[cell(r[k], fmt) for k, _, fmt in cols] for r in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(cols))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def cmd_batch(args) -> int:
    from heli_control.figures import write_figures

    names = list(CONTROLLERS) if args.controller == "all" else [args.controller]
    scenario = Scenario(case=args.case, preset=args.preset, duration=args.duration,
                        voltage_limit=args.voltage_limit)
    out = Path(args.out) if args.out else ROOT / "runs" / time.strftime(f"batch-case{args.case}-%Y%m%d-%H%M%S")
    out.mkdir(parents=True, exist_ok=True)
    runs, rows = [], []
    for name in names:
        t0 = time.perf_counter()
        tr = run(name, scenario)
        m = metrics(tr)
        m["wall_s"] = time.perf_counter() - t0
        runs.append(tr)
        rows.append(m)
    limit = "none" if math.isinf(args.voltage_limit) else f"{args.voltage_limit:g} V"
    print(f"case {args.case}, preset {args.preset}, {args.duration:g} s, voltage limit {limit}")
    print(format_table(rows))
    scen = asdict(scenario)
    ref = scenario.ref()
    scen["reference"] = {"amplitude": list(ref.amplitude), "frequency": ref.frequency, "ramp": ref.ramp}
    scen["disturbance_amplitude"] = scenario.plant().disturbance.amplitude
    clean = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()} for r in rows]
    (out / "metrics.json").write_text(json.dumps({"scenario": scen, "runs": clean}, indent=2, default=str) + "\n")
    paths = write_figures(runs, out, title=f"(case {args.case}, {args.preset}, limit {limit})")
    print(f"wrote {out / 'metrics.json'} and " + ", ".join(p.name for p in paths) + f" in {out}")
    ok = all(r["finite"] for r in rows)
    return 0 if ok else 1


def _run_dir() -> Path:
    return ROOT / "runs" / time.strftime("%Y%m%d-%H%M%S")


def cmd_run(args) -> int:
    from orchestrate import RunOptions, run_graph

    record = args.record
    if args.report and not record:
        record = str(_run_dir())
    hardware = args.target == "hardware"
    opt = RunOptions(case=args.case, controller=args.controller, duration=args.duration,
                     lockstep=not hardware and args.lockstep, composed=not hardware and args.composed,
                     params=args.params, sets=args.sets, record=record, hardware=hardware,
                     emulated=hardware and args.emulated, arm=hardware and (args.arm or args.emulated))
    mode = "lockstep" if opt.lockstep else "real time"
    what = (f"hardware graph ({'emulated Aero 2' if opt.emulated else 'Quanser Aero 2'}"
            f"{', armed once the graph is up' if opt.arm else ', disarmed: arm with the ~/arm service'})" if hardware
            else "sim graph")
    print(f"heli: {what}, case {opt.case}, {opt.controller}, {opt.duration:g} s, {mode}"
          f"{', composed' if opt.composed else ''}" + (f", recording to {record}" if record else ""), flush=True)
    try:
        code = run_graph(opt)
    except ValueError as e:
        print(f"heli: {e}", file=sys.stderr)
        return 2
    if record:
        print(f"heli: bag in {record} (scripts/heli bag info {record})")
    if code != 0 or not args.report:
        return code
    from heli_bag import cmd_report

    return cmd_report(argparse.Namespace(bag=record, out=args.out))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="heli", description="IRLC control of the Quanser Aero 2 (ROS 2 graph).")
    sub = ap.add_subparsers(dest="cmd", required=True)

    b = sub.add_parser("batch", help="batch reproduction of the paper's Section IV (no ROS)")
    b.add_argument("--case", type=int, choices=(1, 2), default=2)
    b.add_argument("--controller", choices=(*CONTROLLERS, "all"), default="all")
    b.add_argument("--duration", type=_duration, default=30.0, help="simulated seconds (default 30)")
    b.add_argument("--voltage-limit", type=_voltage, default=24.0, help="V before the quantizer; inf for none")
    b.add_argument("--preset", choices=("paper", "aero2"), default="paper")
    b.add_argument("--out", help="output directory (default runs/batch-case<N>-<time>)")
    b.set_defaults(func=cmd_batch)

    r = sub.add_parser("run", help="run the ROS 2 graph")
    rs = r.add_subparsers(dest="target", required=True)
    sim = rs.add_parser("sim", help="the simulated graph: heli_sim, heli_controller, heli_quantizer")
    hw = rs.add_parser("hardware", help="the hardware graph: heli_driver (Aero 2), heli_controller, heli_quantizer")
    for p in (sim, hw):
        p.add_argument("--case", type=int, choices=(1, 2), default=2,
                       help="uncertainty case of the plant (hardware: of the emulated board)")
        p.add_argument("--controller", choices=CONTROLLERS, default="irlc")
        p.add_argument("--params", nargs="+", default=[], metavar="FILE", help="extra ROS params files")
        p.add_argument("--set", nargs="+", default=[], metavar="NODE.PARAM=VALUE", dest="sets",
                       help="parameter overrides, e.g. heli_controller.k1=[12.0,12.0]")
        p.add_argument("--record", metavar="DIR", help="record every topic to a rosbag2 MCAP bag in DIR (new)")
        p.add_argument("--report", action="store_true",
                       help="metrics and figures from the bag (records to runs/<time>/ unless --record)")
        p.add_argument("--out", help="with --report: directory for metrics and figures (default BAG/report)")
        p.set_defaults(func=cmd_run, lockstep=False, composed=False, emulated=False, arm=False)
    sim.add_argument("--duration", type=_duration, default=30.0, help="seconds of plant time (default 30)")
    mode = sim.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", help="the plant waits for each command (deterministic)")
    mode.add_argument("--realtime", action="store_true", help="the plant's timer paces the graph (default)")
    sim.add_argument("--composed", action="store_true", help="all nodes in one process")
    hw.add_argument("--duration", type=_armed_duration, default=0.0,
                    help="seconds of armed time, then stop (default 0: until Ctrl-C)")
    hw.add_argument("--emulated", action="store_true",
                    help="the emulated Aero 2 board (heli_sim's model; runs anywhere; armed once the graph is up)")
    hw.add_argument("--arm", action="store_true",
                    help="arm the driver once the graph is up (otherwise: the ~/arm service)")

    d = sub.add_parser("demo", help="the main job: case 2 IRLC through the graph in lockstep, recorded to "
                                    "runs/<time>/, metrics and figures from the bag")
    d.set_defaults(func=lambda a: cmd_run(argparse.Namespace(
        target="sim", case=2, controller="irlc", duration=30.0, lockstep=True, realtime=False, composed=False,
        params=[], sets=[], out=None, report=True, record=None)))

    heli_bag.add_parsers(sub)

    bn = sub.add_parser("bench", help="measure the graph, the controllers and the recorder on this machine")
    bn.add_argument("--quick", action="store_true", help="4 s per graph run instead of 20 s")
    bn.add_argument("--json", metavar="FILE", help="also write every figure to FILE")
    bn.set_defaults(func=lambda a: __import__("bench").cmd_bench(a))

    args = ap.parse_args(argv)
    return heli_bag.run(args.func, args)


if __name__ == "__main__":
    sys.exit(main())
