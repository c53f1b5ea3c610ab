"""``heli status``: each node's latest /diagnostics, as ``ros2 topic echo /diagnostics`` would show it."""

from __future__ import annotations

import signal
import sys
import threading

from heli_nodekit.exit_codes import Exit

from ..api import add_domain, add_timeout, seconds

NAME = "status"
HELP = ("each node's latest /diagnostics: the driver's lifecycle state, board, watchdog, armed or tripped, attitude "
        "and limits "
        "(no ros2 CLI needed)")

#: What ``heli status`` shows of each node without --all (the rest: --all).
STATUS_KEYS = {"heli_driver": ("lifecycle_state", "board", "hil_watchdog", "armed", "trip", "pitch_rad", "yaw_rad",
                               "voltage_limit_V", "current_A_0", "current_A_1"),
               "heli_controller": ("controller", "voltage_limit", "steps", "rejected_total"),
               "heli_quantizer": ("limit", "rejected_total"), "heli_sim": ("sim_time", "steps"),
               "heli_recorder": ("recorded", "safe_until", "io_error")}
_LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}



def add_arguments(stp) -> None:
    stp.add_argument("--watch", type=seconds, default=0.0, metavar="S", help="repeat every S seconds (Ctrl-C ends)")
    stp.add_argument("--all", action="store_true", help="every value each node reports")
    add_timeout(stp, 2.0, "seconds to listen (nodes report once a second; with no node heard at all, up to 10 s)")
    add_domain(stp)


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


def main(args) -> int:
    """Each node's latest /diagnostics, as ``ros2 topic echo /diagnostics`` would show it, without the CLI."""
    from ...services import StatusWatcher

    # --watch ends with Ctrl-C, quietly: the signal only sets ``stop`` and the loop leaves between two reads (a
    # KeyboardInterrupt could land anywhere, a callback or the middleware's teardown included)
    stop = threading.Event()
    old = signal.signal(signal.SIGINT, lambda *_: stop.set()) if args.watch else None
    try:
        with StatusWatcher(domain=args.domain, stop=stop) as w:
            while not stop.is_set():
                statuses = w.wait(args.timeout)
                if stop.is_set():
                    break
                if not statuses:
                    print("heli: no node reported on /diagnostics (is a graph running, in this ROS_DOMAIN_ID?)",
                          file=sys.stderr)
                    return Exit.FAILED
                print("\n".join(_status_lines(statuses, args.all)), flush=True)
                if not args.watch:
                    return Exit.OK
                if not stop.wait(args.watch):
                    print(flush=True)
        return Exit.OK
    finally:
        if old is not None:
            signal.signal(signal.SIGINT, old)
