"""The rig check on the emulated Aero 2, a scripted person's hands: a correct rig passes, each miswired rig fails
at the step that can see it, naming the fault; the report names every step; the motors turn only on confirmation."""

from __future__ import annotations

import json

import pytest

from heli_driver.emulated_hil import EmulatedAero2Board
from heli_driver.rig_check import PULSE_V, SCHEMA, STEPS, RigCheck, ScriptedPerson, write_report

pytestmark = pytest.mark.usefixtures("fresh_emulated_boards")


#: The HIL watchdog's timeout in these tests: a loaded test machine can hold the check's thread past the rig's
#: 0.1 s (an expiry is then the check's correct answer, but not what these tests are about).
RELAXED = 1.0


def _check(wiring="correct", answers=True, **kw):
    board = EmulatedAero2Board(watchdog_timeout=RELAXED, wiring=wiring, disturbance_amplitude=0.0,
                               record_calls=True, **kw)
    person = ScriptedPerson(board.card, answers=answers)
    return RigCheck(board, person).run(), board, person


def _by_result(report, result):
    return [s["name"] for s in report["steps"] if s["result"] == result]


def test_a_correctly_wired_rig_passes_every_step_and_the_report_names_them(tmp_path):
    report, board, person = _check()
    assert report["schema"] == SCHEMA and report["result"] == "pass", report
    assert [s["name"] for s in report["steps"]] == list(STEPS) and _by_result(report, "pass") == list(STEPS)
    assert not board.is_open and board.card.digital_out.tolist() == [0, 0] and board.card.analog_out.tolist() == [0, 0]
    # the pulses: at most PULSE_V, on one motor at a time
    volts = [a["values"] for n, a in board.card.calls if n == "write_analog"]
    assert max(max(abs(v) for v in vs) for vs in volts) == PULSE_V
    assert not any(vs[0] and vs[1] for vs in volts)
    js, txt = write_report(report, tmp_path / "rig")
    assert json.loads(js.read_text())["steps"][3]["name"] == "pitch by hand"
    text = txt.read_text()
    assert text.startswith("Aero 2 rig check") and all(f"] {name}:" in text for name in STEPS)


@pytest.mark.parametrize("wiring, step, says", [
    ("swapped_encoders", "pitch by hand", "the pitch and yaw encoder cables are swapped"),
    ("inverted_pitch_motor", "front rotor pulse", "the front (pitch) motor is inverted"),
    ("inverted_yaw_encoder", "yaw by hand", "the yaw encoder counts backwards"),
])
def test_a_miswired_rig_fails_naming_the_fault(wiring, step, says):
    report, board, _person = _check(wiring)
    assert report["result"] == "fail"
    assert [s["name"] for s in report["steps"]] == list(STEPS)
    (failed,) = [s for s in report["steps"] if s["result"] == "fail"]
    assert failed["name"] == step and says in failed["advice"], failed
    after = list(STEPS)[list(STEPS).index(step) + 1:]
    assert _by_result(report, "skipped") == after  # nothing after a failure, the motors least of all
    assert not board.is_open and board.card.digital_out.tolist() == [0, 0]


def test_the_rotors_turn_only_on_confirmation():
    report, board, person = _check(answers=False)
    assert report["result"] == "fail"  # the LED question is answered "no" too: nothing after it runs
    report, board, person = _check(answers=True, led_expiry_refused=True)
    assert report["result"] == "pass" and "LED" in report["steps"][0]["found"]

    class Declines(ScriptedPerson):
        def confirm(self, question):
            return "rotor" not in question

    board = EmulatedAero2Board(watchdog_timeout=RELAXED, disturbance_amplitude=0.0, record_calls=True)
    report = RigCheck(board, Declines(board.card)).run()
    assert report["result"] == "incomplete"
    assert _by_result(report, "skipped") == ["front rotor pulse", "rear rotor pulse"]
    volts = [a["values"] for n, a in board.card.calls if n == "write_analog"]
    assert volts and all(v == [0.0, 0.0] for v in volts)


def test_a_board_that_cannot_open_fails_the_first_step_and_names_the_rest():
    board = EmulatedAero2Board("3")
    report = RigCheck(board, ScriptedPerson(board.card)).run()
    assert [s["name"] for s in report["steps"]] == list(STEPS)
    assert report["steps"][0]["result"] == "fail" and "-108" in report["steps"][0]["found"]
    assert _by_result(report, "skipped") == list(STEPS)[1:]


def test_heli_rig_check_emulated_writes_the_dated_report(tmp_path, capsys):
    from heli_bringup.cli import main

    assert main(["rig", "check", "--emulated", "--wiring", "inverted_yaw_encoder", "--out", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "rig check FAIL" in out and "yaw encoder counts backwards" in out
    doc = json.loads((tmp_path / "report.json").read_text())
    assert doc["result"] == "fail" and doc["when"][:4].isdigit() and (tmp_path / "report.txt").is_file()
    assert [s["name"] for s in doc["steps"]] == list(STEPS)


def test_the_console_person_asks_and_shows_the_angles_on_one_line():
    from heli_driver.rig_check import ConsolePerson

    lines, asked = [], []
    p = ConsolePerson(ask=lambda q: asked.append(q) or "y", out=lambda *a, **k: lines.append((a, k)), live=True)
    p.show("pitch +0.100 rad")
    p.show("pitch +0.200 rad")
    assert p.confirm("Go on?") and asked == ["Go on? [y/N] "]
    assert lines[0][0][0].startswith("\r") and lines[0][1]["end"] == "" and lines[2][0] == ("",)
    assert not ConsolePerson(ask=lambda q: "", out=lambda *a, **k: None).confirm("Go on?")  # the default is no
