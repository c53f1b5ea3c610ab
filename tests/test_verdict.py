"""The verdict block and the table a person reads around batch and report numbers (issue 34)."""

import math

import pytest

from heli_bringup.tables import format_table, metric_rows
from heli_control.experiment import window_label
from heli_bringup.verdict import BANG_BANG_V, verdict_lines


def _m(controller, rms=(0.004, 0.003), held=True, margin=(0.02, 0.02), p95=(0.07, 0.09), sat=0.02):
    m = {"controller": controller, "steps": 15001, "windows": [[5.0, 30.0], [10.0, 29.998]],
         "constraint_held": held, "min_margin_pitch": margin[0], "min_margin_yaw": margin[1],
         "du_p95_pitch": p95[0], "du_p95_yaw": p95[1], "saturated_fraction": sat, "max_abs_u": 24.0}
    for tag in ("5_30", "10_29p998"):
        for i, axis in enumerate(("pitch", "yaw")):
            m[f"rms_z1_{axis}_{tag}"] = rms[i]
            m[f"max_z1_{axis}_{tag}"] = 5 * rms[i]
    return m


def _case1():
    return [_m("irlc", (0.00402, 0.00288)), _m("annc", (0.00401, 0.00289)),
            _m("rlc", (0.00728, 0.00328), held=False, margin=(-0.0194, 0.011), p95=(15.3, 24.6), sat=0.098),
            _m("pd", (0.0173, 0.0172), held=False, margin=(-0.0053, 0.0128), p95=(0.035, 0.039), sat=0.006)]


def test_the_verdict_names_the_best_the_ties_the_broken_constraints_and_the_paper():
    rows = _case1()
    text = "\n".join(verdict_lines(rows, ["IRLC", "ANNC", "RLC", "PD"], case=1))
    assert text.startswith("verdict over [10, 30] s (lower is better):")  # the last window, its end rounded
    assert "rms |z1| pitch best ANNC 0.00401 rad; IRLC tie, RLC +82 %, PD +331 %" in text
    assert "rms |z1| yaw   best IRLC 0.00288 rad; ANNC tie" in text
    assert "held by IRLC, ANNC; broken by RLC (pitch by 0.0194 rad), PD (pitch by 0.0053 rad)" in text
    assert "paper      IRLC slightly better than ANNC and RLC, |x1| < Kc = (0.368, 0.281) rad held" in text
    assert "\n             Figs. 2-3)" in text
    assert "IRLC against ANNC: rms pitch +0.2 %, yaw -0.3 %: a tie (within 1 %)" in text
    assert "IRLC against RLC: rms pitch -44.8 %, yaw -12.2 %: better" in text and "NOT reproduced" in text
    assert "RLC: bang-bang command: p95 |du| 15.3 V pitch, 24.6 V yaw per 2 ms step" in text
    assert "RLC: 9.8 % of steps at the voltage limit" in text
    assert "IRLC: bang" not in text and "PD: 0.6 %" not in text  # below the thresholds: not flagged
    assert max(len(line) for line in text.splitlines()) <= 100  # as the table: long lines wrap under their text


def test_irlc_better_on_both_axes_with_its_constraint_held_is_reproduced():
    rows = [_m("irlc", (0.003, 0.002)), _m("annc", (0.004, 0.003)), _m("rlc", (0.006, 0.004))]
    text = "\n".join(verdict_lines(rows, ["IRLC", "ANNC", "RLC"], case=2))
    assert "significantly better" in text and "-> reproduced" in text and "warnings: none" in text
    rows[0]["constraint_held"] = False
    assert "IRLC's constraint BROKEN -> NOT reproduced" in "\n".join(verdict_lines(rows, ["IRLC", "ANNC", "RLC"], 2))


def test_no_paper_line_off_the_paper_preset_or_without_a_baseline_and_notes_are_flagged():
    rows = _case1()
    assert "paper " not in "\n".join(verdict_lines(rows, ["IRLC", "ANNC", "RLC", "PD"], case=None))
    one = verdict_lines(rows[:1], ["IRLC"], case=1, notes=[["57.00 % stale commands"]])
    assert one[0].startswith("summary over") and "  rms |z1| pitch IRLC 0.00402 rad" in one
    assert not any(line.startswith("  paper") for line in one) and "  IRLC: 57.00 % stale commands" in one


def test_a_bang_bang_threshold_between_the_learning_controllers_and_rlc():
    assert 0.3 < BANG_BANG_V < 15.0  # IRLC/ANNC p95 |du| 0.07-0.3 V per step, RLC 15-25 V (case 1 batch)


def test_the_table_has_units_upper_case_heads_and_percent_at_the_limit():
    rows = _case1()
    rows[3]["controller_us_median"] = math.nan
    text = format_table(rows)
    head, rule, *body = text.splitlines()
    assert head.split() == ["metric", "unit", "IRLC", "ANNC", "RLC", "PD"]
    line = next(r for r in body if r.startswith("steps at the voltage limit"))
    assert line.split()[-5:] == ["%", "2.0", "2.0", "9.8", "0.6"]
    assert next(r for r in body if r.startswith("rms |z1| pitch [10, 30] s")).split()[6] == "rad"
    assert all(unit in {"", "rad", "V", "V/step", "1/s", "%", "us"} for _k, _l, unit, _f in metric_rows([(5.0, 30.0)]))
    assert window_label(5.0, 9.998) == "[5, 10] s" and window_label(12.5, 30.0) == "[12.5, 30] s"


def test_the_rolling_rms_covers_the_last_second_and_the_steps_since_a_change():
    from heli_control.rolling import RollingRms

    r = RollingRms(1.0)
    assert all(math.isnan(v) for v in r.rms())
    for k in range(1000):  # 2 s at 2 ms: |z1| 0.1 for the first second, then 0.01
        e = 0.1 if k < 500 else 0.01
        r.add(k * 0.002, e, -2 * e)
        if k == 499:
            r.mark()
    assert r.rms() == (pytest.approx(0.01), pytest.approx(0.02))  # the first second has left the window
    assert r.since() == (pytest.approx(0.01), pytest.approx(0.02))
    r.add(0.5, 3.0, 3.0)  # time going back (a restarted controller): starts over
    assert r.rms() == (pytest.approx(3.0), pytest.approx(3.0))
    r.add(0.502, math.nan, 1.0)  # a non-finite error is not averaged in
    assert r.rms() == (pytest.approx(3.0), pytest.approx(3.0))


def test_export_names_and_rerun_directories_a_person_can_type(tmp_path):
    from heli_bringup.bag_tools import file_name
    from heli_bringup.cli.verbs.rerun import new_dir

    assert file_name("IRLC (rec1)") == "irlc-rec1" and file_name("ANNC (run 2/a)") == "annc-run-2-a"
    base = tmp_path / "rerun-irlc"
    assert new_dir(base) == base
    base.mkdir()
    assert new_dir(base) == tmp_path / "rerun-irlc-2"
    (tmp_path / "rerun-irlc-2").mkdir()
    assert new_dir(base) == tmp_path / "rerun-irlc-3"


def test_a_recording_s_notes_name_stale_commands_resumes_and_clipped_windows(tmp_path):
    """What the report flags beside its numbers, from the bag: the plant's stale commands and the controller's
    resumes (their last /diagnostics), a window asked beyond the run, metrics cut at the shortest run's end."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message

    from heli_bag.storage import BagWriter
    from heli_bringup.bag_tools import run_notes
    from heli_msgs_py.interface import TOPICS

    def status(name, **values):
        return DiagnosticStatus(name=name, values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])

    w = BagWriter(tmp_path / "bag")
    h = w.add_topic(TOPICS["diagnostics"], "diagnostic_msgs/msg/DiagnosticArray", [])
    w.write(h, 1, 1, serialize_message(DiagnosticArray(status=[status("heli_sim", stale_fraction=0.5)])))
    w.write(h, 2, 2, serialize_message(DiagnosticArray(status=[status("heli_sim", stale_fraction=0.0555),
                                                               status("heli_controller", resumes=2)])))
    w.close()
    notes = run_notes(tmp_path / "bag", 14.0, [(5.0, 30.0)], [(5.0, 14.0)])
    assert notes == ["5.55 % stale commands (the plant held the previous command)",  # the last report's
                     "2 resume(s) after a stall (the controller's /diagnostics)",
                     "window [5, 30] s clipped to the run's end, 14.00 s"]
    assert run_notes(tmp_path / "bag", 30.0, None, [(5.0, 15.0)])[-1] == (
        "metrics up to 15.00 s, the shortest run's end (this run goes on to 30.00 s)")
