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
