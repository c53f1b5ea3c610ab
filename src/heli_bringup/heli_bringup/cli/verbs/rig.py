"""``heli rig check``: the guided first contact with the Aero 2, before any closed loop (heli_driver.rig_check)."""

from __future__ import annotations

import sys
from pathlib import Path

from heli_nodekit.exit_codes import Exit

from ..api import sub_parser

NAME = "rig"
HELP = "the Aero 2 itself, before any closed loop: rig check"


def add_arguments(rig) -> None:
    from heli_driver.emulated_hil import WIRINGS

    rgs = rig.add_subparsers(dest="rig_cmd", required=True, metavar="ACTION")
    rc = sub_parser(rgs, "check", help="the guided first contact (once per rig, after every re-cabling): board, LED, "
                                       "encoders by hand, amplifiers at 0 V, a 2 V rotor pulse each on confirmation; "
                                       "a dated report")
    rc.add_argument("--emulated", action="store_true", help="the emulated board, a scripted person's hands")
    rc.add_argument("--wiring", choices=WIRINGS, default="correct", help="with --emulated: a miswired rig to catch")
    rc.add_argument("--no-pulses", action="store_true", help="stop before the rotor pulses (no motor turns)")
    rc.add_argument("--identifier", default="0", help="HIL board identifier (\"0\": the first Aero 2)")
    rc.add_argument("--out", help="report directory (default: runs/rig-check-<time>/)")


def main(args) -> int:
    """The guided first contact with the rig (heli_driver.rig_check), its report in runs/rig-check-<time>/."""
    from heli_driver.board import BoardError, QuanserAero2Board
    from heli_driver.emulated_hil import EmulatedAero2Board
    from heli_driver.rig_check import ConsolePerson, RigCheck, ScriptedPerson, write_report

    from ...paths import new_run_dir

    try:
        if args.emulated:  # a scripted person moves the emulated body; no disturbance: a person holds still
            board = EmulatedAero2Board(args.identifier, wiring=args.wiring, disturbance_amplitude=0.0)
            person = ScriptedPerson(board.card)
        else:
            board = QuanserAero2Board(args.identifier)
            person = ConsolePerson()
    except BoardError as e:
        print(f"heli: {e}", file=sys.stderr)
        return Exit.USAGE
    print(f"heli: rig check of the {'emulated' if args.emulated else 'Quanser'} Aero 2 (board "
          f"{args.identifier!r}{', wiring ' + args.wiring if args.emulated else ''}); the graph must not be running",
          flush=True)
    if args.emulated:
        person.say = lambda text: print(text, flush=True)
    report = RigCheck(board, person, pulses=not args.no_pulses).run()
    out = Path(args.out) if args.out else new_run_dir("rig-check-")
    js, txt = write_report(report, out)
    print(f"heli: rig check {report['result'].upper()}; wrote {js} and {txt.name}", flush=True)
    return Exit.OK if report["result"] == "pass" else Exit.FAILED
