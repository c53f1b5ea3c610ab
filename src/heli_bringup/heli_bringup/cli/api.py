"""What the verbs share (ros2cli's ``api``): argument types, the argument groups several verbs take (declared
once here), the parser builder, and a bag opened from the command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["build_parser", "add_domain", "add_timeout", "add_network", "add_live", "add_report_options",
           "live_line", "open_bag", "LIVE_PORT"]

#: The live view's default port (Foxglove's).
LIVE_PORT = 8765


# -- argument types --------------------------------------------------------------------------
def number(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be a number, got {text!r}") from None


def _checked(text: str, what: str, ok, allowed: str) -> float:
    """``text`` as a number for which ``ok(value)`` holds, or an error naming ``what`` and ``allowed``."""
    v = number(text, what)
    if not ok(v):
        raise argparse.ArgumentTypeError(f"{what} must be {allowed}, got {text}")
    return v


def voltage(text: str) -> float:
    return _checked(text, "voltage limit", lambda v: v > 0.0, "> 0 (or inf)")


def duration(text: str) -> float:
    return _checked(text, "duration", lambda v: 0.0 < v <= 3600.0, "in (0, 3600] s")


def preset(text: str) -> str:
    """A plant preset: a shipped name (paper, aero2) as it is, a file as its absolute path (the nodes of a run
    start elsewhere), checked whole (heli_sim.presets)."""
    from pathlib import Path

    from heli_sim.presets import SHIPPED, why_not

    why = why_not(text)
    if why:
        raise argparse.ArgumentTypeError(why)
    return text if text in SHIPPED else str(Path(text).expanduser().resolve())


def excitation(text: str) -> float:
    return _checked(text, "excitation", lambda v: 0.0 < v <= 12.0, "in (0, 12] V")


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


# -- argument groups -------------------------------------------------------------------------
def add_domain(p, what: str = "of the graph") -> None:
    what = f" {what}" if what else ""
    p.add_argument("--domain", type=domain, help=f"ROS_DOMAIN_ID{what} (default: the environment's)")


def add_timeout(p, default: float, text: str = "seconds to wait for the node's services") -> None:
    p.add_argument("--timeout", type=seconds, default=default, help=text)


def add_network(p, discovery_default: str = "the environment's") -> None:
    """--discovery and --peers: how this host finds the others (docs/networking.md 'Two PCs')."""
    p.add_argument("--discovery", choices=("subnet", "localhost"),
                   help=f"ROS_AUTOMATIC_DISCOVERY_RANGE of every process (default: {discovery_default})")
    p.add_argument("--peers", type=hosts, default=(), metavar="HOST[,HOST]",
                   help="ROS_STATIC_PEERS: hosts to discover by unicast (where multicast does not reach)")


def add_live(p) -> None:
    p.add_argument("--live", nargs="?", type=port, const=LIVE_PORT, metavar="PORT",
                   help=f"serve the graph to Foxglove (heli_foxglove) on PORT (default {LIVE_PORT}); "
                        f"docs/live-view.md")
    p.add_argument("--live-host", default="127.0.0.1", metavar="ADDR",
                   help="the live view's bind address (default 127.0.0.1: this machine only; 0.0.0.0: the lab network)")


def add_report_options(p, batch: bool = False) -> None:
    if not batch:
        p.add_argument("--allow-gaps", action="store_true",
                       help="compute the metrics of a recording with gaps over the steps present (default: refuse)")
    p.add_argument("--window", type=window, action="append", dest="windows", metavar="A:B",
                   help="a metric window, s (A: to the end; repeat for several; default: 5: and 10:"
                        + (")" if batch else ", windows under 1 s left out)"))


# -- the parser ------------------------------------------------------------------------------
class Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """--help shows every option's default, once: not where the help already says it, nor for a flag (False)
    or an option without one (None)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS):
            return text
        return super()._get_help_string(action)


def sub_parser(sub, name: str, **kw) -> argparse.ArgumentParser:
    """A verb's (or an action's) parser; an argument it does not know is refused with its own usage."""
    p = sub.add_parser(name, formatter_class=Formatter, **kw)
    p.set_defaults(_parser=p)
    return p


def refuse_unknown(args, extra: list[str]) -> None:
    """``extra`` (what no parser took) refused by the innermost parser of ``args`` with its own usage, naming
    the closest option it has (``heli batch --controllers all``: did you mean --controller?)."""
    import difflib

    parser = getattr(args, "_parser", None)
    if parser is None:
        return
    options = [o for a in parser._actions for o in a.option_strings]
    hints = [f"{x} (did you mean {close[0]}?)" if (close := difflib.get_close_matches(x.split("=")[0], options, n=1))
             else x for x in extra]
    parser.error(f"unrecognized arguments: {' '.join(hints)}")


def build_parser(verbs) -> argparse.ArgumentParser:
    """The ``heli`` parser of ``verbs`` (modules with NAME, HELP, add_arguments(parser) and main(args); a module
    with NAMES, {name: help}, gives several verbs that share its arguments and main, told apart by ``args.verb``)."""
    ap = argparse.ArgumentParser(prog="heli", formatter_class=Formatter,
                                 description="IRLC control of the Quanser Aero 2 (ROS 2 graph).")
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="VERB")
    for verb in verbs:
        names = verb.NAMES if hasattr(verb, "NAMES") else {verb.NAME: verb.HELP}
        for name, text in names.items():
            p = sub_parser(sub, name, help=text)
            verb.add_arguments(p)
            p.set_defaults(func=verb.main, verb=name)
    return ap


# -- helpers ---------------------------------------------------------------------------------
def live_line(host: str, live_port: int) -> str:
    """What a run or a replay with --live prints: where Foxglove connects."""
    reach = "this machine only" if host in ("127.0.0.1", "localhost", "::1") else f"the network ({host})"
    where = live_port if live_port else "<any free port: heli_foxglove's log line names it>"
    return (f"heli: live view on ws://{'127.0.0.1' if host in ('0.0.0.0', '::') else host}:{where} ({reach}): "
            f"in Foxglove, Open connection -> Foxglove WebSocket; layout config/foxglove_layout.json")


def open_bag(path: str) -> Path:
    """A bag named on the command line, its metadata.yaml rebuilt first if that is all that is wrong."""
    from heli_bag.storage import check_metadata

    note = check_metadata(Path(path))
    if note:
        print(f"heli: {path}: {note}", file=sys.stderr)
    return Path(path)
