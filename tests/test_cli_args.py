"""The heli command's arguments refused or taken before anything starts: bad numbers, defaults in --help,
overrides."""

from __future__ import annotations


import pytest

from conftest import heli_in_process as heli
from heli_bringup.cli import main


@pytest.mark.parametrize("argv, message", [
    (["batch", "--voltage-limit", "foo"], "voltage limit must be a number, got 'foo'"),
    (["batch", "--duration", "x"], "duration must be a number, got 'x'"),
    (["replay", "bag", "--rate", "0"], "rate must be in (0, 1000], got 0"),
])
def test_bad_numbers_are_named_as_the_user_wrote_them(argv, message, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2 and message in err and "invalid" not in err


def test_help_shows_the_defaults(capsys):
    for argv, default in ((["batch", "--help"], "(default: 30.0)"), (["run", "sim", "--help"], "(default: irlc)"),
                          (["replay", "--help"], "(default: 1.0)")):
        with pytest.raises(SystemExit):
            main(argv)
        assert default in capsys.readouterr().out, argv


@pytest.mark.parametrize("argv, message", [
    (["--set", "heli_controller.k1=abc"], "--set: heli_controller.k1 needs a list, e.g. [10.0, 10.0], got 'abc'"),
    (["--set", "heli_controller.foo=1"], "--set: heli_controller has no parameter 'foo'"),
    (["--set", "heli_quantizer.delta=2.0"], "--set: heli_quantizer.delta must be in [1e-06, 0.999], got 2.0"),
    (["--set", "heli_controller.voltage_limit=30.0"], "heli_controller.voltage_limit 30 V is above "
                                                       "heli_quantizer.limit 24 V"),
    (["--set", "heli_controler.k1=[1.0,1.0]"], "--set: unknown node 'heli_controler'"),
])
def test_overrides_are_checked_before_anything_starts(argv, message, capsys):
    code, out, err = heli(capsys, "run", "sim", "--lockstep", "--duration", "1", "--preflight", "0", *argv)
    assert code == 2 and message in err and err.count("\n") == 1, err
    assert "[heli_" not in out and "graph up" not in out  # no node was started


def test_a_params_file_with_a_misspelled_node_is_refused(tmp_path, capsys):
    f = tmp_path / "mine.yaml"
    f.write_text("heli_controler:\n  ros__parameters:\n    k1: [12.0, 12.0]\n")
    code, _, err = heli(capsys, "run", "sim", "--params", str(f), "--preflight", "0")
    assert code == 2 and f"--params {f}: no node 'heli_controler' in this graph" in err


@pytest.mark.parametrize("name, value, message", [
    ("k_1", "[10.0, 10.0]", "heli param set: heli_controller has no parameter 'k_1' (did you mean 'k1'?)"),
    ("k1", "12", "heli param set: heli_controller.k1 needs a list, e.g. [10.0, 10.0], got 12"),
    ("k1", "[nan, 10.0]", "heli_controller.k1 needs a number, got 'nan' (YAML writes not-a-number .nan and "
                          "infinity .inf)"),
    ("k1", "[.nan, 10.0]", "heli_controller.k1 must be in [0, 10000], got nan"),
])
def test_a_live_param_set_is_answered_in_the_start_time_checks_words(name, value, message, capsys):
    """``heli param set`` on a node of the graphs: the typo, the type and the NaN refused as ``--set`` refuses
    them, before any DDS (no graph runs here: a call that reached the network would fail otherwise)."""
    code, out, err = heli(capsys, "param", "set", "heli_controller", name, value, "--timeout", "0.1")
    assert code == 2 and message in err and err.count("\n") == 1, err


def test_the_start_time_checks_offer_the_close_name_too(capsys):
    code, _, err = heli(capsys, "run", "sim", "--set", "heli_quantizer.detla=0.3", "--preflight", "0")
    assert code == 2 and "has no parameter 'detla' (did you mean 'delta'?)" in err, err


def test_a_live_value_is_sent_as_the_declared_type():
    from heli_bringup.overrides import check_live

    assert check_live("heli_controller", "k1", "[12, 11]") == [12.0, 11.0]
    assert check_live("heli_quantizer", "delta", "0.3") == 0.3
    with pytest.raises(ValueError, match="armed through its lifecycle, not a parameter: heli arm"):
        check_live("heli_driver", "armed", "true")  # a parameter once: one way to arm now
    assert check_live("someone_elses_node", "k1", "12") is None  # not ours: its own services judge


def test_a_verbs_unknown_option_gets_the_verbs_usage_and_the_close_name(capsys):
    with pytest.raises(SystemExit) as e:
        main(["batch", "--controllers", "all"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "usage: heli batch" in err, err
    assert "unrecognized arguments: --controllers (did you mean --controller?) all" in err, err


def test_help_says_each_default_once_and_no_empty_ones(capsys):
    with pytest.raises(SystemExit):
        main(["report", "--help"])
    out = capsys.readouterr().out
    flat = " ".join(out.split())  # argparse wraps the help text
    assert "(default: the first BAG/report)" in flat and ") (default:" not in flat, flat
    assert "(default: None)" not in out and "(default: False)" not in out, out


def test_the_command_s_parser_imports_no_compiled_step():
    """Every ``heli`` call imports the parser of every verb: the compiled IRLC step (numba, ~1 s of a 2-4 s
    ``heli param get``) is imported by the verbs that run it, not by the parser."""
    import subprocess
    import sys

    probe = "import sys, heli_bringup.cli; print(sorted(m for m in ('numba', 'heli_control.irlc') if m in sys.modules))"
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr


def test_a_live_parameter_check_imports_only_what_it_needs():
    """``heli param set heli_controller ...`` checks the value before any DDS with the controller's spec, and
    parses with its own verb's parser only: neither the compiled step (numba) nor the other verbs' modules
    (batch's plant model, run's graphs) are imported -- each was 0.2-1.4 s of the 1 s a live call may take."""
    import subprocess
    import sys

    probe = ("import sys\nfrom heli_bringup.cli import parser\nfrom heli_bringup.overrides import check_live\n"
             "parser('param').parse_args(['param', 'get', 'heli_controller', 'k1'])\n"
             "assert check_live('heli_controller', 'lambda_a', '25') == 25.0\n"
             "assert check_live('heli_quantizer', 'delta', '0.05') == 0.05\n"  # its node's spec: no compiled rule
             "mods = ('numba', 'heli_control.irlc', 'heli_control.controller_node', 'heli_bringup.cli.verbs.batch', "
             "'heli_bringup.cli.verbs.run')\n"
             "print(sorted(m for m in mods if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr


def test_the_driver_module_s_verbs_are_the_ones_the_command_looks_up():
    from heli_bringup.cli import DRIVER_VERBS, VERB_MODULES, verb_modules
    from heli_bringup.cli.verbs import driver

    assert tuple(driver.NAMES) == DRIVER_VERBS
    assert [m.NAME for m in verb_modules() if m is not driver] == [n for n in VERB_MODULES if n != "driver"]


def test_a_refused_set_or_record_is_said_before_any_start_up_line(tmp_path, capsys):
    """The start-up lines say what will run: a run refused by its --set or --record says only why (issue 34)."""
    from heli_bringup.cli import main

    full = tmp_path / "bag"
    full.mkdir()
    (full / "x").write_text("taken")
    for argv, why in ((["--set", "heli_controller.k_1=3"], "heli_controller has no parameter 'k_1' (did you mean"),
                      (["--record", str(full)], "exists and is not empty")):
        assert main(["run", "sim", "--duration", "1", *argv]) == 2
        out, err = capsys.readouterr()
        assert why in err and "sim graph" not in out and "ROS_DOMAIN_ID" not in out, (out, err)
