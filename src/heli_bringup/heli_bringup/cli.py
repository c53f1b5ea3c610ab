"""``heli``: the project's command (a console entry point; ``scripts/heli`` bootstraps the venv and runs it).

    heli demo                      case 2 IRLC through the graph (lockstep), recorded; metrics and figures
    heli batch [options]           batch reproduction of Section IV (no ROS)
    heli run sim|hardware ...      the simulated graph, or the Aero 2 graph (--emulated: the emulated board)
    heli report | rerun | replay BAG, heli bag info | recover BAG
    heli bench [--quick] [--json FILE]   the performance targets (instead: --soak MINUTES, or --faults: stalls)
    heli param list|get|set|dump NODE ...; heli arm | disarm | reset | zero-encoders

Thin verbs: each parses its arguments, calls the library (orchestrate, batch, bag_tools, bench,
services) and prints.  Nothing imports this module.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from heli_control.controllers import CONTROLLERS
from heli_nodekit import dds
from heli_sim.model import PRESETS, VOLTAGE_LIMIT
from heli_sim.sensor import SENSORS

from .graphs import GRAPHS, HOLD_SETS, LIVE, RECORDER

#: Exit code of a refused command line, a bad file or a missing service.
EXIT_USAGE = 2
#: Exit code of a report refused because the recording has gaps (heli report --allow-gaps).
EXIT_GAPS = 1


# -- argument types --------------------------------------------------------------------------
def _number(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be a number, got {text!r}") from None


def _checked(text: str, what: str, ok, allowed: str) -> float:
    """``text`` as a number for which ``ok(value)`` holds, or an error naming ``what`` and ``allowed``."""
    v = _number(text, what)
    if not ok(v):
        raise argparse.ArgumentTypeError(f"{what} must be {allowed}, got {text}")
    return v


def voltage(text: str) -> float:
    return _checked(text, "voltage limit", lambda v: v > 0.0, "> 0 (or inf)")


def duration(text: str) -> float:
    return _checked(text, "duration", lambda v: 0.0 < v <= 3600.0, "in (0, 3600] s")


def armed_duration(text: str) -> float:
    return _checked(text, "duration", lambda v: 0.0 <= v <= 1e6, "in [0, 1e6] s (0: until stopped)")


def minutes(text: str) -> float:
    return _checked(text, "soak length", lambda v: 0.0 < v <= 600.0, "in (0, 600] minutes")


def rate(text: str) -> float:
    return _checked(text, "rate", lambda v: 0.0 < v <= 1000.0, "in (0, 1000]")


def _integer(text: str, what: str, ok, allowed: str) -> int:
    """An integer argument, or argparse's error naming ``what`` and the ``allowed`` values."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be an integer, got {text!r}") from None
    if not ok(v):
        raise argparse.ArgumentTypeError(f"{what} must be {allowed}, got {v}")
    return v


def domain(text: str) -> int:
    return _integer(text, "domain", lambda v: 0 <= v <= 232, "in [0, 232] (Fast DDS's range)")


def workers(text: str) -> int:
    return _integer(text, "workers", lambda v: v >= 1, "at least 1")


def port(text: str) -> int:
    return _integer(text, "port", lambda v: 0 <= v <= 65535, "in [0, 65535]")


#: The live view's default port (Foxglove's).
LIVE_PORT = 8765


def node_list(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError(f"want NODE[,NODE...], got {text!r}")
    return names


def hosts(text: str) -> tuple[str, ...]:
    names = tuple(h.strip() for h in text.replace(";", ",").split(",") if h.strip())
    if not names or any(" " in h for h in names):
        raise argparse.ArgumentTypeError(f"want HOST[,HOST...], got {text!r}")
    return names


def _live_options(p) -> None:
    p.add_argument("--live", nargs="?", type=port, const=LIVE_PORT, metavar="PORT",
                   help=f"serve the graph to Foxglove (heli_foxglove) on PORT (default {LIVE_PORT}); README 'Live view'")
    p.add_argument("--live-host", default="127.0.0.1", metavar="ADDR",
                   help="the live view's bind address (default 127.0.0.1: this machine only; 0.0.0.0: the lab network)")


def _live_line(host: str, live_port: int) -> str:
    reach = "this machine only" if host in ("127.0.0.1", "localhost", "::1") else f"the network ({host})"
    where = live_port if live_port else "<any free port: heli_foxglove's log line names it>"
    return (f"heli: live view on ws://{'127.0.0.1' if host in ('0.0.0.0', '::') else host}:{where} ({reach}): "
            f"in Foxglove, Open connection -> Foxglove WebSocket; layout config/foxglove_layout.json")


def seconds(text: str) -> float:
    return _checked(text, "time", lambda v: 0.0 <= v <= 3600.0, "in [0, 3600] s")


def window(text: str) -> tuple[float, float | None]:
    """``A:B`` (s) or ``A:`` (to the run's end)."""
    a, sep, b = text.partition(":")
    start = _checked(a, "window start", lambda v: v >= 0.0, ">= 0")
    if not sep:
        raise argparse.ArgumentTypeError(f"a window is START:END or START: (to the end), got {text!r}")
    if not b:
        return start, None
    end = _checked(b, "window end", lambda v: v > start, f"> the start ({start:g})")
    return start, end


# -- verbs -----------------------------------------------------------------------------------
def _bag(path: str) -> Path:
    """A bag named on the command line, its metadata.yaml rebuilt first if that is all that is wrong."""
    from heli_bag.storage import check_metadata

    note = check_metadata(Path(path))
    if note:
        print(f"heli: {path}: {note}", file=sys.stderr)
    return Path(path)


def cmd_batch(args) -> int:
    from heli_control.experiment import Scenario

    from .batch import controller_overrides, run_batch
    from .paths import new_run_dir
    from .results import limit_text
    from .tables import format_table

    names = list(CONTROLLERS) if args.controller == "all" else [args.controller]
    scenario = Scenario(case=args.case, preset=args.preset, duration=args.duration, voltage_limit=args.voltage_limit,
                        sensor=args.sensor)
    out = Path(args.out) if args.out else new_run_dir(f"batch-case{args.case}-")
    try:
        overrides = controller_overrides(args.sets)
    except ValueError as e:
        print(f"heli batch: {e}", file=sys.stderr)
        return 2
    rows, paths = run_batch(names, scenario, out, windows=args.windows, overrides=overrides)
    print(f"case {args.case}, preset {args.preset}, sensor {scenario.sensor_model().name}, {args.duration:g} s, "
          f"voltage limit {limit_text(args.voltage_limit)}")
    print(format_table(rows))
    print(f"wrote {out / 'metrics.json'} and " + ", ".join(p.name for p in paths) + f" in {out}")
    return 0 if all(r["finite"] for r in rows) else 1


def cmd_run(args) -> int:
    from .orchestrate import EXIT_REFUSED, Refused, RunOptions, network_line, ros_environment, run_graph, split
    from .paths import config_dir, new_run_dir

    record = args.record
    if args.report and not record:
        record = str(new_run_dir())
    hardware = args.target == "hardware"
    sets = list(args.sets)
    if hardware and args.hold:  # the first arming on a new rig: before the user's own --set, which may override it
        sets = [*HOLD_SETS, *sets]
    opt = RunOptions(case=args.case, controller=args.controller, duration=args.duration,
                     lockstep=not hardware and args.lockstep,
                     # hardware: composed by default, but a split graph (--only) runs each node in its own process
                     composed=args.composed or (hardware and not args.separate and not args.only),
                     params=args.params, sets=sets, record=record, hardware=hardware,
                     emulated=hardware and args.emulated,
                     arm=hardware and not args.no_arm and (args.arm or args.emulated),
                     wait_for_reset=hardware and args.wait_for_reset, rt=hardware and args.rt,
                     domain=args.domain, preflight=args.preflight, live=args.live, live_host=args.live_host,
                     only=args.only, discovery=args.discovery, peers=args.peers)
    try:
        here, elsewhere = split(opt)
    except ValueError as e:
        print(f"heli: {e}", file=sys.stderr)
        return EXIT_USAGE
    mode = "lockstep" if opt.lockstep else "real time"
    what = (f"hardware graph ({'emulated Aero 2' if opt.emulated else 'Quanser Aero 2'}"
            f"{', armed once the graph is up' if opt.arm else ', disarmed: arm with heli arm'}"
            f"{', holding at 0 (--hold)' if args.hold else ''})" if hardware else "sim graph")
    case = f", case {opt.case}" if not hardware or opt.emulated else ""  # a case is the model's, not a rig's
    length = f"{opt.duration:g} s" if opt.duration > 0 else "until stopped"
    print(f"heli: {what}{case}, {opt.controller}, {length}, {mode}"
          f"{', composed' if opt.composed else ''}" + (f", recording to {record}" if record else ""), flush=True)
    if elsewhere:
        print(f"heli: this side runs {', '.join(here) or 'no loop node'}; the other side (another host, or another "
              f"heli run) runs {', '.join(elsewhere)}", flush=True)
    print(f"heli: {network_line(ros_environment(opt))}; config from {config_dir()}", flush=True)
    if opt.live is not None:
        print(_live_line(opt.live_host, opt.live), flush=True)
    try:
        code = run_graph(opt)
    except Refused as e:
        print(f"heli: refused: {e}", file=sys.stderr)
        return EXIT_REFUSED
    except ValueError as e:
        print(f"heli: {e}", file=sys.stderr)
        return EXIT_USAGE
    if record and (Path(record) / "metadata.yaml").is_file():
        print(f"heli: bag in {record} (heli bag info {record})")
    elif record:
        print(f"heli: no complete bag in {record}" + (f": `heli bag recover {record}` rebuilds what was flushed"
                                                      if any(Path(record).glob("*.mcap")) else ""), file=sys.stderr)
    if code != 0 or not args.report:
        return code
    return _report([record], args.out, allow_gaps=args.allow_gaps, windows=args.windows)


def cmd_sweep(args) -> int:
    from . import sweep as sw
    from .paths import runs_dir

    try:
        if args.study:
            spec = sw.STUDIES[args.study]
        else:
            spec = sw.sweep_from(args.grid, args.file, args.controllers, args.samples, args.seed)
        jobs = sw.jobs_of(spec)
    except (ValueError, OSError) as e:
        print(f"heli: {e}", file=sys.stderr)
        return EXIT_USAGE
    out = Path(args.out) if args.out else runs_dir() / f"sweep-{args.study or sw.sweep_key(jobs)}"
    done = len(sw.read_journal(out / sw.JOURNAL))
    print(f"heli: sweep of {len(jobs)} jobs ({', '.join(spec.controllers)}) into {out}"
          + (f"; {done} done before: resuming" if done else "")
          + (f"; on {args.scheduler}" if args.scheduler else f"; {args.workers or os.cpu_count()} processes"),
          flush=True)
    t0 = time.monotonic()
    try:
        rows = sw.run_sweep(spec, out, workers=args.workers, scheduler=args.scheduler)
    except KeyboardInterrupt:
        left = len(jobs) - len(sw.read_journal(out / sw.JOURNAL))
        print(f"heli: sweep interrupted, {left} jobs left: the same command resumes it", file=sys.stderr)
        return 130
    except (RuntimeError, OSError) as e:  # no Dask, a scheduler that cannot be reached, a full disk
        print(f"heli: sweep stopped: {e}; the finished jobs are in {out / sw.JOURNAL}", file=sys.stderr)
        return 1
    wall = time.monotonic() - t0
    paths = sw.write_outputs(rows, spec, out, args.axes, title=args.study or "")
    print(sw.format_summary(rows))
    if args.study == "robustness":
        print(sw.bound_text(spec))
    failed = sum("error" in r for r in rows)
    print(f"heli: {len(rows)} jobs ({failed} failed) in {wall:.1f} s this time; wrote "
          + ", ".join(p.name for p in paths) + f" in {out}")
    return 0 if failed == 0 else 1


#: What ``heli demo`` runs: a ``heli run`` command line, parsed by the same parser as the user's own (so the
#: demo cannot drift from ``run``: README "Quick start").
DEMO_ARGV = ("run", "sim", "--case", "2", "--controller", "irlc", "--lockstep", "--duration", "30", "--report")


def cmd_demo(_args) -> int:
    print(f"heli: demo = heli {' '.join(DEMO_ARGV)}", flush=True)
    args = parser().parse_args(list(DEMO_ARGV))
    return args.func(args)


def cmd_report(args) -> int:
    return _report(args.bags, args.out, allow_gaps=args.allow_gaps, windows=args.windows,
                   export=[k for k in ("csv", "mat") if getattr(args, k)])


def _report(bag_names, out, *, allow_gaps: bool, windows, export=()) -> int:
    """The metrics table and figures of the bags (``heli report``, and ``heli run --report`` after its run)."""
    from .bag_tools import GapsError, report
    from .tables import format_table

    bags = [_bag(b) for b in bag_names]
    first = bags[0]
    out = Path(out) if out else (first if first.is_dir() else first.parent) / "report"
    try:
        r = report(bags, out, allow_gaps=allow_gaps, windows=windows, export=list(export))
    except GapsError as e:
        print(f"heli: report refused: {e}", file=sys.stderr)
        return EXIT_GAPS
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
    print(f"wrote {out / 'metrics.json'} and " + ", ".join(p.name for p in r.figures + r.exports) + f" in {out}")
    return 0


def cmd_rerun(args) -> int:
    from heli_control.figures import write_rerun_figure

    from .bag_tools import parse_controller_sets, rerun
    from .results import rerun_record, scenario_title, write_metrics

    parse_controller_sets(args.sets)  # the command line first
    r = rerun(_bag(args.bag), args.sets, args.controller)
    changes = ", ".join(f"{k}={v}" for k, v in r.changed.items())
    print(f"rerun of {r.bag}: {r.steps} recorded steps through {r.controller}"
          + (f"; overridden from t = 0: {changes}" if changes else " (recorded parameters)"))
    for t, change in r.timeline:
        print(f"  recorded live change applied at t = {t:.3f} s: " + ", ".join(f"{k}={v}" for k, v in change.items()))
    for t, name in r.overridden:
        print(f"  recorded live change of {name} at t = {t:.3f} s not applied: --set fixes it from t = 0")
    print("open loop: the recorded measurements are replayed; the plant does not react to the new commands")
    print(f"reference recomputed from the recorded parameters: max |x_d - recorded| = {r.reference_max_error:.2e} rad")
    print(f"{'axis':5s}  {'rms u rec':>10s}  {'rms u new':>10s}  {'rms diff':>10s}  {'max diff':>10s}  (V)")
    for row in r.rows:
        print(f"{row['axis']:5s}  {row['rms_recorded']:10.4f}  {row['rms_rerun']:10.4f}  {row['rms_diff']:10.4f}  "
              f"{row['max_abs_diff']:10.4f}")
    out = Path(args.out) if args.out else (r.bag if r.bag.is_dir() else r.bag.parent) / "rerun"
    path = write_metrics(out, "rerun", [rerun_record(r)])
    title = scenario_title(r.trajectory.scenario, r.controller)
    fig = write_rerun_figure(r.t, r.u_recorded, r.u_rerun, out / "rerun.png", title=title,
                             changes=f"changed from t = 0: {changes}" if changes else "recorded parameters"
                             + (f" and their {len(r.timeline)} live changes" if r.timeline else ""))
    print(f"wrote {path} and {fig.name} in {out}")
    return 0


def cmd_replay(args) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from heli_bag.storage import read_info
    from heli_bag.player import PlayOptions, play

    opt = PlayOptions(rate=args.rate, topics=args.topics, loop=args.loop, clock=args.clock,
                      wait_for_subscribers=args.wait_for_subscribers)
    if args.domain is not None:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain)  # this process is the player: read at rclpy.init
    bag = _bag(args.bag)
    read_info(bag)  # a bad bag is refused before anything is created
    live = None
    if args.live is not None:  # the live view beside the player: Foxglove shows the replayed topics
        print(_live_line(args.live_host, args.live), flush=True)
        from .procs import die_with_parent, stop_process

        live = subprocess.Popen([sys.executable, "-m", LIVE.module, "--ros-args", "-p",
                                 f"port:={args.live}", "-p", f"host:={args.live_host}"], preexec_fn=die_with_parent)
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    dds.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("heli_player")
    try:
        t0 = time.monotonic()
        done = play(node, bag, opt, stop)
        late = done.late.summary_ms("late", with_max=True)
        behind = (f"; sent after their time by p50 {late['late_ms_p50']:.2f}, p99 {late['late_ms_p99']:.2f}, "
                  f"max {late['late_ms_max']:.2f} ms" if late else "")
        print(f"heli: replayed {done.sent} messages in {time.monotonic() - t0:.2f} s"
              f"{' (stopped)' if stop.is_set() else ''}{behind}", flush=True)
        time.sleep(0.2)  # reliable delivery of the last messages
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        if live is not None:
            stop_process(live, grace=10.0)
        for s, h in old.items():
            signal.signal(s, h)
    return 0


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}"
        n /= 1024
    return ""


def _when(ns: int) -> str:
    """A log time as ``ros2 bag info`` shows it: the date (UTC) and the seconds."""
    stamp = datetime.datetime.fromtimestamp(ns * 1e-9, tz=datetime.timezone.utc)
    return f"{stamp:%b %d %Y %H:%M:%S}.{ns % 1_000_000_000:09d} UTC ({ns * 1e-9:.9f} s)"


def cmd_bag_info(args) -> int:
    from heli_bag.storage import read_counts, read_info, read_parameters
    from heli_bag.counts import counts_of_bag

    from .bag_tools import non_defaults

    bag = _bag(args.bag)
    info = read_info(bag)
    files = [info.path] if bag.is_file() else sorted(bag.glob("*.mcap"))
    print(f"Files:             {', '.join(f.name for f in files)}")
    print(f"Bag size:          {_size(sum(f.stat().st_size for f in files))}")
    print("Storage id:        mcap")
    print(f"Compression:       {info.compression} (per chunk)")
    print(f"Duration:          {(info.end_ns - info.start_ns) * 1e-9:.3f} s")
    print(f"Start:             {_when(info.start_ns)}")
    print(f"End:               {_when(info.end_ns)}")
    print(f"Messages:          {info.message_count}")
    w = max(len(t["name"]) for t in info.topics) if info.topics else 0
    tw = max(len(t["type"]) for t in info.topics) if info.topics else 0
    for i, t in enumerate(info.topics):
        head = "Topic information: " if i == 0 else " " * 19
        print(f"{head}Topic: {t['name']:{w}s} | Type: {t['type']:{tw}s} | Count: {t['count']} | "
              f"Serialization Format: cdr")
    params = read_parameters(bag)
    if params:
        print(f"Parameters of:     {', '.join(sorted(params))}")
        for line in non_defaults(params):
            print(f"  not the default: {line}")
    if args.published:
        rows = counts_of_bag(bag)
        lost = {t: p - r for t, (p, r) in rows.items() if p != r}
        whose = ("the recorder's count at the end" if read_counts(bag) is not None
                 else "the publishers' last /diagnostics in the bag")
        print(f"Published/recorded ({whose}):")
        for t, (p, r) in rows.items():
            print(f"  {t:{max(map(len, rows))}s}  {p:7d} / {r:7d}{'' if p == r else f'  ({p - r:+d})'}")
        print("  every published message recorded" if not lost else f"  missing: {lost}")
    return 0


def cmd_bag_recover(args) -> int:
    from heli_bag.storage import recover

    path, n = recover(Path(args.bag))
    print(f"heli: recovered {n} messages into {path} (original kept as {path.name}.orig); metadata.yaml rewritten")
    return 0


def cmd_bench(args) -> int:
    from .bench import run_bench, soak, soak_table, table, verdicts

    if args.soak is not None:
        res = soak(args.soak)
        print(soak_table(res))
    elif args.faults:
        from .stalls import fault_rows, fault_table

        res = fault_rows()
        print(fault_table(res))
    else:
        res = run_bench(quick=args.quick)
        res["targets"] = {k: {"value": v, "met": m} for k, (v, m) in verdicts(res).items()}
        print(table(res))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2, default=lambda v: None) + "\n")
        print(f"wrote {args.json}")
    return 0


def cmd_param(args) -> int:
    import yaml

    from .services import ServiceClient

    with ServiceClient(timeout=args.timeout, domain=args.domain) as c:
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
                return EXIT_USAGE
        elif args.param_cmd == "set":
            r = c.set_parameter(args.node, args.name, args.value)
            if not r.successful:
                print(f"heli: {args.node} refused {args.name}: {r.reason or 'no reason given'}", file=sys.stderr)
                return 1
            print(f"Set parameter {args.name} successful")
        else:  # dump
            print(yaml.safe_dump(c.dump(args.node), sort_keys=False), end="")
    return 0


def cmd_limit(args) -> int:
    from .services import ServiceClient

    with ServiceClient(timeout=args.timeout, domain=args.domain) as c:
        results = c.set_voltage_limit(args.volts)
    for r in results:
        print(f"heli: {r.name} = {args.volts:g} V" if r.successful else f"heli: {r.name} refused: {r.reason}",
              file=sys.stdout if r.successful else sys.stderr)
    return 0 if all(r.successful for r in results) else 1


def cmd_nodes(args) -> int:
    """Which nodes this host sees in the domain, and on which host each runs (README "Two PCs")."""
    from .graphs import GRAPHS
    from .orchestrate import RunOptions, network_line, ros_environment
    from .services import graph_nodes

    env = ros_environment(RunOptions(hardware=True, domain=args.domain, discovery=args.discovery, peers=args.peers))
    os.environ.update(env)  # read by rcl and Fast DDS when the node starts (this process only)
    print(f"heli: {network_line(env)}; looking for {args.timeout:g} s", flush=True)
    print(f"heli: Fast DDS uses {dds.udp_ports(int(env.get('ROS_DOMAIN_ID', '0')))} in this domain", flush=True)
    found = graph_nodes(args.timeout)
    for name, host in found:
        print(f"  {name:28s} {('on ' + host) if host else '(no /diagnostics: host unknown)'}")
    names = {n for n, _ in found}
    for graph, nodes in GRAPHS.items():
        have = [n.name for n in nodes if n.name in names]
        if have:
            missing = [n.name for n in nodes if n.name not in names]
            print(f"heli: the {graph} graph: " + (f"missing {', '.join(missing)}" if missing else "every node seen"))
    if not found:
        print("heli: no node seen (same ROS_DOMAIN_ID and discovery on both hosts? firewall: README 'Two PCs')",
              file=sys.stderr)
        return 1
    return 0


#: What ``heli status`` shows of each node without --all (the rest: --all).
STATUS_KEYS = {"heli_driver": ("board", "hil_watchdog", "armed", "trip", "pitch_rad", "yaw_rad", "voltage_limit_V",
                               "current_A_0", "current_A_1"),
               "heli_controller": ("controller", "voltage_limit", "steps", "rejected_total"),
               "heli_quantizer": ("limit", "rejected_total"), "heli_sim": ("sim_time", "steps"),
               "heli_recorder": ("recorded", "safe_until", "io_error")}
_LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


def _status_lines(statuses, every: bool) -> list[str]:
    lines = []
    for st in statuses:
        keys = st.values if every else [k for k in STATUS_KEYS.get(st.name, ()) if k in st.values]
        keys = [k for k in keys if k != "host"] + [k for k in st.values if k.startswith("note_") and k not in keys]
        lines.append(f"{st.name:16s} {_LEVELS.get(st.level, st.level):5s} {st.message}")
        lines += [f"    {k:22s} {_short(st.values[k])}" for k in keys]
    return lines


def _short(text: str) -> str:
    try:
        v = float(text)
    except ValueError:
        return text
    return text if v.is_integer() and "." not in text else f"{v:+.4f}"


def cmd_status(args) -> int:
    """Each node's latest /diagnostics, as ``ros2 topic echo /diagnostics`` would show it, without the CLI."""
    from .services import StatusWatcher

    with StatusWatcher(domain=args.domain) as w:
        try:
            while True:
                statuses = w.wait(args.timeout)
                if not statuses:
                    print("heli: no node reported on /diagnostics (is a graph running, in this ROS_DOMAIN_ID?)",
                          file=sys.stderr)
                    return 1
                print("\n".join(_status_lines(statuses, args.all)), flush=True)
                if not args.watch:
                    return 0
                time.sleep(args.watch)
                print(flush=True)
        except KeyboardInterrupt:  # --watch ends with Ctrl-C, quietly, wherever it was
            return 0


def cmd_rig_check(args) -> int:
    """The guided first contact with the rig (heli_driver.rig_check), its report in runs/rig-check-<time>/."""
    from heli_driver.board import BoardError, QuanserAero2Board
    from heli_driver.emulated_hil import EmulatedAero2Board
    from heli_driver.rig_check import ConsolePerson, RigCheck, ScriptedPerson, write_report

    from .paths import new_run_dir

    try:
        if args.emulated:  # a scripted person moves the emulated body; no disturbance: a person holds still
            board = EmulatedAero2Board(args.identifier, wiring=args.wiring, disturbance_amplitude=0.0)
            person = ScriptedPerson(board.card)
        else:
            board = QuanserAero2Board(args.identifier)
            person = ConsolePerson()
    except BoardError as e:
        print(f"heli: {e}", file=sys.stderr)
        return EXIT_USAGE
    print(f"heli: rig check of the {'emulated' if args.emulated else 'Quanser'} Aero 2 (board "
          f"{args.identifier!r}{', wiring ' + args.wiring if args.emulated else ''}); the graph must not be running",
          flush=True)
    if args.emulated:
        person.say = lambda text: print(text, flush=True)
    report = RigCheck(board, person, pulses=not args.no_pulses).run()
    out = Path(args.out) if args.out else new_run_dir("rig-check-")
    js, txt = write_report(report, out)
    print(f"heli: rig check {report['result'].upper()}; wrote {js} and {txt.name}", flush=True)
    return 0 if report["result"] == "pass" else 1


def cmd_driver(args) -> int:
    from .services import ServiceClient

    with ServiceClient(timeout=args.timeout, domain=args.domain) as c:
        ok, message = c.driver(args.verb, args.node)
    print(f"heli: {args.node}: {message}", file=sys.stdout if ok else sys.stderr)
    return 0 if ok else 1


# -- the parser ------------------------------------------------------------------------------
class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """--help shows every option's default (except where there is none)."""


def _sub(sub, name: str, **kw) -> argparse.ArgumentParser:
    return sub.add_parser(name, formatter_class=_Formatter, **kw)


def _report_options(p) -> None:
    p.add_argument("--allow-gaps", action="store_true",
                   help="compute the metrics of a recording with gaps over the steps present (default: refuse)")
    p.add_argument("--window", type=window, action="append", dest="windows", metavar="A:B",
                   help="a metric window, s (A: to the end; repeat for several; default: 5: and 10:, windows "
                        "under 1 s left out)")


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="heli", formatter_class=_Formatter,
                                 description="IRLC control of the Quanser Aero 2 (ROS 2 graph).")
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="VERB")

    d = _sub(sub, "demo", help="the main job: case 2 IRLC through the graph in lockstep, recorded to runs/<time>/, "
                                "metrics and figures from the bag")
    d.set_defaults(func=cmd_demo)

    b = _sub(sub, "batch", help="batch reproduction of the paper's Section IV (no ROS)")
    b.add_argument("--case", type=int, choices=(1, 2), default=2, help="uncertainty case")
    b.add_argument("--controller", choices=(*CONTROLLERS, "all"), default="all", help="controller(s) to run")
    b.add_argument("--duration", type=duration, default=30.0, help="simulated seconds")
    b.add_argument("--voltage-limit", type=voltage, default=VOLTAGE_LIMIT, help="V before the quantizer; inf for none")
    b.add_argument("--preset", choices=tuple(PRESETS), default="paper", help="plant parameters")
    b.add_argument("--sensor", choices=tuple(SENSORS), default=None,
                   help="what the controller measures: ideal (the exact state) or aero2 (the rig's encoders and "
                        "software tachometer); default: the preset's (paper: ideal, aero2: aero2)")
    b.add_argument("--set", nargs="+", default=[], metavar="heli_controller.PARAM=VALUE", dest="sets",
                   help="IRLC/ANNC/RLC parameters, as for run --set, e.g. heli_controller.angle_filter_bandwidth=5.0")
    b.add_argument("--out", help="output directory (default: runs/batch-case<N>-<time>/ in the current directory)")
    b.add_argument("--window", type=window, action="append", dest="windows", metavar="A:B",
                   help="a metric window, s (A: to the end; repeat for several; default: 5: and 10:)")
    b.set_defaults(func=cmd_batch)

    sw = _sub(sub, "sweep", help="controllers x scenarios through the batch loop, in parallel, resumable (no ROS)")
    src = sw.add_mutually_exclusive_group(required=True)
    src.add_argument("--grid", nargs="+", metavar="NAME=VALUES",
                     help="axes: NAME=a:b:n (n points), NAME=a:b (a range, with --samples), NAME=v1,v2,... or "
                          "NAME=[...] (e.g. x0=[[0,0],[0.25,-0.2]]); a scenario value or an IRLC parameter")
    src.add_argument("--file", help="a YAML sweep file: axes: {NAME: VALUES, ...}, controllers, samples, seed, fixed")
    src.add_argument("--study", choices=("robustness",), help="a named study (README 'Sweeps')")
    sw.add_argument("--controllers", default=",".join(CONTROLLERS), help="comma-separated controllers")
    sw.add_argument("--samples", type=int, default=0, help="random draws of the range axes (a:b)")
    sw.add_argument("--seed", type=int, default=0, help="the draws' seed")
    sw.add_argument("--axes", nargs=2, metavar=("X", "Y"), help="the heat maps' axes (default: the first two)")
    sw.add_argument("--workers", type=workers, help="local processes (default: every core)")
    sw.add_argument("--scheduler", metavar="tcp://HOST:8786", help="run on this Dask distributed cluster instead")
    sw.add_argument("--out", help="output directory (default: runs/sweep-<study or the sweep's key>: the same "
                                  "command resumes there)")
    sw.set_defaults(func=cmd_sweep)

    r = _sub(sub, "run", help="run the ROS 2 graph")
    rs = r.add_subparsers(dest="target", required=True, metavar="GRAPH")
    sim = _sub(rs, "sim", help="the simulated graph: heli_sim, heli_controller, heli_quantizer")
    hw = _sub(rs, "hardware", help="the hardware graph: heli_driver (Aero 2), heli_controller, heli_quantizer")
    for target, p in (("sim", sim), ("hardware", hw)):
        nodes = ", ".join([n.name for n in GRAPHS[target]] + [RECORDER.name])
        p.add_argument("--case", type=int, choices=(1, 2), default=2,
                       help="uncertainty case of the plant (hardware: of the emulated board)")
        p.add_argument("--controller", choices=CONTROLLERS, default="irlc", help="controller")
        p.add_argument("--params", nargs="+", default=[], metavar="FILE", help="extra ROS params files")
        p.add_argument("--set", nargs="+", default=[], metavar="NODE.PARAM=VALUE", dest="sets",
                       help=f"parameter overrides, e.g. heli_controller.k1=[12.0,12.0] (nodes: {nodes})")
        p.add_argument("--record", metavar="DIR", help="record every topic to a rosbag2 MCAP bag in DIR (new)")
        p.add_argument("--report", action="store_true",
                       help="metrics and figures from the bag (records to runs/<time>/ unless --record)")
        p.add_argument("--out", help="with --report: directory for metrics and figures (default: BAG/report)")
        _report_options(p)
        p.add_argument("--domain", type=domain, help="ROS_DOMAIN_ID of every process (default: the environment's)")
        p.add_argument("--discovery", choices=("subnet", "localhost"),
                       help="ROS_AUTOMATIC_DISCOVERY_RANGE of every process (default: the environment's; a whole "
                            "sim graph: localhost)")
        p.add_argument("--peers", type=hosts, default=(), metavar="HOST[,HOST]",
                       help="ROS_STATIC_PEERS: hosts to discover by unicast (where multicast does not reach)")
        p.add_argument("--only", type=node_list, default=(), metavar="NODE[,NODE]",
                       help=f"start only these nodes (of {nodes}, heli_foxglove); the others run on another host "
                            f"(README 'Two PCs')")
        _live_options(p)
        p.add_argument("--preflight", type=seconds, default=2.0, metavar="S",
                       help="look this long for another graph in the domain before starting; refuse if one is "
                            "there (0: do not look)")
        p.set_defaults(func=cmd_run, lockstep=False, composed=False, separate=False, emulated=False, arm=False,
                       no_arm=False, hold=False, wait_for_reset=False, rt=False)
    sim.add_argument("--duration", type=duration, default=30.0, help="seconds of plant time")
    mode = sim.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", help="the plant waits for each command (deterministic)")
    mode.add_argument("--realtime", action="store_true", help="the plant's timer paces the graph (the default mode)")
    sim.add_argument("--composed", action="store_true", help="all nodes in one process")
    shape = hw.add_mutually_exclusive_group()
    shape.add_argument("--composed", action="store_true",
                       help="(the default) driver, controller and quantizer in one process: each step read, "
                            "controlled, quantized and written on the board loop's thread (the recorder stays a "
                            "process of its own)")
    shape.add_argument("--separate", action="store_true",
                       help="driver, controller and quantizer each in its own process (misses more deadlines: "
                            "README 'Performance')")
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
                         "following the reference; README 'First-run checklist'")
    hw.add_argument("--rt", action="store_true",
                    help="real-time settings for the board loop: SCHED_FIFO priority 50, memory locked (a refused "
                         "setting: one line saying which limit to raise, and the run goes on)")
    hw.add_argument("--wait-for-reset", action="store_true",
                    help="with --duration: a trip does not end the run (heli reset, heli arm go on); default: a trip "
                         "ends it, exit code 6")

    rp = _sub(sub, "report", help="metrics table and figures of recorded runs, from the bags alone (several: "
                                  "overlaid, e.g. hardware against sim)")
    rp.add_argument("bags", nargs="+", metavar="BAG")
    rp.add_argument("--out", help="output directory (default: the first BAG/report)")
    _report_options(rp)
    rp.add_argument("--csv", action="store_true", help="also export each trajectory as CSV")
    rp.add_argument("--mat", action="store_true", help="also export each trajectory as a MATLAB .mat file")
    rp.set_defaults(func=cmd_report)

    rr = _sub(sub, "rerun", help="offline what-if: recorded measurements through another controller")
    rr.add_argument("bag")
    rr.add_argument("--controller", choices=CONTROLLERS, help="another controller (default: the recorded one)")
    rr.add_argument("--set", nargs="+", default=[], metavar="heli_controller.PARAM=VALUE", dest="sets",
                    help="controller parameters, as for run --set, e.g. heli_controller.k1=[12.0,12.0]")
    rr.add_argument("--out", help="output directory (default: BAG/rerun)")
    rr.set_defaults(func=cmd_rerun)

    pl = _sub(sub, "replay", help="republish a bag's messages with their recorded spacing")
    pl.add_argument("bag")
    pl.add_argument("--rate", type=rate, default=1.0, help="speed factor")
    pl.add_argument("--topics", nargs="+", default=[], help="only these topics (default: all)")
    pl.add_argument("--loop", action="store_true", help="start again at the end")
    pl.add_argument("--clock", action="store_true", help="publish the bag's time on /clock (100 Hz)")
    pl.add_argument("--wait-for-subscribers", type=seconds, default=0.0, metavar="S",
                    help="wait up to S seconds for a subscriber on every topic before starting")
    pl.add_argument("--domain", type=domain, help="ROS_DOMAIN_ID to replay into (default: the environment's)")
    _live_options(pl)
    pl.set_defaults(func=cmd_replay)

    bg = _sub(sub, "bag", help="bag tools: info, recover")
    bs = bg.add_subparsers(dest="bag_cmd", required=True, metavar="TOOL")
    bi = _sub(bs, "info", help="topics, types, counts and duration (like ros2 bag info)")
    bi.add_argument("bag")
    bi.add_argument("--published", action="store_true",
                    help="also compare with what each node reports it published (from /diagnostics in the bag)")
    bi.set_defaults(func=cmd_bag_info)
    br = _sub(bs, "recover", help="rebuild the summary and metadata.yaml of a bag whose recorder was killed")
    br.add_argument("bag")
    br.set_defaults(func=cmd_bag_recover)

    bn = _sub(sub, "bench", help="measure the graph, the controllers and the recorder on this machine")
    bn.add_argument("--quick", action="store_true", help="4 s per graph run instead of 20 s")
    bn.add_argument("--json", metavar="FILE", help="also write every figure to FILE")
    bn.add_argument("--soak", type=minutes, metavar="MINUTES", help="instead: the composed emulated hardware "
                    "graph with the recorder for MINUTES (freshness per minute, RSS, bag size, losses)")
    bn.add_argument("--faults", action="store_true", help="instead: stalls of 0.2, 1 and 3 s of each loop process "
                    "of the emulated separate hardware graph (tripped? RMS |z1| after the resume against a run "
                    "without a stall)")
    bn.set_defaults(func=cmd_bench)

    pa = _sub(sub, "param", help="a running node's parameters (like ros2 param), through its standard services")
    ps = pa.add_subparsers(dest="param_cmd", required=True, metavar="ACTION")
    for name, text in (("list", "the node's parameter names"), ("get", "parameter values"),
                       ("set", "set one parameter live (the node may refuse, with its reason)"),
                       ("dump", "every parameter, as a params file (YAML)")):
        q = _sub(ps, name, help=text)
        q.add_argument("node", help="node name, e.g. heli_controller")
        q.add_argument("--timeout", type=seconds, default=5.0, help="seconds to wait for the node's services")
        q.add_argument("--domain", type=domain, help="ROS_DOMAIN_ID of the graph (default: the environment's)")
        q.set_defaults(func=cmd_param)
        if name == "list":
            q.add_argument("--describe", action="store_true", help="with descriptions and allowed ranges")
        elif name == "get":
            q.add_argument("names", nargs="+", metavar="NAME")
        elif name == "set":
            q.add_argument("name")
            q.add_argument("value", help="YAML, as ros2 param set takes it: 0.05, true, \"[12.0, 12.0]\"")

    stp = _sub(sub, "status", help="each node's latest /diagnostics: the driver's board, watchdog, armed or tripped, "
                                   "attitude and limits (no ros2 CLI needed)")
    stp.add_argument("--watch", type=seconds, default=0.0, metavar="S", help="repeat every S seconds (Ctrl-C ends)")
    stp.add_argument("--all", action="store_true", help="every value each node reports")
    stp.add_argument("--timeout", type=seconds, default=2.0, help="seconds to listen (nodes report once a second; "
                     "with no node heard at all, up to 10 s)")
    stp.add_argument("--domain", type=domain, help="ROS_DOMAIN_ID of the graph (default: the environment's)")
    stp.set_defaults(func=cmd_status)

    from heli_driver.emulated_hil import WIRINGS

    rig = _sub(sub, "rig", help="the Aero 2 itself, before any closed loop: rig check")
    rgs = rig.add_subparsers(dest="rig_cmd", required=True, metavar="ACTION")
    rc = _sub(rgs, "check", help="the guided first contact (once per rig, after every re-cabling): board, LED, "
                                 "encoders by hand, amplifiers at 0 V, a 2 V rotor pulse each on confirmation; a "
                                 "dated report")
    rc.add_argument("--emulated", action="store_true", help="the emulated board, a scripted person's hands")
    rc.add_argument("--wiring", choices=WIRINGS, default="correct", help="with --emulated: a miswired rig to catch")
    rc.add_argument("--no-pulses", action="store_true", help="stop before the rotor pulses (no motor turns)")
    rc.add_argument("--identifier", default="0", help="HIL board identifier (\"0\": the first Aero 2)")
    rc.add_argument("--out", help="report directory (default: runs/rig-check-<time>/)")
    rc.set_defaults(func=cmd_rig_check)

    nd = _sub(sub, "nodes", help="the nodes this host sees in the domain, and the host each runs on (two PCs: run it "
                                 "on both)")
    nd.add_argument("--timeout", type=seconds, default=3.0, help="seconds to listen")
    nd.add_argument("--domain", type=domain, help="ROS_DOMAIN_ID (default: the environment's)")
    nd.add_argument("--discovery", choices=("subnet", "localhost"), help="ROS_AUTOMATIC_DISCOVERY_RANGE "
                    "(default: the environment's)")
    nd.add_argument("--peers", type=hosts, default=(), metavar="HOST[,HOST]", help="ROS_STATIC_PEERS")
    nd.set_defaults(func=cmd_nodes)
    lim = _sub(sub, "limit", help="set every voltage limit of the running loop (controller, quantizer, driver) "
                                  "in the order they accept")
    lim.add_argument("volts", type=voltage, help="V (inf: none; the driver allows at most 24)")
    lim.add_argument("--timeout", type=seconds, default=5.0, help="seconds to wait for the nodes")
    lim.add_argument("--domain", type=domain, help="ROS_DOMAIN_ID of the graph (default: the environment's)")
    lim.set_defaults(func=cmd_limit)

    from .services import DRIVER_SERVICES

    texts = {"arm": "arm the driver (amplifiers on, commands applied)", "disarm": "disarm the driver (0 V, "
             "amplifiers off)", "reset": "clear a latched trip (refused while its cause persists)",
             "zero-encoders": "take the current attitude as pitch = yaw = 0 (disarmed only)"}
    for verb in DRIVER_SERVICES:
        q = _sub(sub, verb, help=texts[verb])
        q.add_argument("--node", default="heli_driver", help="the driver node's name")
        q.add_argument("--timeout", type=seconds, default=5.0, help="seconds to wait for the service")
        q.add_argument("--domain", type=domain, help="ROS_DOMAIN_ID of the graph (default: the environment's)")
        q.set_defaults(func=cmd_driver, verb=verb)
    return ap


def main(argv=None) -> int:
    try:
        return _main(argv)
    except BrokenPipeError:  # `heli bag info ... | head`: the reader left; say nothing more
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


def _main(argv) -> int:
    from heli_bag.storage import BagError

    from .paths import ConfigNotFound
    from .services import ServiceError

    args = parser().parse_args(argv)
    try:
        code = args.func(args)
        sys.stdout.flush()  # here, not at exit: a reader that left (| head) is a BrokenPipeError for main()
        return code
    except (BagError, ValueError, ConfigNotFound, FileNotFoundError, ServiceError) as e:
        print(f"heli: {e}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
