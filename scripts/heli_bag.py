"""The bag commands of scripts/heli: report, rerun, replay, bag info, bag recover."""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np

from heli_msgs_py.bag import BagError, read_info, read_parameters, recover

__all__ = ["cmd_report", "cmd_rerun", "cmd_replay", "cmd_bag_info", "cmd_bag_recover", "report", "add_parsers"]


def _clean(d: dict) -> dict:
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}


def report(bag: Path, out: Path, title: str = "") -> tuple[dict, list[Path], int]:
    """Metrics (as batch computes them) and figures of the run in ``bag``; returns (metrics, figures, steps)."""
    from heli_control.experiment import metrics
    from heli_control.figures import write_figures
    from heli_control.from_messages import trajectory_from_bag

    tr = trajectory_from_bag(bag)
    if len(tr.t) == 0:
        raise BagError(f"{bag}: no complete control step recorded")
    m = metrics(tr)
    m["controller_us_median"] = float("nan")  # wall time per step is not in the bag
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(_clean(m), indent=2) + "\n")
    paths = write_figures([tr], out, title=title or f"({Path(bag).name})")
    return m, paths, len(tr.t)


def cmd_report(args) -> int:
    from heli import format_table

    bag = Path(args.bag)
    out = Path(args.out) if args.out else (bag if bag.is_dir() else bag.parent) / "report"
    m, paths, steps = report(bag, out)
    print(f"{steps} steps from {bag}")
    print(format_table([m]))
    print(f"wrote {out / 'metrics.json'} and " + ", ".join(p.name for p in paths) + f" in {out}")
    return 0


def _rerun_values(recorded: dict, sets: list[str], controller: str | None) -> dict:
    """The recorded controller parameters with ``--controller`` and ``--set`` applied (checked by the spec)."""
    import yaml

    from heli_control.controller_node import controller_specs

    specs = {s.name: s for s in controller_specs()}
    values = {name: specs[name].check(recorded[name]) if name in recorded else s.default for name, s in specs.items()}
    if controller:
        values["controller"] = specs["controller"].check(controller)
    for item in sets:
        name, sep, text = item.partition("=")
        if not sep or name not in specs:
            raise ValueError(f"--set wants param=value with a heli_controller parameter, got {item!r}")
        values[name] = specs[name].check(yaml.safe_load(text))
    return values


def cmd_rerun(args) -> int:
    """Offline what-if: the recorded measurements through another controller, open loop."""
    from heli_control.controller_node import build_config
    from heli_control.controllers import controller_from_params
    from heli_control.experiment import open_loop
    from heli_control.from_messages import trajectory_from_bag
    from heli_control.figures import write_rerun_figure
    from heli_sim.model import PRESETS

    bag = Path(args.bag)
    tr = trajectory_from_bag(bag)
    recorded = read_parameters(bag)["heli_controller"]
    values = _rerun_values(recorded, args.sets, args.controller)
    cfg = build_config(values)
    ctrl = controller_from_params(cfg.controller, cfg.params, PRESETS[cfg.preset])
    n = len(tr.t)
    u = open_loop(ctrl, tr.t, tr.x, cfg.reference)
    ref_err = float(np.max(np.abs(np.array([cfg.reference(t).xd for t in tr.t]) - tr.xd))) if n else 0.0
    diff = u - tr.u
    rows = []
    for i, axis in enumerate(("pitch", "yaw")):
        rows.append({"axis": axis, "rms_recorded": float(np.sqrt(np.mean(tr.u[:, i] ** 2))),
                     "rms_rerun": float(np.sqrt(np.mean(u[:, i] ** 2))),
                     "rms_diff": float(np.sqrt(np.mean(diff[:, i] ** 2))),
                     "max_abs_diff": float(np.max(np.abs(diff[:, i])))})
    changed = {k: v for k, v in values.items() if k not in recorded or recorded[k] != (list(v) if isinstance(v, tuple) else v)}
    print(f"rerun of {bag}: {n} recorded steps through {cfg.controller}"
          f"{' with ' + ', '.join(f'{k}={v}' for k, v in changed.items()) if changed else ' (recorded parameters)'}")
    print("open loop: the recorded measurements are replayed; the plant does not react to the new commands")
    print(f"reference recomputed from the recorded parameters: max |x_d - recorded| = {ref_err:.2e} rad")
    print(f"{'axis':5s}  {'rms u rec':>10s}  {'rms u new':>10s}  {'rms diff':>10s}  {'max diff':>10s}  (V)")
    for r in rows:
        print(f"{r['axis']:5s}  {r['rms_recorded']:10.4f}  {r['rms_rerun']:10.4f}  {r['rms_diff']:10.4f}  "
              f"{r['max_abs_diff']:10.4f}")
    out = Path(args.out) if args.out else (bag if bag.is_dir() else bag.parent) / "rerun"
    out.mkdir(parents=True, exist_ok=True)
    (out / "rerun.json").write_text(json.dumps({"bag": str(bag), "controller": cfg.controller,
                                                "changed": {k: list(v) if isinstance(v, tuple) else v
                                                            for k, v in changed.items()},
                                                "rows": rows, "reference_max_error": ref_err}, indent=2) + "\n")
    fig = write_rerun_figure(tr.t, tr.u, u, out / "rerun.png", title=f"{cfg.controller} vs recorded")
    print(f"wrote {out / 'rerun.json'} and {fig.name} in {out}")
    return 0


def cmd_replay(args) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from heli_msgs_py.player import PlayOptions, play

    opt = PlayOptions(rate=args.rate, topics=args.topics, loop=args.loop, clock=args.clock,
                      wait_for_subscribers=args.wait_for_subscribers)
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("heli_player")
    try:
        t0 = time.monotonic()
        sent = play(node, Path(args.bag), opt, stop)
        print(f"heli: replayed {sent} messages in {time.monotonic() - t0:.2f} s"
              f"{' (stopped)' if stop.is_set() else ''}", flush=True)
        time.sleep(0.2)  # reliable delivery of the last messages
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)
    return 0


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}"
        n /= 1024
    return ""


def published_vs_recorded(bag) -> dict[str, tuple[int, int]]:
    """``{topic: (published, recorded)}`` for every topic whose publishers count what they send (the
    ``published[<topic>]`` values in their last /diagnostics report in the bag); /diagnostics is
    counted per node (``/diagnostics <node>``), the recorder's own excluded (it reports while recording)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from heli_msgs_py.bag import iter_messages
    from heli_msgs_py.interface import NODE_NAMES, TOPICS

    diag = TOPICS["diagnostics"]
    last, statuses = {}, {}
    for _t, _l, _p, data in iter_messages(bag, [diag]):
        for st in deserialize_message(data, DiagnosticArray).status:
            last[st.name] = {kv.key: kv.value for kv in st.values}
            statuses[st.name] = statuses.get(st.name, 0) + 1
    recorded = {t["name"]: t["count"] for t in read_info(bag).topics}
    out: dict[str, tuple[int, int]] = {}
    for node, values in sorted(last.items()):
        for key, value in values.items():
            if not key.startswith("published["):
                continue
            topic = key[len("published["):-1]
            if topic == diag:
                if node != NODE_NAMES["recorder"]:
                    out[f"{diag} {node}"] = (int(value), statuses[node])
                continue
            sent = out.get(topic, (0, 0))[0] + int(value)
            out[topic] = (sent, recorded.get(topic, 0))
    return out


def cmd_bag_info(args) -> int:
    info = read_info(Path(args.bag))
    bag = Path(args.bag)
    files = [info.path] if bag.is_file() else sorted(bag.glob("*.mcap"))
    print(f"Files:             {', '.join(f.name for f in files)}")
    print(f"Bag size:          {_size(sum(f.stat().st_size for f in files))}")
    print("Storage id:        mcap")
    print(f"Compression:       {info.compression} (per chunk)")
    dur = (info.end_ns - info.start_ns) * 1e-9
    print(f"Duration:          {dur:.3f} s")
    print(f"Start:             {info.start_ns * 1e-9:.9f} s")
    print(f"End:               {info.end_ns * 1e-9:.9f} s")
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
    if args.published:
        rows = published_vs_recorded(bag)
        lost = {t: p - r for t, (p, r) in rows.items() if p != r}
        print("Published/recorded (publishers' own counts, from their last /diagnostics in the bag):")
        for t, (p, r) in rows.items():
            print(f"  {t:{max(map(len, rows))}s}  {p:7d} / {r:7d}{'' if p == r else f'  ({p - r:+d})'}")
        print("  every published message recorded" if not lost else f"  missing: {lost}")
    return 0


def cmd_bag_recover(args) -> int:
    path, n = recover(Path(args.bag))
    print(f"heli: recovered {n} messages into {path} (original kept as {path.name}.orig); metadata.yaml rewritten")
    return 0


def add_parsers(sub) -> None:
    rp = sub.add_parser("report", help="metrics table and figures of a recorded run, from the bag alone")
    rp.add_argument("bag")
    rp.add_argument("--out", help="output directory (default BAG/report)")
    rp.set_defaults(func=cmd_report)

    rr = sub.add_parser("rerun", help="offline what-if: recorded measurements through another controller")
    rr.add_argument("bag")
    rr.add_argument("--controller", choices=("irlc", "annc", "rlc", "pd"))
    rr.add_argument("--set", nargs="+", default=[], metavar="PARAM=VALUE", dest="sets",
                    help="heli_controller parameters, e.g. k1=[12.0,12.0]")
    rr.add_argument("--out", help="output directory (default BAG/rerun)")
    rr.set_defaults(func=cmd_rerun)

    pl = sub.add_parser("replay", help="republish a bag's messages with their recorded spacing")
    pl.add_argument("bag")
    pl.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1)")
    pl.add_argument("--topics", nargs="+", default=[], help="only these topics")
    pl.add_argument("--loop", action="store_true", help="start again at the end")
    pl.add_argument("--clock", action="store_true", help="publish the bag's time on /clock (100 Hz)")
    pl.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                    help="wait up to S seconds for a subscriber on every topic before starting")
    pl.set_defaults(func=cmd_replay)

    b = sub.add_parser("bag", help="bag tools")
    bs = b.add_subparsers(dest="bag_cmd", required=True)
    bi = bs.add_parser("info", help="topics, types, counts and duration (like ros2 bag info)")
    bi.add_argument("bag")
    bi.add_argument("--published", action="store_true",
                    help="also compare with what each node reports it published (from /diagnostics in the bag)")
    bi.set_defaults(func=cmd_bag_info)
    br = bs.add_parser("recover", help="rebuild the summary and metadata.yaml of a bag whose recorder was killed")
    br.add_argument("bag")
    br.set_defaults(func=cmd_bag_recover)


def run(func, args) -> int:
    try:
        return func(args)
    except (BagError, ValueError, FileNotFoundError) as e:
        print(f"heli: {e}", file=sys.stderr)
        return 2
