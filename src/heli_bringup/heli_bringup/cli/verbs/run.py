"""``heli run sim|hardware``: the ROS 2 graph, started, watched and stopped by the orchestrator."""

from __future__ import annotations

import sys
from pathlib import Path

from heli_control import CONTROLLERS
from heli_nodekit.exit_codes import Exit

from ...graphs import GRAPHS, HOLD_SETS, RECORDER
from ..api import (add_domain, add_live, add_network, add_report_options, armed_duration, duration, live_line,
                   excitation, node_list, preset, seconds, sub_parser)
from .report import report_bags

NAME = "run"
HELP = "run the ROS 2 graph"


def add_arguments(r) -> None:
    rs = r.add_subparsers(dest="target", required=True, metavar="GRAPH")
    sim = sub_parser(rs, "sim", help="the simulated graph: heli_sim, heli_controller, heli_quantizer")
    hw = sub_parser(rs, "hardware", help="the hardware graph: heli_driver (Aero 2), heli_controller, heli_quantizer")
    for target, p in (("sim", sim), ("hardware", hw)):
        _common(p, ", ".join([n.name for n in GRAPHS[target]] + [RECORDER.name]))
    sim.add_argument("--duration", type=duration, default=30.0, help="seconds of plant time")
    mode = sim.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", help="the plant waits for each command (deterministic)")
    mode.add_argument("--realtime", action="store_true", help="the plant's timer paces the graph (the default mode)")
    sim.add_argument("--composed", action="store_true", help="all nodes in one process")
    _hardware(hw)


def _common(p, nodes: str) -> None:
    """The options both graphs take."""
    p.add_argument("--case", type=int, choices=(1, 2), default=2,
                   help="uncertainty case of the plant (hardware: of the emulated board)")
    p.add_argument("--controller", choices=CONTROLLERS, default="irlc", help="controller")
    p.add_argument("--preset", type=preset, metavar="NAME|FILE",
                   help="the machine: paper, aero2 or a preset file -- the plant's (sim; hardware: the emulated "
                        "board's), the controller's nominal model and the reference's ramp-in, as batch --preset "
                        "(default: the config files')")
    p.add_argument("--excite", type=excitation, metavar="V",
                   help="an identification run (for heli identify): the PD loop with a multisine of V volts added to "
                        "each rotor (heli_control.loop_kernel.multisine; 0.05-2 Hz; docs/algorithm.md "
                        "'Identification'); record it, e.g. --duration 60 --record DIR")
    p.add_argument("--warm-start", metavar="BAG|FILE", dest="warm_start",
                   help="the controller starts from the learned state of a bag (its last /heli/controller/learned) or "
                        "a heli-learned/1 file (a bag's is written to runs/warm-start-<time>.json, which the run's "
                        "parameters name), its networks' shape checked")
    p.add_argument("--params", nargs="+", default=[], metavar="FILE", help="extra ROS params files")
    p.add_argument("--set", nargs="+", default=[], metavar="NODE.PARAM=VALUE", dest="sets",
                   help=f"parameter overrides, e.g. heli_controller.k1=[12.0,12.0] (nodes: {nodes})")
    p.add_argument("--record", metavar="DIR", help="record every topic to a rosbag2 MCAP bag in DIR (new)")
    p.add_argument("--report", action="store_true",
                   help="metrics and figures from the bag (records to runs/<time>/ unless --record)")
    p.add_argument("--out", help="with --report: directory for metrics and figures (default: BAG/report)")
    add_report_options(p)
    add_domain(p, "of every process")
    add_network(p, "the environment's; a whole sim graph: localhost")
    p.add_argument("--only", type=node_list, default=(), metavar="NODE[,NODE]",
                   help=f"start only these nodes (of {nodes}, heli_foxglove); the others run on another host "
                        f"(docs/networking.md 'Two PCs')")
    add_live(p)
    p.add_argument("--preflight", type=seconds, default=2.0, metavar="S",
                   help="look this long for another graph in the domain before starting; refuse if one is "
                        "there (0: do not look)")
    p.set_defaults(lockstep=False, composed=False, separate=False, emulated=False, arm=False,
                   no_arm=False, hold=False, wait_for_reset=False, rt=False)


def _hardware(hw) -> None:
    shape = hw.add_mutually_exclusive_group()
    shape.add_argument("--composed", action="store_true",
                       help="(the default) driver, controller and quantizer in one process: each step read, "
                            "controlled, quantized and written on the board loop's thread (the recorder stays a "
                            "process of its own)")
    shape.add_argument("--separate", action="store_true",
                       help="driver, controller and quantizer each in its own process (misses more deadlines: "
                            "docs/performance.md 'Performance')")
    hw.add_argument("--duration", type=armed_duration, default=0.0,
                    help="seconds of armed time, then stop (0: until Ctrl-C)")
    hw.add_argument("--emulated", action="store_true",
                    help="the emulated Aero 2 board (heli_sim's model; runs anywhere; armed once the graph is up)")
    arming = hw.add_mutually_exclusive_group()
    arming.add_argument("--arm", action="store_true", help="arm the driver once the graph is up (otherwise: heli arm)")
    arming.add_argument("--no-arm", action="store_true",
                        help="never arm on its own, --emulated too (the first-run checklist: check the encoders by "
                             "hand while disarmed, then heli arm)")
    hw.add_argument("--hold", action="store_true",
                    help="the first arming on a new rig: hold pitch = yaw = 0 (reference amplitude 0) instead of "
                         "following the reference; docs/aero2.md 'First-run checklist'")
    hw.add_argument("--rt", action="store_true",
                    help="real-time settings for the board loop: SCHED_FIFO priority 50, memory locked (a refused "
                         "setting: one line saying which limit to raise, and the run goes on)")
    hw.add_argument("--wait-for-reset", action="store_true",
                    help="with --duration: a trip does not end the run (heli reset, heli arm go on); default: a trip "
                         f"ends it, exit code {Exit.TRIPPED_RUN.value}")


def options(args, record: str | None):
    """The run's options from the command line."""
    from ...orchestrate import RunOptions

    hardware = args.target == "hardware"
    sets = list(args.sets)
    if args.preset:  # before the user's own --set, which may override it
        from heli_sim.presets import load

        plant = ("heli_driver.emulated_preset" if args.emulated else None) if hardware else "heli_sim.preset"
        sets = [*(f"{node}={args.preset}" for node in (plant, "heli_controller.preset") if node),
                f"heli_controller.reference_ramp={load(args.preset).reference_ramp!r}", *sets]  # as batch --preset
    if args.excite:
        sets = [f"heli_controller.excitation_amplitude={args.excite!r}", *sets]
    if args.warm_start:
        from ...warm import warm_start_file

        sets = [f"heli_controller.warm_start={warm_start_file(args.warm_start)}", *sets]
    if hardware and args.hold:  # the first arming on a new rig: before the user's own --set, which may override it
        sets = [*HOLD_SETS, *sets]
    return RunOptions(case=args.case, controller="pd" if args.excite else args.controller, duration=args.duration,
                      lockstep=not hardware and args.lockstep,
                      # hardware: composed by default, but a split graph (--only) runs each node in its own process
                      composed=args.composed or (hardware and not args.separate and not args.only),
                      params=args.params, sets=sets, record=record, hardware=hardware,
                      emulated=hardware and args.emulated,
                      arm=hardware and not args.no_arm and (args.arm or args.emulated),
                      wait_for_reset=hardware and args.wait_for_reset, rt=hardware and args.rt,
                      domain=args.domain, preflight=args.preflight, live=args.live, live_host=args.live_host,
                      only=args.only, discovery=args.discovery, peers=args.peers)


def main(args) -> int:
    # SIGINT and SIGTERM recorded from the verb's first instruction (the run sees them when it starts and stops
    # at once): raised as KeyboardInterrupt while the run still plans, a signal could land in a C callback of the
    # compiled step's loader (llvmlite's object cache), which swallows it, and the run went on its whole duration
    from ...procs import stops_recorded

    with stops_recorded([]) as stops:
        return _main(args, stops)


def _main(args, stops: list[int]) -> int:
    from ...orchestrate import Refused, plan, run_graph, split

    record = args.record
    if args.report and not record:
        from ...paths import new_run_dir

        record = str(new_run_dir())
    try:
        opt = options(args, record)  # a warm start's bag or file is read (and checked) here
        here, elsewhere = split(opt)
        plan(opt)  # a refused --set, --params or --record before the start-up lines say what would run
    except ValueError as e:
        print(f"heli: {e}", file=sys.stderr)
        return Exit.USAGE
    _say_what(opt, args.hold, here, elsewhere)
    try:
        code = run_graph(opt, stops=stops)
    except Refused as e:
        print(f"heli: refused: {e}", file=sys.stderr)
        return Exit.DOMAIN_TAKEN
    except ValueError as e:
        print(f"heli: {e}", file=sys.stderr)
        return Exit.USAGE
    if record and (Path(record) / "metadata.yaml").is_file():
        print(f"heli: bag in {record} (heli bag info {record})")
    elif record:
        print(f"heli: no complete bag in {record}" + (f": `heli bag recover {record}` rebuilds what was flushed"
                                                      if any(Path(record).glob("*.mcap")) else ""), file=sys.stderr)
    if code != Exit.OK or not args.report:
        return code
    return report_bags([record], args.out, allow_gaps=args.allow_gaps, windows=args.windows)


def _say_what(opt, hold: bool, here, elsewhere) -> None:
    """The start-up lines: which graph, how, where it records, the network, the config."""
    from ...orchestrate import network_line, ros_environment
    from ...paths import config_dir

    mode = "lockstep" if opt.lockstep else "real time"
    what = (f"hardware graph ({'emulated Aero 2' if opt.emulated else 'Quanser Aero 2'}"
            f"{', armed once the graph is up' if opt.arm else ', disarmed: arm with heli arm'}"
            f"{', holding at 0 (--hold)' if hold else ''})" if opt.hardware else "sim graph")
    case = f", case {opt.case}" if not opt.hardware or opt.emulated else ""  # a case is the model's, not a rig's
    length = f"{opt.duration:g} s" if opt.duration > 0 else "until stopped"
    print(f"heli: {what}{case}, {opt.controller}, {length}, {mode}"
          f"{', composed' if opt.composed else ''}" + (f", recording to {opt.record}" if opt.record else ""),
          flush=True)
    if elsewhere:
        print(f"heli: this side runs {', '.join(here) or 'no loop node'}; the other side (another host, or another "
              f"heli run) runs {', '.join(elsewhere)}", flush=True)
    print(f"heli: {network_line(ros_environment(opt))}; config from {config_dir()}", flush=True)
    if opt.live is not None:
        print(live_line(opt.live_host, opt.live), flush=True)
