"""The front door: ``heli demo`` end to end from a fresh directory, every command the README and the docs pages
show accepted by the parser, every verb's --help."""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import subprocess
from pathlib import Path

import pytest

from conftest import ROOT
from doc_commands import commands, expand
from heli_bringup.cli import main, parser

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _verbs(ap: argparse.ArgumentParser, path=()) -> list[tuple[str, ...]]:
    """Every verb path of the parser: ("demo",), ("run",), ("run", "sim"), ..."""
    out = []
    for action in ap._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out.append((*path, name))
                out += _verbs(sub, (*path, name))
    return out


def test_the_demo_is_a_run_command_line_the_parser_takes():
    """The demo is ``heli run ...`` through the same parser: an option added to ``run`` cannot break it."""
    from heli_bringup.cli.verbs import demo, run

    args = parser().parse_args(list(demo.DEMO_ARGV))
    assert args.func is run.main and args.target == "sim" and args.lockstep and args.report
    assert (args.case, args.controller, args.duration) == (2, "irlc", 30.0)


def _values(tmp: Path) -> dict[str, str]:
    """What each placeholder the pages use stands for (a real temporary path for a file or directory)."""
    sweep = tmp / "sweep.yaml"
    sweep.write_text("axes: {uncertainty: [-0.3, 0.3]}\ncontrollers: [pd]\n")
    bag = tmp / "bag"
    bag.mkdir(exist_ok=True)
    preset = tmp / "rig.yaml"
    preset.write_text((ROOT / "config" / "presets" / "aero2.yaml").read_text())
    return {"PRESET.yaml": str(preset), "my_rig.yaml": str(preset),
        "DIR": str(tmp / "dir"), "BAG": str(bag), "HW_BAG": str(bag), "SIM_BAG": str(bag), "FILE": str(tmp / "f.json"),
        "SWEEP.yaml": str(sweep), "S": "5", "N": "2", "R": "2.0", "T": "/heli/joint_states", "C": "pd",
        "A:B": "5:10", "PORT": "8766", "NODE": "heli_controller", "NAME": "k1", "VALUE": "[12.0,12.0]",
        "PARAM=VALUE": "k1=[12.0,12.0]", "V": "6.0", "MINUTES": "1", "X": "uncertainty", "Y": "disturbance_amplitude",
        "HOST": "10.0.0.2", "ADDR": "0.0.0.0", "HOST[,HOST]": "10.0.0.2,10.0.0.3",
        "NODE[,NODE]": "heli_controller,heli_quantizer",
    }


def _accepted(argv: list[str]) -> str | None:
    """None if the parser takes ``argv`` (parse only: nothing runs), else its error message."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            parser().parse_args(argv)
    except SystemExit as e:
        return None if e.code == 0 else err.getvalue().strip().splitlines()[-1]
    return None


def test_every_command_the_pages_show_is_accepted_by_the_parser(tmp_path):
    """Each ``heli ...`` line of README.md and docs/*.md, each synopsis expanded (optional parts out, then in with
    each alternative): the parser takes it.  An inline mention of a verb alone (`heli param`) names a verb."""
    verbs = set(_verbs(parser()))
    values = _values(tmp_path)
    refused, checked, lists, blocks = [], 0, 0, 0
    for page in PAGES:
        for cmd in commands(page):
            argvs = expand(cmd, values)
            if all(not argv for argv in argvs):
                continue  # `heli ...`: the command itself, no verb
            checked += 1
            blocks += not cmd.inline
            for argv in argvs:
                lists += 1
                if cmd.inline and tuple(argv) in verbs:
                    continue  # a verb named in the text
                why = _accepted(argv)
                if why:
                    refused.append(f"{cmd.where()}\n    heli {' '.join(argv)}\n    {why}")
    print(f"\n[front door] {checked} command lines checked ({blocks} in code blocks, {checked - blocks} inline; "
          f"{lists} argument lists) from {', '.join(p.name for p in PAGES)}")
    assert checked >= 50  # the README shows this many; a page parser that finds none fails here
    assert not refused, "the parser refuses commands the pages show:\n" + "\n".join(refused)


def test_the_page_reader_finds_a_refused_command(tmp_path):
    """The check can fail: a page with a misspelled option is refused, naming the line."""
    page = tmp_path / "page.md"
    page.write_text("Run\n\n```sh\nscripts/heli run sim [--lockstep] --durration 5\n```\n")
    (cmd,) = commands(page)
    assert cmd.line == 4
    argvs = expand(cmd, _values(tmp_path))
    assert argvs == [["run", "sim", "--durration", "5"], ["run", "sim", "--lockstep", "--durration", "5"]]
    assert all("unrecognized arguments: --durration" in _accepted(a) for a in argvs)


@pytest.mark.parametrize("path", [" ".join(v) for v in _verbs(parser())])
def test_every_verb_has_help(path, capsys):
    with pytest.raises(SystemExit) as e:
        main([*path.split(), "--help"])
    assert e.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: heli {path}")


# -- the bootstrap: a venv that cannot see the SDK installed after it was made ---------------------------------
_FAKE_PYTHON = r'''#!/usr/bin/env bash
# A stand-in for the system python: the SDK "installed" (import quanser.hardware works), no ROS sourced.
case "$*" in
  *"# heli probe"*) echo "1 0 1 Python 3.11.0" ;;  # new enough, no rclpy, quanser.hardware importable
  "-V") echo "Python 3.11.0" ;;
  "-m venv --system-site-packages "*)
      d="${@: -1}"; mkdir -p "$d/bin"; printf '#!/usr/bin/env bash\nexit 0\n' > "$d/bin/python"
      chmod +x "$d/bin/python"; echo "include-system-site-packages = true" > "$d/pyvenv.cfg" ;;
  "-m venv "*)
      d="${@: -1}"; mkdir -p "$d/bin"; printf '#!/usr/bin/env bash\nexit 0\n' > "$d/bin/python"
      chmod +x "$d/bin/python"; echo "include-system-site-packages = false" > "$d/pyvenv.cfg" ;;
  *) exit 0 ;;
esac
'''


def _bootstrap(tmp_path, **env):
    fake = tmp_path / "python3"
    fake.write_text(_FAKE_PYTHON)
    fake.chmod(0o755)
    run_env = {**os.environ, "PYTHON": str(fake), "HELI_VENV": str(tmp_path / "venv"), **env}
    run_env.pop("ROS_DISTRO", None)
    return subprocess.run(["bash", "-c", f"source {ROOT / 'scripts' / 'bootstrap.sh'}"], env=run_env,
                          capture_output=True, text=True, timeout=60)


def test_the_bootstrap_says_how_to_recreate_a_venv_that_cannot_see_the_sdk(tmp_path):
    venv = tmp_path / "venv"
    (venv / "bin").mkdir(parents=True)
    (venv / "bin" / "python").write_text("#!/usr/bin/env bash\nexit 0\n")
    (venv / "bin" / "python").chmod(0o755)
    (venv / "pyvenv.cfg").write_text("include-system-site-packages = false\n")  # made before the SDK came
    r = _bootstrap(tmp_path)
    assert r.returncode == 0, r.stderr
    assert "cannot see Quanser's HIL SDK (quanser.hardware)" in r.stderr and "HELI_RECREATE=1" in r.stderr, r.stderr
    r = _bootstrap(tmp_path, HELI_RECREATE="1")
    assert r.returncode == 0 and "recreating" in r.stderr, r.stderr
    assert "include-system-site-packages = true" in (venv / "pyvenv.cfg").read_text()
    r = _bootstrap(tmp_path)  # now it sees it: nothing to say
    assert "cannot see" not in r.stderr, r.stderr
