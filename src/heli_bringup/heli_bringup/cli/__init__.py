"""``heli``: the project's command (a console entry point; ``scripts/heli`` bootstraps the venv and runs it).

    heli demo                      case 2 IRLC through the graph (lockstep), recorded; metrics and figures
    heli batch [options]           batch reproduction of Section IV (no ROS)
    heli run sim|hardware ...      the simulated graph, or the Aero 2 graph (--emulated: the emulated board)
    heli identify BAG --out FILE   a preset file of the rig from an identification run (run --excite)
    heli report | rerun | replay BAG, heli bag info | recover BAG
    heli bench [--quick] [--json FILE]   the performance targets (instead: --soak MINUTES, or --faults: stalls)
    heli param list|get|set|dump NODE ...; heli arm | disarm | reset | zero-encoders

One module per verb (``verbs/``, as ros2cli's ``verb/``), each parsing its own options and calling the
library; what they share is in ``api``.  Nothing outside this package imports it.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import threading

from heli_nodekit.exit_codes import Exit

from .api import build_parser, refuse_unknown

__all__ = ["main", "parser", "verb_modules", "VERB_MODULES", "DRIVER_VERBS"]

#: The verbs' modules (``verbs/``), in --help order; a module is named after its verb, but for ``driver``.
VERB_MODULES = ("demo", "batch", "sweep", "run", "identify", "report", "rerun", "replay", "bag", "bench", "param",
                "status", "rig", "nodes", "limit", "driver")
#: The verbs of the ``driver`` module (its NAMES; tests/test_front_door.py holds the two equal).
DRIVER_VERBS = ("arm", "disarm", "reset", "zero-encoders")


def verb_modules(names=VERB_MODULES) -> list:
    """The verb modules ``names`` (each imported on first use: a verb's imports are its own)."""
    return [importlib.import_module(f"{__name__}.verbs.{n}") for n in names]


def parser(verb: str | None = None):
    """The ``heli`` parser: every verb, or only ``verb``'s (what running it needs: ``heli param get`` does not
    import the batch loop's numpy and the graphs' message types; 0.25 s of a 1 s budget on a loaded host)."""
    if verb is None:
        return build_parser(verb_modules())
    return build_parser(verb_modules(["driver" if verb in DRIVER_VERBS else verb]))


def main(argv=None) -> int:
    if threading.current_thread() is threading.main_thread():
        # Ctrl-C is a stop from the first instruction on, even when this process was started with SIGINT
        # ignored (a background job of a script, a pytest-xdist worker's child): a run that ignored it until
        # its own handlers were up ran on (a fresh-clone test's SIGINT at start-up was lost that way)
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return _main(argv)
    except KeyboardInterrupt:  # Ctrl-C before a verb's own handling (a run still planning): quietly, as a stop
        print("\nheli: interrupted", file=sys.stderr)
        return Exit.INTERRUPTED
    except BrokenPipeError:  # `heli bag info ... | head`: the reader left; say nothing more
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


def _main(argv) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    first = argv[0] if argv else ""
    known = first in VERB_MODULES or first in DRIVER_VERBS
    ap = parser(first if known else None)  # an unknown word or --help: every verb, for the usage and did-you-mean
    args, extra = ap.parse_known_args(argv)
    if extra:
        refuse_unknown(args, extra)  # the verb's own usage, not the top level's
        ap.parse_args(argv)  # (a parser without a verb of its own: argparse's own refusal)
    try:
        code = args.func(args)
        sys.stdout.flush()  # here, not at exit: a reader that left (| head) is a BrokenPipeError for main()
        return int(code)
    except Exception as e:  # the refusals a person gets in one line; imported here: a verb's imports are its own
        from heli_bag.storage import BagError

        from ..paths import ConfigNotFound
        from ..services import ServiceError

        if not isinstance(e, (BagError, ValueError, ConfigNotFound, FileNotFoundError, ServiceError)):
            raise
        print(f"heli: {e}", file=sys.stderr)
        return Exit.USAGE
