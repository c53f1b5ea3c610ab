"""The rig check: the guided first contact with an Aero 2, before any closed loop (free of ROS).

Run once per rig and after every re-cabling (``heli rig check``; docs/aero2.md "Running on the Aero 2"), like Quanser's
hardware-interfacing lab but scripted.  With the graph stopped (the check opens the board itself):

1. ``board``: open it as the driver does (board.py's start-up sequence); what it found (watchdog, notes).
2. ``led``: red, green, blue in turn -- the person says whether they saw them.
3. ``rest``: the body level and still, amplifiers off: angles and currents near 0.
4. ``pitch by hand``, ``yaw by hand``: the person moves the body, the angles are shown live; the signs the
   controller assumes (nose up: pitch rises; counter-clockwise seen from above: yaw rises) and the channels (a
   pitch move must not move the yaw reading: swapped cables) are checked.
5. ``yaw full turn``: one turn by hand reads 2 pi within 5 %: the counts per revolution (4096) the driver assumes.
6. ``amplifiers at 0 V``: enabled with 0 V written (the HIL watchdog running), the currents read near 0.
7. Only on the person's explicit confirmation: ``front rotor pulse``, ``rear rotor pulse`` -- at most
   ``PULSE_V`` for ``PULSE_S`` each -- and the angle must move the way the nominal model's ``B(x)`` predicts (an
   inverted motor or swapped motor cables are named).

A failed step skips the steps that drive the motors.  Every step lands in the report (``heli-rig-check/1``: JSON
and text), whatever happened; the board is closed (0 V, amplifiers off) on every way out.  :class:`ScriptedPerson`
moves an emulated board's body instead of a person's hands, so every step runs in the tests, with the emulator's
miswired rigs.
"""

from __future__ import annotations

import datetime
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from heli_sim.model import nominal_terms
from heli_sim.presets import plant_params

from .board import LED, Aero2Board, BoardError
from .hil_facts import ENCODER_COUNTS

__all__ = ["RigCheck", "StepResult", "ScriptedPerson", "ConsolePerson", "STEPS", "PULSE_V", "PULSE_S", "SCHEMA",
           "write_report"]

SCHEMA = "heli-rig-check/1"
STEPS = ("board", "led", "rest", "pitch by hand", "yaw by hand", "yaw full turn", "amplifiers at 0 V",
         "front rotor pulse", "rear rotor pulse")
#: The rotor pulses: at most this voltage, this long (the issue's bound: <= 2 V, <= 0.5 s).
PULSE_V, PULSE_S = 2.0, 0.5
#: A pulse is cut short past these angles (rad): the check never swings the body far.
PULSE_BOUND = (0.3, 0.6)
HAND_MOVE = {"pitch by hand": (0, 0.15), "yaw by hand": (1, 0.3)}  # axis, rad to count as moved
LEVEL = 0.05  # rad: "level" for the rest step
CURRENT_AT_0V = 0.1  # A: the most a motor may draw at 0 V
TURN_TOLERANCE = 0.05
_AXES = ("pitch", "yaw")


@dataclass
class StepResult:
    name: str
    result: str  # pass | fail | skipped
    found: str = ""
    expected: str = ""
    advice: str = ""


class ConsolePerson:
    """A person at the rig, through the terminal: instructions printed, the angles shown live, y/N asked."""

    patience = 60.0  # s to wait for a hand motion

    def __init__(self, ask=input, out=print, live: bool | None = None):
        import sys

        self._ask, self._out = ask, out
        self._live = sys.stdout.isatty() if live is None else live  # a terminal: one line, rewritten
        self._showing = False

    def say(self, text: str) -> None:
        if self._showing:
            self._out("")
            self._showing = False
        self._out(text)

    def show(self, text: str) -> None:
        if self._live:
            self._out("\r    " + text, end="", flush=True)
            self._showing = True
        else:
            self._out("    " + text)

    def confirm(self, question: str) -> bool:
        self.say("")
        return self._ask(f"{question} [y/N] ").strip().lower() in ("y", "yes")

    def saw(self, question: str) -> bool:
        return self.confirm(question)

    def do(self, step: str, instruction: str) -> None:
        self.say(f"  -> {instruction}")

    def done(self, step: str) -> None:
        self.say("  -> thank you: now put the body back where it started and let go")


class ScriptedPerson:
    """The rehearsal's person: moves the emulated card's body (``EmulatedHIL.hand_to``) as the instructions say,
    answers the questions with ``answers`` (default yes), and says what it was told in ``heard``."""

    patience = 3.0
    #: where a hand puts the body for each step (physical pitch, yaw, rad)
    POSES = {"pitch by hand": (0.35, 0.0), "yaw by hand": (0.0, 0.8), "yaw full turn": (0.0, 2.0 * math.pi)}

    def __init__(self, card, answers: bool = True):
        self.card, self.answers = card, answers
        self.heard: list[str] = []

    def say(self, text: str) -> None:
        self.heard.append(text)

    def show(self, text: str) -> None:
        pass

    def confirm(self, question: str) -> bool:
        self.heard.append(question)
        return self.answers

    def saw(self, question: str) -> bool:
        return self.confirm(question)

    def do(self, step: str, instruction: str) -> None:
        self.heard.append(instruction)
        self.card.hand_to(*self.POSES[step])

    def done(self, step: str) -> None:
        self.card.hand_to(0.0, 0.0)  # back level, where it started
        self.card.release()


@dataclass
class RigCheck:
    """The procedure on ``board`` (not open yet) with ``person``; :meth:`run` returns the report (a dict)."""

    board: Aero2Board
    person: object
    pulses: bool = True  # the rotor pulses, still only after the person's confirmation
    steps: list[StepResult] = field(default_factory=list)
    found: dict = field(default_factory=dict)

    # -- reading -------------------------------------------------------------------------------------------
    def _read(self):
        s = self.board.read()
        if self.board.watchdog_running or self.board.amplifiers:
            self.board.write(self._volts)  # every sample once the watchdog runs: it reloads it
        return s

    def _watch(self, seconds: float, until=None, show_every: float = 0.1):
        """Samples for ``seconds`` (or until ``until(sample)``), the angles shown live; the last sample."""
        end = time.monotonic() + seconds
        shown = 0.0
        s = self._read()
        while time.monotonic() < end and not (until and until(s)):
            s = self._read()
            if time.monotonic() - shown > show_every:
                shown = time.monotonic()
                self.person.show(f"pitch {s.position[0]:+.3f} rad   yaw {s.position[1]:+.3f} rad")
        return s

    def _settled(self, seconds: float = 3.0, still: float = 0.5):
        """The body at rest: no encoder count changed for ``still`` s (at most ``seconds``: the tachometers read 0
        at a slow drift, the counts do not); the last sample."""
        since = time.monotonic()
        end = since + seconds
        s = self._read()
        counts = s.counts.copy()
        while time.monotonic() < end and time.monotonic() - since < still:
            s = self._read()
            if np.any(s.counts != counts):
                counts, since = s.counts.copy(), time.monotonic()
        return s

    def _add(self, name: str, ok: bool | None, found: str, expected: str = "", advice: str = "") -> bool:
        self.steps.append(StepResult(name, "skipped" if ok is None else "pass" if ok else "fail", found, expected,
                                     advice))
        self.person.say(f"[{self.steps[-1].result:7s}] {name}: {found}" + (f" -- {advice}" if advice else ""))
        return bool(ok)

    # -- the steps -----------------------------------------------------------------------------------------
    def run(self) -> dict:
        self._volts = np.zeros(2)
        try:
            self._steps()
        except BoardError as e:
            done = {s.name for s in self.steps}
            here = next(n for n in STEPS if n not in done)
            self._add(here, False, f"board error: {e}", advice="outputs off; see docs/aero2.md 'Running on the Aero 2'")
        finally:
            self.found["close"] = self.board.close() if self.board.is_open else []
        done = {s.name for s in self.steps}
        for name in STEPS:  # every step named, in order
            if name not in done:
                self._add(name, None, "not run: an earlier step failed or was declined")
        self.steps.sort(key=lambda s: STEPS.index(s.name))
        results = {s.result for s in self.steps}
        return {"schema": SCHEMA, "when": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                "result": "fail" if "fail" in results else "incomplete" if "skipped" in results else "pass",
                "board": self.found, "steps": [asdict(s) for s in self.steps]}

    def _steps(self) -> None:
        b = self.board
        b.open()
        b.start()
        self.found.update(hardware_watchdog=b.hardware_watchdog, watchdog_problem=b.watchdog_problem,
                          notes=list(b.notes))
        self._add("board", True, "open; HIL watchdog " + ("on" if b.hardware_watchdog else
                                                           f"refused ({b.watchdog_problem}): software watchdog")
                  + "".join(f"; {n}" for n in b.notes))
        if not self._led():
            return
        if not self._rest():
            return
        for step in ("pitch by hand", "yaw by hand"):
            if not self._hand(step):
                return
        if not self._full_turn():
            return
        if not self._amplifiers_at_0v():
            return
        if not self.pulses:
            self._add("front rotor pulse", None, "not run: --no-pulses")
            return
        if not self.person.confirm(f"Next: each rotor spins at {PULSE_V:g} V for {PULSE_S:g} s. Keep hands, hair and "
                                   f"cables clear of the rotors. Go on?"):
            self._add("front rotor pulse", None, "not run: not confirmed")
            return
        for motor in (0, 1):
            if not self._pulse(motor):
                return

    def _led(self) -> bool:
        for colour in ("stopped", "armed", "watchdog"):  # red, green, blue
            self.board.set_led(LED[colour])
            self._watch(0.4)
        self.board.set_led(LED["standby"])
        seen = self.person.saw("Did the LED on the Aero 2 base show red, then green, then blue?")
        return self._add("led", seen, "seen" if seen else "not seen", "red, green, blue",
                         "" if seen else "check the USB cable and the board's power; the LED is channel 11000-11002")

    def _rest(self) -> bool:
        self.person.say("Leave the body level and still (the yaw anywhere); the amplifiers are off.")
        s = self._watch(0.5)
        ok = abs(s.position[0]) < LEVEL and np.all(np.abs(s.velocity) < 0.05) and np.all(np.abs(s.current) < 0.1)
        return self._add("rest", ok, f"pitch {s.position[0]:+.3f} rad, rates {np.round(s.velocity, 3).tolist()} "
                                     f"rad/s, currents {np.round(s.current, 3).tolist()} A",
                         f"|pitch| < {LEVEL} rad, still, no current",
                         "" if ok else "the encoders are zeroed at open: start with the body level and still")

    def _hand(self, step: str) -> bool:
        axis, needed = HAND_MOVE[step]
        other = 1 - axis
        start = self._read().position.copy()
        words = {0: "tilt the nose (the front rotor) UP by about 20 degrees and hold it",
                 1: "turn the body COUNTER-CLOCKWISE, seen from above, by about 45 degrees and hold it"}[axis]
        self.person.do(step, words)
        s = self._watch(self.person.patience, until=lambda s: np.max(np.abs(s.position - start)) > needed)
        s = self._watch(0.3)  # held: the reading settles
        d = s.position - start
        self.person.done(step)
        self._watch(self.person.patience, until=lambda s: np.max(np.abs(s.position - start)) < LEVEL)
        found = f"pitch {d[0]:+.3f} rad, yaw {d[1]:+.3f} rad"
        expected = f"{_AXES[axis]} rises by more than {needed} rad, {_AXES[other]} moves less than half as much"
        if np.max(np.abs(d)) <= needed * 0.5:
            return self._add(step, False, found, expected, f"no reading moved: is encoder {2 + axis} "
                             f"({_AXES[axis]}) plugged in, and was the body moved?")
        if abs(d[other]) > abs(d[axis]):
            return self._add(step, False, found, expected, f"moving {_AXES[axis]} moved the {_AXES[other]} reading: "
                             "the pitch and yaw encoder cables are swapped (encoder 2 = pitch, 3 = yaw)")
        if d[axis] < 0:
            return self._add(step, False, found, expected, f"the {_AXES[axis]} encoder counts backwards: its sign is "
                             "inverted (the controller assumes nose up / counter-clockwise positive)")
        ok = d[axis] > needed and abs(d[other]) < 0.5 * abs(d[axis])
        return self._add(step, ok, found, expected, "" if ok else "move further, or check the cabling")

    def _full_turn(self) -> bool:
        start = self._read().position.copy()
        self.person.do("yaw full turn", "turn the body ONE FULL TURN counter-clockwise, seen from above, and hold "
                                        "it where it started")
        self._watch(self.person.patience * 2, until=lambda s: s.position[1] - start[1] > 5.0)
        s = self._watch(0.3)
        turn = s.position[1] - start[1]
        self.person.done("yaw full turn")
        self._watch(self.person.patience, until=lambda s: abs(s.position[0] - start[0]) < LEVEL and (
            abs(s.position[1] - start[1]) < LEVEL or abs(s.position[1] - start[1] - 2 * math.pi) < LEVEL))
        counts = ENCODER_COUNTS[3]
        ok = abs(turn / (2 * math.pi) - 1.0) < TURN_TOLERANCE
        return self._add("yaw full turn", ok, f"yaw {turn:+.3f} rad", f"2 pi = 6.283 rad within {TURN_TOLERANCE:.0%}",
                         "" if ok else f"the yaw encoder would have {counts * turn / (2 * math.pi):.0f} counts per "
                                       f"revolution, the driver assumes {counts}: check the encoder and its cable")

    def _amplifiers_at_0v(self) -> bool:
        b = self.board
        self._volts = np.zeros(2)
        b.write(self._volts)
        b.start_watchdog()
        b.enable(True)
        s = self._watch(0.5)
        peak = float(np.max(np.abs(s.current)))
        b.write(np.zeros(2))
        b.enable(False)
        ok = peak < CURRENT_AT_0V
        return self._add("amplifiers at 0 V", ok, f"currents {np.round(s.current, 3).tolist()} A, watchdog "
                         f"{'running' if b.watchdog_running else 'software'}", f"|I| < {CURRENT_AT_0V} A",
                         "" if ok else "current at 0 V: a motor or amplifier fault -- stop and check the wiring")

    def _pulse(self, motor: int) -> bool:
        """``PULSE_V`` on one motor for ``PULSE_S``, then 0 V for 0.3 s; the largest displacement's direction."""
        name = ("front rotor pulse", "rear rotor pulse")[motor]
        b = self.board
        first = self._settled()
        t_first = time.monotonic()
        s = self._watch(0.4)
        # the drift before the pulse (a body still swinging from the last, a yaw that coasts): subtracted, so the
        # displacement is the pulse's own
        drift = (s.position - first.position) / max(time.monotonic() - t_first, 1e-3)
        start = s.position.copy()
        _L, B = nominal_terms(np.array([start[0], 0.0, 0.0, 0.0]), plant_params("aero2"))
        axis = motor  # front rotor -> pitch, rear -> yaw: the diagonal of B(x) the controller relies on
        predicted = math.copysign(1.0, B[axis, motor])
        b.write(np.zeros(2))
        b.enable(True)
        peak = np.zeros(2)
        t0 = time.monotonic()
        cut = ""
        while time.monotonic() - t0 < PULSE_S + 0.3:
            on = time.monotonic() - t0 < PULSE_S and not cut
            self._volts = np.array([PULSE_V if on and m == motor else 0.0 for m in (0, 1)])
            s = self._read()
            d = s.position - start - drift * (time.monotonic() - t0)
            peak = np.where(np.abs(d) > np.abs(peak), d, peak)
            if abs(d[0]) > PULSE_BOUND[0] or abs(d[1]) > PULSE_BOUND[1]:
                cut = cut or f"cut short at pitch {d[0]:+.3f}, yaw {d[1]:+.3f} rad"
        self._volts = np.zeros(2)
        b.write(self._volts)
        b.enable(False)
        self._watch(0.5)
        step = 2 * math.pi / ENCODER_COUNTS[2 + axis]
        found = f"+{PULSE_V:g} V: pitch {peak[0]:+.4f} rad, yaw {peak[1]:+.4f} rad" + (f" ({cut})" if cut else "")
        expected = f"{_AXES[axis]} {'rises' if predicted > 0 else 'falls'} (the model's B[{axis},{motor}])"
        if abs(peak[axis]) < 2 * step:
            return self._add(name, False, found, expected, f"{_AXES[axis]} did not move: is motor {motor} plugged in "
                             "and its amplifier on? (the pulse is small: a stiff or blocked body too)")
        if math.copysign(1.0, peak[axis]) != predicted:
            which = ("the front (pitch)", "the rear (yaw)")[motor]
            return self._add(name, False, found, expected, f"{which} motor is inverted: it turns the body the wrong "
                             "way (its leads, or analog out 0/1 swapped)")
        return self._add(name, True, found, expected)


def write_report(report: dict, out: Path) -> tuple[Path, Path]:
    """``report.json`` and ``report.txt`` in ``out`` (created)."""
    out.mkdir(parents=True, exist_ok=True)
    js = out / "report.json"
    js.write_text(json.dumps(report, indent=2) + "\n")
    lines = [f"Aero 2 rig check, {report['when']}: {report['result'].upper()}", ""]
    for s in report["steps"]:
        lines.append(f"[{s['result']:7s}] {s['name']}: {s['found']}")
        if s["expected"]:
            lines.append(f"          expected: {s['expected']}")
        if s["advice"]:
            lines.append(f"          {s['advice']}")
    txt = out / "report.txt"
    txt.write_text("\n".join(lines) + "\n")
    return js, txt
