"""``heli replay``: a bag's messages republished with their recorded spacing (optionally to Foxglove)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

from heli_nodekit import dds
from heli_nodekit.exit_codes import Exit

from ...graphs import LIVE
from ..api import add_domain, add_live, live_line, open_bag, rate, seconds

NAME = "replay"
HELP = "republish a bag's messages with their recorded spacing"


def add_arguments(pl) -> None:
    pl.add_argument("bag")
    pl.add_argument("--rate", type=rate, default=1.0, help="speed factor")
    pl.add_argument("--topics", nargs="+", default=[], help="only these topics (default: all)")
    pl.add_argument("--loop", action="store_true", help="start again at the end")
    pl.add_argument("--clock", action="store_true", help="publish the bag's time on /clock (100 Hz)")
    pl.add_argument("--wait-for-subscribers", type=seconds, default=0.0, metavar="S",
                    help="wait up to S seconds for a subscriber on every topic before starting")
    add_domain(pl, "to replay into")
    add_live(pl)


def main(args) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from heli_bag.player import PlayOptions, play
    from heli_bag.storage import read_info

    opt = PlayOptions(rate=args.rate, topics=args.topics, loop=args.loop, clock=args.clock,
                      wait_for_subscribers=args.wait_for_subscribers)
    if args.domain is not None:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain)  # this process is the player: read at rclpy.init
    bag = open_bag(args.bag)
    info = read_info(bag)  # a bad bag is refused before anything is created
    live = None
    if args.live is not None:  # the live view beside the player: Foxglove shows the replayed topics
        print(live_line(args.live_host, args.live), flush=True)
        from ...procs import die_with_parent, stop_process

        live = subprocess.Popen([sys.executable, "-m", LIVE.module, "--ros-args", "-p", f"port:={args.live}",
                                 "-p", f"host:={args.live_host}", *scene_parameters(bag)],
                                preexec_fn=die_with_parent)
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    dds.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("heli_player")
    try:
        print(start_line(bag, info, args), flush=True)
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
    return Exit.OK


def scene_parameters(bag) -> list[str]:
    """The live view's 3D bounds and volts scale from the bag's heli_controller parameters (no controller answers
    in a replay): ``-p constraint_bounds:=[...] -p voltage_scale:=...``, or nothing if the bag has none."""
    from heli_bag.storage import read_parameters

    ctl = read_parameters(bag).get("heli_controller", {})
    out = []
    if "kc" in ctl:
        out += ["-p", "constraint_bounds:=[" + ", ".join(repr(float(k)) for k in ctl["kc"]) + "]"]
    if "voltage_limit" in ctl:
        out += ["-p", f"voltage_scale:={float(ctl['voltage_limit'])!r}"]
    return out


def start_line(bag, info, args) -> str:
    """What the replay is about to do: how many messages of which topics, how long they take at the rate."""
    topics = [t for t in info.topics if not args.topics or t["name"] in args.topics]
    count = sum(t["count"] for t in topics)
    span = (info.end_ns - info.start_ns) * 1e-9 / args.rate
    plural = "" if len(topics) == 1 else "s"
    return (f"heli: replaying {count} messages of {len(topics)} topic{plural} from {bag} at {args.rate:g}x "
            f"(~{span:.1f} s{', looping' if args.loop else ''}{', with /clock' if args.clock else ''}) into "
            f"ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID') or 0}; Ctrl-C stops")
