"""docs/aero2.md's first-run checklist is a test: its commands, as written, in order, against the emulated board.

What a rehearsal adds, and nothing else: ``--emulated`` for the rig check and the run, and for the run a hand on the
body (``heli_driver.emulated_hand``: nose up and yaw turned while disarmed, then level and let go) and no
disturbance (a person watches a held body, not the paper's disturbance).  Checked: every command succeeds, the
encoder signs read while disarmed, the first arming at the checklist's voltage and the small reference do not trip.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import time

from conftest import BASE_DOMAIN, HELI, ROOT
from doc_commands import _strip_comment

#: The hand while disarmed (s from the board's open, which zeroes the encoders with the body level): from 1 s nose
#: up 0.2 rad and yaw 0.3 rad; level and let go at HAND_END.
HAND, HAND_END = (0.2, 0.3), 20.0
REHEARSAL = {
    ("rig", "check"): ["--emulated"],
    ("run", "hardware"): ["--emulated", "--set", "heli_driver.emulated_disturbance=0.0",
                          f"heli_driver.emulated_hand=1={HAND[0]},{HAND[1]};{HAND_END}=0,0;{HAND_END + 0.5}=release"],
}


def checklist() -> list[list[str]]:
    """The argument lists of docs/aero2.md's "First-run checklist" code block, in order."""
    text = (ROOT / "docs" / "aero2.md").read_text()
    section = text[text.index("### First-run checklist"):]
    block = section[section.index("```sh") + 5:]
    block = block[:block.index("```")]
    return [shlex.split(_strip_comment(line))[1:] for line in block.splitlines()
            if line.strip().startswith("scripts/heli")]


def _values(status: str) -> dict[str, str]:
    """``heli status``'s driver lines as {key: value}."""
    lines = status[status.index("heli_driver"):].splitlines()[1:]
    block = []
    for line in lines:
        if not line.startswith(" "):
            break  # the next node
        block.append(line)
    return dict(re.findall(r"^\s+(\w+)\s+(\S+)", "\n".join(block), re.M))


def _with_driver(status, tries: int = 5) -> str:
    """``heli status`` (``(exit code, output)``) until it shows the driver: a person runs it again when, right after
    "graph up" or on a loaded machine, the driver's report (or any) takes longer than the command listens."""
    out = ""
    for _ in range(tries):
        code, out = status()
        if code == 0 and "heli_driver" in out:
            return out
    raise AssertionError(f"heli status never showed the driver:\n{out}")


def test_the_first_run_checklist_works_as_written_on_the_emulated_board(tmp_path):
    steps = checklist()
    assert [s[:2] for s in steps] == [["rig", "check"], ["run", "hardware"], ["status"], ["status", "--watch"],
                                      ["limit", "6"], ["arm"], ["param", "set"], ["disarm"]], steps
    env = dict(os.environ, ROS_DOMAIN_ID=str(BASE_DOMAIN + 2))

    def heli(argv, timeout=120, any_code=False):
        r = subprocess.run(HELI + argv + REHEARSAL.get(tuple(argv[:2]), []), cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=timeout)
        if any_code:
            return r.returncode, r.stdout + r.stderr
        assert r.returncode == 0, f"heli {' '.join(argv)}: exit {r.returncode}\n{r.stdout}\n{r.stderr}"
        return r.stdout

    rig, run, status, watch, limit, arm, ramp, disarm = steps
    assert "rig check PASS" in heli(rig)
    assert list((tmp_path / "runs").glob("rig-check-*/report.json"))
    graph = subprocess.Popen(HELI + run + REHEARSAL[("run", "hardware")], cwd=tmp_path, env=env, text=True,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    lines: list[str] = []
    try:
        import threading

        threading.Thread(target=lambda: lines.extend(iter(graph.stdout.readline, "")), daemon=True).start()
        end = time.monotonic() + 120
        while not any("graph up" in ln for ln in lines):
            assert graph.poll() is None and time.monotonic() < end, "".join(lines)
            time.sleep(0.1)
        up = time.monotonic()  # the board opened before this: the hand's times count from earlier

        first = _values(_with_driver(lambda: heli(status, any_code=True)))
        assert (first["board"], first["hil_watchdog"], first["armed"]) == ("open", "on", "False"), first

        # 4: the body moved by hand while disarmed: the signs read on the rig topic's values, through status
        w = subprocess.Popen(HELI + watch, cwd=tmp_path, env=env, text=True, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE)
        seen = ""
        try:
            out_end = time.monotonic() + 60
            while time.monotonic() < out_end:
                line = w.stdout.readline()
                seen += line
                if line.strip().startswith("yaw_rad") and "pitch_rad" in seen:
                    v = _values(seen[seen.rindex("heli_driver"):])
                    if abs(float(v["pitch_rad"]) - HAND[0]) < 0.005 and abs(float(v["yaw_rad"]) - HAND[1]) < 0.005:
                        break
            else:
                raise AssertionError(f"the hand's attitude never showed while disarmed:\n{seen}")
            assert v["armed"] == "False"
        finally:
            w.send_signal(signal.SIGINT)
            assert w.wait(timeout=30) == 0, w.stderr.read()

        time.sleep(max(0.0, up + HAND_END + 1.5 - time.monotonic()))  # the body level and let go
        heli(limit)
        assert "armed" in heli(arm)
        time.sleep(5.0)
        held = _values(_with_driver(lambda: heli(status, any_code=True)))
        assert (held["armed"], held["trip"], held["voltage_limit_V"]) == ("True", "-", "6"), held
        heli(ramp)
        time.sleep(5.0)
        ramped = _values(_with_driver(lambda: heli(status, any_code=True)))
        assert (ramped["armed"], ramped["trip"]) == ("True", "-"), ramped
        heli(disarm)
    finally:
        if graph.poll() is None:
            os.killpg(graph.pid, signal.SIGINT)  # 8: Ctrl-C in terminal 1
        code = graph.wait(timeout=60)
    out = "".join(lines)
    assert code == 130 and "tripped" not in out, out
    assert (tmp_path / "runs" / "first" / "metadata.yaml").is_file(), out
