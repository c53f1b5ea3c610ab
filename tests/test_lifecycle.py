"""heli_driver as a managed node (issue 32): every lifecycle transition through the standard services, as ``ros2
lifecycle`` calls them (lifecycle_msgs ChangeState / GetState), on the emulated board, each checked on the board's
outputs (its trace: what the card was told); the events on ~/transition_event; a typo'd transition id refused
without harm; a board failure through error processing; SIGKILL while ACTIVE; an emulated run's bag and report."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

from conftest import BASE_DOMAIN, HELI, ROOT
from heli_nodekit.exit_codes import Exit
from rosutil import Lifecycle, NodeProc, RosProbe

DRIVER = "heli_driver.driver_node"
HW = ["--params-file", str(ROOT / "config" / "hardware.yaml"), "-p", "board:=emulated"]


def _trace(path) -> list[dict]:
    if not os.path.exists(path):
        return []
    lines = open(path).read().splitlines()
    return [json.loads(line) for line in lines if line.endswith("}")]  # a line being written is left out


def _wait(pred, timeout: float, what) -> None:
    end = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what() if callable(what) else what}")
        time.sleep(0.02)


def _outputs(path) -> tuple[list, list]:
    last = _trace(path)[-1]
    return last["analog"], last["digital"]


def test_every_transition_through_the_standard_services_leaves_the_board_as_it_says(tmp_path):
    from lifecycle_msgs.msg import Transition, TransitionEvent
    from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions

    trace = tmp_path / "trace.jsonl"
    n = NodeProc(DRIVER, *HW, "-p", "initial_state:=unconfigured", "-p", f"emulated_trace:={trace}",
                 domain=BASE_DOMAIN)
    probe = RosProbe("lifecycle_probe", domain=BASE_DOMAIN)
    events = []
    try:
        probe.node.create_subscription(TransitionEvent, "/heli_driver/transition_event",
                                       lambda m: events.append((m.start_state.label, m.goal_state.label)), 10)
        lc = Lifecycle(probe)
        assert lc.state() == "unconfigured"
        time.sleep(0.5)
        assert not _trace(trace), "an unconfigured driver opened the board"
        available = probe.node.create_client(GetAvailableTransitions, "/heli_driver/get_available_transitions")
        labels = {t.transition.label for t in probe.call(available, GetAvailableTransitions.Request(),
                                                         resend=2.0).available_transitions}
        assert labels == {"configure", "shutdown"}, labels

        assert lc.set("configure") == (True, "")
        _wait(lambda: any(e["event"] == "task_start" for e in _trace(trace)), 10, "the loop reading the board")
        assert _outputs(trace) == ([0.0, 0.0], [0, 0])  # INACTIVE: connected, safe
        assert lc.set("activate") == (True, "")
        _wait(lambda: _outputs(trace)[1] == [1, 1], 10, "amplifiers on")
        assert lc.set("deactivate") == (True, "")
        # the loop disarmed before the deactivate answered, in the step whose write followed: 0 V, LOW
        _wait(lambda: _outputs(trace) == ([0.0, 0.0], [0, 0]), 1, "0 V and the amplifiers off")
        assert lc.set("cleanup") == (True, "")
        _wait(lambda: _trace(trace)[-1]["event"] == "close", 5, "the board closed")
        assert _outputs(trace) == ([0.0, 0.0], [0, 0])

        # a transition id the state does not have (ros2 service call with a typo): refused, the node lives on
        change = probe.node.create_client(ChangeState, "/heli_driver/change_state")
        r = probe.call(change, ChangeState.Request(transition=Transition(id=Transition.TRANSITION_ACTIVATE)))
        assert not r.success and lc.state() == "unconfigured"

        assert lc.set("configure") == (True, "")  # the board opens again
        assert [e["event"] for e in _trace(trace)].count("open") == 2
        assert lc.set("activate") == (True, "")
        _wait(lambda: _outputs(trace)[1] == [1, 1], 10, "amplifiers on again")
        assert lc.set("shutdown") == (True, "")  # from ACTIVE: 0 V, amplifiers off, closed, the process ends
        assert n.proc.wait(30) == 0, n.output()[-2000:]
        assert _trace(trace)[-1]["event"] == "close" and _outputs(trace) == ([0.0, 0.0], [0, 0])
        time.sleep(0.3)
    finally:
        probe.close()
        n.stop()
    primary = [goal for _start, goal in events if goal in ("unconfigured", "inactive", "active", "finalized")]
    assert primary == ["inactive", "active", "inactive", "unconfigured", "inactive", "active", "finalized"], events
    assert "change_state refused: transition 3 from unconfigured" in n.output()


def test_a_board_failure_goes_through_error_processing_to_unconfigured_and_ends_the_driver(tmp_path):
    """The emulated board's read fails while ACTIVE: the loop puts the outputs off and ends, the lifecycle goes
    active -> deactivating -> errorprocessing -> unconfigured (the board closed), and the process ends with
    Exit.BOARD, as a board failure always did."""
    from lifecycle_msgs.msg import TransitionEvent

    trace = tmp_path / "trace.jsonl"
    n = NodeProc(DRIVER, *HW, "-p", "initial_state:=active", "-p", "emulated_fault:=failing_reads", "-p",
                 "emulated_fault_after:=1.0", "-p", f"emulated_trace:={trace}", domain=BASE_DOMAIN)
    probe = RosProbe("lifecycle_probe", domain=BASE_DOMAIN)
    events = []
    try:
        probe.node.create_subscription(TransitionEvent, "/heli_driver/transition_event",
                                       lambda m: events.append((m.start_state.label, m.goal_state.label)), 10)
        code = n.proc.wait(60)
        time.sleep(0.3)
    finally:
        probe.close()
        n.stop()
    assert code == Exit.BOARD, n.output()[-2000:]
    assert ("deactivating", "errorprocessing") in events and ("errorprocessing", "unconfigured") in events, events
    assert _trace(trace)[-1]["event"] == "close" and _outputs(trace) == ([0.0, 0.0], [0, 0])
    assert "error processing: the board closed" in n.output()


def test_sigkill_while_active_leaves_the_card_its_watchdog_to_zero_volts(tmp_path):
    """SIGKILL gives the driver no way out: the card's HIL watchdog is what puts 0 V out and the amplifiers off,
    ``hil_watchdog_timeout`` (0.1 s) after the last reload, as test_driver's hung board shows it expiring.  The
    emulated card dies with the process, so what this checks is what the card was left with: a watchdog started
    with that timeout when the amplifiers went on, expiry states 0 V and LOW, never stopped, and reloaded (with
    every write) up to the kill -- so the outputs go off at most 0.1 s and a period after it."""
    trace = tmp_path / "trace.jsonl"
    n = NodeProc(DRIVER, *HW, "-p", f"emulated_trace:={trace}", domain=BASE_DOMAIN)
    probe = RosProbe("lifecycle_probe", domain=BASE_DOMAIN)
    try:
        lc = Lifecycle(probe)
        assert lc.set("activate") == (True, "")
        _wait(lambda: _outputs(trace)[1] == [1, 1], 10, "amplifiers on")
        time.sleep(0.5)
        killed = time.monotonic_ns()
        os.kill(n.proc.pid, signal.SIGKILL)
        n.proc.wait(10)
    finally:
        probe.close()
        n.stop()
    events = _trace(trace)
    start = [e for e in events if e["event"] == "watchdog_start"]
    assert len(start) == 1 and start[0]["timeout_s"] == 0.1, start
    assert start[0]["expiry_analog"] == [0.0, 0.0] and start[0]["expiry_digital"] == [0, 0], start
    assert not any(e["event"] in ("close", "watchdog_expired") for e in events)  # killed: no way out of its own
    last_write = max(e["t_ns"] for e in events if e["event"] == "write_analog")
    print(f"SIGKILL while active: the last write (a watchdog reload) {(killed - last_write) * 1e-6:.1f} ms before it")
    assert killed - last_write < 100_000_000, "the watchdog was not being reloaded up to the kill"


def test_an_emulated_runs_bag_holds_the_transitions_and_the_report_says_when_it_was_armed(tmp_path):
    env = {**os.environ, "ROS_DOMAIN_ID": str(BASE_DOMAIN + 3)}
    r = subprocess.run([*HELI, "run", "hardware", "--emulated", "--duration", "3", "--record", str(tmp_path / "bag"),
                        "--set", "heli_driver.pitch_limit=1.2", "--set", "heli_driver.yaw_limit=3.2"],
                       env=env, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "heli: driver armed (active)" in r.stdout
    from heli_bringup.from_messages import lifecycle_events

    said = [what for _t, what in lifecycle_events(tmp_path / "bag")]
    assert said == ["configured", "armed", "disarmed", "shut down"], said  # disarmed: the armed time ran out
    rep = subprocess.run([*HELI, "report", str(tmp_path / "bag"), "--out", str(tmp_path / "report")],
                         env=env, capture_output=True, text=True, timeout=240)
    assert rep.returncode == 0, rep.stdout[-3000:] + rep.stderr[-3000:]
    text = " ".join(rep.stdout.split())  # the warnings are wrapped to 100 columns
    line = text[text.index("the driver configured at t ="):][:200]
    assert "armed at t = " in line and "disarmed at t = " in line and "shut down at t = " in line, line
    armed = float(line.split("armed at t = ")[1].split(" s")[0])
    assert -1.0 < armed <= 0.05, line  # the first measurement follows the arming (t = 0: the first measurement)
