"""heli_driver on the emulated Aero 2, as real processes: the hardware graph, SIGKILL/SIGTERM, arming,
trips, board failures.  The emulated board traces every output change (CLOCK_MONOTONIC ns) to a file,
which is how these tests see the outputs from outside the driver's process."""

import json
import os
import re
import signal
import subprocess
import sys
import time

from conftest import BASE_DOMAIN, HELI, ROOT
from heli_nodekit.exit_codes import Exit
from rosutil import Graph, Lifecycle, NodeProc, Proc, RosProbe

DRIVER = "heli_driver.driver_node"
HW = ["--params-file", str(ROOT / "config" / "hardware.yaml"), "-p", "board:=emulated"]


def _trace(path, retries: int = 3) -> list[dict]:
    """The emulated board's trace so far.  The driver appends to it while we read: a line caught half
    written is read again (a file that stays broken still raises)."""
    if not os.path.exists(path):
        return []
    with open(path) as f:
        try:
            return [json.loads(line) for line in f if line.endswith("\n")]
        except json.JSONDecodeError:
            if not retries:
                raise
    time.sleep(0.05)
    return _trace(path, retries - 1)


def _wait(pred, timeout, what, period: float = 0.02):
    """Wait for ``pred()``, asking every ``period`` s; ``what`` (text, or a callable giving it at the time
    out) names it."""
    end = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what() if callable(what) else what}")
        time.sleep(period)


def _child(graph, module) -> int:
    pids = [pid for pid in graph.children() if module in open(f"/proc/{pid}/cmdline").read()]
    assert len(pids) == 1, pids
    return pids[0]


def test_emulated_hardware_graph_tracks_the_reference_and_records(tmp_path):
    from heli_bag.counts import counts_of_bag
    from heli_bringup.bag_tools import report
    from heli_control.experiment import window_tag

    bag = tmp_path / "bag"
    # composed: the separate hardware graph's stale fraction varies from 5 to 97 % from run to run on this
    # 2-core machine (issue 14), and at the top of that range the emulated body trips
    p = subprocess.run([*HELI, "run", "hardware", "--emulated", "--composed",
                        "--duration", "12", "--record", str(bag)], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, ROS_DOMAIN_ID=str(BASE_DOMAIN + 2)))
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    r = report([bag], tmp_path / "report")
    m, steps = r.metrics[0], r.steps[0]
    assert not r.gaps, r.gaps  # every armed step has every loop message
    # 12 s armed at 500 Hz: every sample a step, or passed over by a loop that was behind (then the newest
    # sample is the one answered; the report has those as steps never published); the last answers may be
    # cut off when the graph stops
    skipped = int(_last_status(bag, "heli_driver")["skipped"])
    assert 5900 <= steps + skipped <= 6000, (steps, skipped)
    assert skipped == 0 or any("never published" in line for line in r.incomplete.get(str(bag), [])), r.incomplete
    assert m["constraint_held"], m
    # after the 2 s ramp-in and the first learning transient; batch (aero2, 18 V) gives 0.00092 / 0.00080
    assert m["windows"][0][0] == 5.0 and m["windows"][0][1] > 11.9, m["windows"]
    tag = window_tag(*m["windows"][0])
    assert m[f"rms_z1_pitch_{tag}"] < 0.005 and m[f"rms_z1_yaw_{tag}"] < 0.005, m
    assert m["max_abs_u"] <= 18.0 + 1e-9
    counts = counts_of_bag(bag)
    assert all(sent == got for sent, got in counts.values()), counts
    assert "/diagnostics heli_driver" in counts


def _last_status(bag, node: str) -> dict[str, str]:
    """The last /diagnostics status of ``node`` recorded in ``bag``."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from heli_bag.storage import iter_messages
    from heli_msgs_py.interface import TOPICS

    last = {}
    for _t, _l, _p, data in iter_messages(bag, [TOPICS["diagnostics"]]):
        for st in deserialize_message(data, DiagnosticArray).status:
            if st.name == node:
                last = {kv.key: kv.value for kv in st.values}
    return last


def _emulated_graph(trace, *sets: str) -> Graph:
    """The emulated hardware graph in separate processes (60 s), tracing the board's outputs to ``trace``.  The
    attitude trips at their widest: these tests are about the watchdogs and exits, and on a loaded machine late
    commands can swing the emulated body past the default 0.5 rad (a trip would end the run before the test's
    event)."""
    return Graph("--emulated", "--separate", "--duration", "60", "--set", f"heli_driver.emulated_trace={trace}",
                 "heli_driver.pitch_limit=1.2", "heli_driver.yaw_limit=3.2", *sets, target="hardware",
                 domain=BASE_DOMAIN + 2)


def test_sigkill_of_the_controller_gives_zero_volts_within_timeout_plus_a_period(tmp_path):
    """brake_time 0 (stop category 0), so that 0 V marks the watchdog's onset in the trace (with the controlled
    stop the brake's volts follow instead: test_composed_hardware_a_silent_controller_meets_the_controlled_stop)."""
    trace = tmp_path / "trace.jsonl"
    g = _emulated_graph(trace, "heli_driver.brake_time=0.0")
    try:
        g.wait_for("heli: graph up", timeout=60)
        _wait(lambda: sum(e["event"] == "write_analog" and e["analog"] != [0.0, 0.0] for e in _trace(trace)) > 1500,
              30, lambda: "3 s of commands\n" + g.output()[-3000:])  # tracking, with non-zero voltages
        ctrl = _child(g, "controller_node")
        killed = time.monotonic_ns()
        os.kill(ctrl, signal.SIGKILL)
        time.sleep(0.5)
        trace_all = _trace(trace)
    finally:
        g.stop()
    # counted in board samples (2 ms each) on the board's own clock, so a loaded machine cannot move it:
    # the board had produced sample k_kill when the controller died; no answer can be for a later one, and
    # none is applied once it is more than command_timeout (20 ms = 10 samples) old: sample k_kill + 11 at the
    # latest gets 0 V ("sample" counts samples read, so that write says k_kill + 12)
    start = next(e for e in trace_all if e["event"] == "task_start")["board_ns"]
    k_kill = (killed - start) // 2_000_000
    writes = [e for e in trace_all if e["event"] == "write_analog"]
    zero_from = next(i for i, e in enumerate(writes) if e["sample"] > 0
                     and all(x["analog"] == [0.0, 0.0] for x in writes[i:]))
    samples = writes[zero_from]["sample"] - k_kill
    latency = (writes[zero_from]["t_ns"] - killed) * 1e-9
    print(f"SIGKILL -> 0 V: from board sample {writes[zero_from]['sample']}, {samples} samples after the kill's "
          f"(wall time {latency * 1e3:.1f} ms)")
    assert samples <= 12, f"{samples} samples ({latency * 1e3:.1f} ms of wall time)"
    assert "node heli_controller exited with code -9" in g.output()


def test_sigterm_writes_zero_volts_amplifiers_off_led_red_and_closes(tmp_path):
    trace = tmp_path / "trace.jsonl"
    g = _emulated_graph(trace)
    try:
        g.wait_for("heli: graph up", timeout=60)
        _wait(lambda: any(e["digital"] == [1, 1] and e["analog"] != [0.0, 0.0] for e in _trace(trace)), 30,
              "amplifiers on and voltage out")
        drv = _child(g, "driver_node")
        os.kill(drv, signal.SIGTERM)
        _wait(lambda: not os.path.exists(f"/proc/{drv}") or "zombie" in open(f"/proc/{drv}/status").read().lower()
              or any(e["event"] == "close" for e in _trace(trace)), 20, "the driver to close the board")
        code = g.proc.wait(30)  # the plant ended: the orchestrator stops the rest and ends the run
    finally:
        g.stop()
    events = _trace(trace)
    assert events[-1]["event"] == "close"
    last_writes = {e["event"]: e for e in events[-6:]}
    assert last_writes["write_analog"]["analog"] == [0.0, 0.0]
    assert last_writes["write_digital"]["digital"] == [0, 0]
    assert last_writes["write_other"]["led"] == [1.0, 0.0, 0.0]
    assert code == 0, g.output()[-2000:]  # the plant ended cleanly: the orchestrator ends the run normally


def test_board_open_failure_is_a_clear_error_and_nonzero_exit():
    n = NodeProc(DRIVER, *HW, "-p", "board_identifier:='4'", domain=BASE_DOMAIN)
    code = n.proc.wait(60)
    n._t.join(5)
    out = n.output()
    assert code == 2, out
    assert "cannot start the Aero 2 board" in out and "HIL error -108" in out and "Traceback" not in out


def test_bad_start_up_parameter_is_refused_with_a_reason():
    n = NodeProc(DRIVER, *HW, "-p", "voltage_limit:=30.0", domain=BASE_DOMAIN)
    code = n.proc.wait(60)
    n._t.join(5)
    assert code == 2 and "voltage_limit" in n.output() and "Traceback" not in n.output(), n.output()


def test_real_board_without_the_sdk_exits_with_install_instructions():
    n = NodeProc(DRIVER, "--params-file", str(ROOT / "config" / "hardware.yaml"), domain=BASE_DOMAIN)
    code = n.proc.wait(60)
    n._t.join(5)
    assert code == 2 and "quanser-sdk" in n.output() and "Traceback" not in n.output()


def test_hung_board_lets_the_hil_watchdog_turn_outputs_off(tmp_path):
    trace = tmp_path / "trace.jsonl"
    n = NodeProc(DRIVER, *HW, "-p", "initial_state:=active", "-p", "emulated_fault:=hung_board", "-p",
                 "emulated_fault_after:=2.0", "-p", f"emulated_trace:={trace}", domain=BASE_DOMAIN)
    try:
        code = n.proc.wait(60)
    finally:
        n.stop()
    n._t.join(5)
    events = _trace(trace)
    expired = [e for e in events if e["event"] == "watchdog_expired"]
    assert len(expired) == 1, events[-5:]
    e = expired[0]
    assert e["analog"] == [0.0, 0.0] and e["digital"] == [0, 0] and e["led"] == [0.0, 0.0, 1.0]
    # on the emulated board's own clock (load cannot move it): the expiry comes exactly hil_watchdog_timeout
    # after the driver's last reload, which followed its last write
    last_write = max(x["board_ns"] for x in events if x["event"] == "write_analog" and x["board_ns"] < e["board_ns"])
    gap = (e["board_ns"] - e["reloaded_ns"]) * 1e-9
    late = (e["t_ns"] - e["board_ns"]) * 1e-9
    print(f"hung board: HIL watchdog expired {gap * 1e3:.1f} ms after the last reload, "
          f"{(e['board_ns'] - last_write) * 1e-6:.1f} ms after the last write (emulation {late * 1e3:.1f} ms behind)")
    assert abs(gap - 0.1) < 1e-6, f"expired {gap * 1e3:.3f} ms after the last reload (timeout 100 ms)"
    assert e["reloaded_ns"] >= last_write  # the reload came with (after) the last write
    assert code == Exit.BOARD and "the board stopped answering" in n.output()


def test_arm_disarm_trip_latch_reset_through_services(tmp_path):
    """Arming is the lifecycle's activate, disarming its deactivate (lifecycle_msgs ChangeState, as ``ros2
    lifecycle set`` calls it): a trip takes an ACTIVE driver to INACTIVE by itself, and activate is refused
    (the reason in its log) until ~/reset."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from std_srvs.srv import Trigger

    from heli_msgs_py.interface import CONTROL_QOS, QUANTIZED, TOPICS, read_joint_state

    trace = tmp_path / "trace.jsonl"
    n = NodeProc(DRIVER, *HW, "-p", "pitch_limit:=0.03", "-p", f"emulated_trace:={trace}", domain=BASE_DOMAIN)
    probe = RosProbe("heli_quantizer", domain=BASE_DOMAIN)  # the stand-in quantizer: the publisher the driver expects
    try:
        out = QUANTIZED.make()
        pub = probe.node.create_publisher(Float64MultiArray, TOPICS["voltage_quantized"], CONTROL_QOS)
        got = []

        def answer(msg):  # a stand-in controller: 8 V on the pitch rotor, answering each measurement
            ns, pos, _vel = read_joint_state(msg)
            got.append(pos[0])
            pub.publish(QUANTIZED.fill(out, [8.0, 0.0], ns))

        probe.node.create_subscription(JointState, TOPICS["joint_states"], answer, CONTROL_QOS)
        lifecycle = Lifecycle(probe)
        reset = probe.node.create_client(Trigger, "/heli_driver/reset")
        setp = probe.node.create_client(SetParameters, "/heli_driver/set_parameters")
        _wait(lambda: any(e["event"] == "write_other" for e in _trace(trace)), 30, "the board open")
        time.sleep(1.0)
        assert _trace(trace)[-1]["digital"] == [0, 0] and not got  # disarmed at start: no output, no measurement
        assert lifecycle.state() == "inactive"  # initial_state: the board open, disarmed
        ok, why = lifecycle.set("activate")
        assert ok, why
        _wait(lambda: any(e["digital"] == [1, 1] for e in _trace(trace)), 10, "amplifiers on")
        _wait(lambda: any(e["led"] == [1.0, 0.0, 1.0] for e in _trace(trace)), 20, "the pitch trip")
        ev = _trace(trace)
        assert ev[-1]["digital"] == [0, 0] and ev[-1]["analog"] == [0.0, 0.0]
        assert max(got) > 0.03 * 0.9
        _wait(lambda: lifecycle.state() == "inactive", 10, "the lifecycle to follow the trip to inactive")
        ok, why = lifecycle.set("activate")
        assert not ok and "activation refused: tripped" in why and "reset" in why, why  # latched
        time.sleep(0.3)
        assert _trace(trace)[-1]["digital"] == [0, 0]
        r = probe.call(reset, Trigger.Request())
        if r.success:  # the helicopter may already be back inside the 0.03 rad limit
            pass
        else:
            assert "cannot reset" in r.message
            p = Parameter(name="pitch_limit", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                                   double_value=1.0))
            assert probe.call(setp, SetParameters.Request(parameters=[p])).results[0].successful
            time.sleep(0.1)
            r = probe.call(reset, Trigger.Request())
            assert r.success, r.message
        time.sleep(0.1)
        assert _trace(trace)[-1]["digital"] == [0, 0]  # reset leaves it disarmed
        ok, why = lifecycle.set("activate")
        assert ok, why
        _wait(lambda: _trace(trace)[-1]["digital"] == [1, 1], 10, "re-armed")
        assert lifecycle.set("deactivate") == (True, "")
        _wait(lambda: _trace(trace)[-1]["digital"] == [0, 0] and _trace(trace)[-1]["analog"] == [0.0, 0.0], 10,
              "disarmed")
    finally:
        probe.close()
        n.stop()
    assert n.proc.returncode == 0, n.output()[-2000:]


def test_a_foreign_publisher_blocks_arming_and_trips_an_armed_driver(tmp_path):
    """Expected publishers only: another node publishing on a loop topic (another graph, a stray
    ros2 topic pub) -> the driver refuses to arm naming it; appearing while armed -> latched trip,
    0 V and amplifiers off; subscribers (an echo) never count.

    The rogue appearing while armed is also the moment Fast DDS's shared-memory port check froze the
    driver process for 333 ms, so that its HIL watchdog expired first (10 freezes of 92-341 ms in 16 runs
    of this file's separate-driver tests, 2 of them here); the graph's processes use UDP now
    (heli_nodekit/dds.py: none in 6 runs), and such a freeze fails this test."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from heli_msgs_py.interface import CONTROL_QOS, QUANTIZED, TOPICS, read_joint_state

    trace = tmp_path / "trace.jsonl"
    n = NodeProc(DRIVER, *HW, "-p", f"emulated_trace:={trace}", domain=BASE_DOMAIN)
    quantizer = RosProbe("heli_quantizer", domain=BASE_DOMAIN)  # the expected publisher, answering 0 V
    rogue = None
    try:
        out = QUANTIZED.make()
        pub = quantizer.node.create_publisher(Float64MultiArray, TOPICS["voltage_quantized"], CONTROL_QOS)
        quantizer.node.create_subscription(
            JointState, TOPICS["joint_states"],
            lambda m: pub.publish(QUANTIZED.fill(out, [0.0, 0.0], read_joint_state(m)[0])), CONTROL_QOS)
        quantizer.node.create_subscription(Float64MultiArray, TOPICS["voltage_command"], lambda m: None,
                                           CONTROL_QOS)  # an observer: harmless
        lifecycle = Lifecycle(quantizer)
        _wait(lambda: any(e["event"] == "write_other" for e in _trace(trace)), 30, "the board open")
        rogue = RosProbe("student_sim", domain=BASE_DOMAIN)
        rogue_pub = rogue.node.create_publisher(JointState, TOPICS["joint_states"], CONTROL_QOS)
        _wait(lambda: rogue_pub.get_subscription_count() >= 1, 20, "the driver to see the rogue publisher")
        time.sleep(0.5)
        ok, why = lifecycle.set("activate")
        assert not ok and "student_sim on /heli/joint_states" in why, why
        rogue.close()
        rogue = None
        time.sleep(1.5)  # the rogue's endpoint leaves the graph
        ok, why = lifecycle.set("activate")
        assert ok, why
        _wait(lambda: _trace(trace)[-1]["digital"] == [1, 1], 10, "armed")
        rogue = RosProbe("student_sim", domain=BASE_DOMAIN)
        rogue.node.create_publisher(Float64MultiArray, TOPICS["voltage_quantized"], CONTROL_QOS)
        _wait(lambda: _trace(trace)[-1]["digital"] == [0, 0] and _trace(trace)[-1]["led"] == [1.0, 0.0, 1.0], 20,
              "the trip")
        assert _trace(trace)[-1]["analog"] == [0.0, 0.0]
        _wait(lambda: lifecycle.state() == "inactive", 10, "the lifecycle to follow the trip to inactive")
        ok, why = lifecycle.set("activate")
        assert not ok and "tripped (foreign publisher: student_sim on /heli/voltage_quantized)" in why, why
    except (AssertionError, TimeoutError) as e:
        expired = [x for x in _trace(trace) if x["event"] == "watchdog_expired"]
        if expired:  # say so: the driver process froze (see above)
            raise AssertionError(f"HIL watchdog expired at sample {expired[0]['sample']}: {e}") from None
        raise
    finally:
        if rogue is not None:
            rogue.close()
        quantizer.close()
        n.stop()
    assert n.proc.returncode == 0, n.output()[-2000:]
    assert "foreign publisher on /heli/joint_states: node 'student_sim'" in n.output()


def test_a_trip_ends_a_run_with_a_duration_and_faults_count_from_arming(tmp_path):
    """A frozen encoder 2 s after arming trips the driver: the run ends (exit 6, the reason in the last line),
    outputs off, instead of running disarmed forever; the fault came after 2 s of armed time, not 2 s after
    the board's start (the emulated board's trace: amplifiers first on -> first trip)."""
    trace = tmp_path / "trace.jsonl"
    p = subprocess.run([*HELI, "run", "hardware", "--emulated", "--duration", "30", "--set",
                        "heli_driver.emulated_fault=stuck_encoder", "heli_driver.emulated_fault_after=2.0",
                        "heli_driver.stuck_time=0.2", f"heli_driver.emulated_trace={trace}"],
                       capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, ROS_DOMAIN_ID=str(BASE_DOMAIN + 2)))
    assert p.returncode == 6, p.stdout[-2000:] + p.stderr[-2000:]
    last = p.stderr.strip().splitlines()[-1]
    assert "the run ends: the driver tripped (" in last and "encoder" in last, last
    events = _trace(trace)
    armed = next(e for e in events if e["event"] == "write_digital" and e["digital"] == [1, 1])
    off = [e for e in events if e["event"] == "write_digital" and e["digital"] == [0, 0] and e["t_ns"] > armed["t_ns"]]
    assert off, events[-5:]
    armed_for = (off[0]["board_ns"] - armed["board_ns"]) * 1e-9
    assert 2.15 <= armed_for < 10.0, armed_for  # the fault at 2 s of armed time, then stuck_time (0.2 s, to a sample)
    assert events[-1]["digital"] == [0, 0] and events[-1]["analog"] == [0.0, 0.0]


def _composed_fault(mode: str, tmp_path, after: int = 1000, **driver) -> tuple[Proc, object]:
    """The composed hardware graph, armed at start, whose controller fails after ``after`` steps (1000: 2 s
    of armed time; tests/composed_fault.py); returns the process and the board's trace file.  ``driver``:
    more heli_driver parameters."""
    import yaml

    trace = tmp_path / "trace.jsonl"
    overrides = tmp_path / "overrides.yaml"
    overrides.write_text(yaml.safe_dump({"heli_driver": {"ros__parameters": {
        "board": "emulated", "initial_state": "active", "emulated_trace": str(trace), "pitch_limit": 1.2,
        "yaw_limit": 3.2, **driver}}}))
    files = [ROOT / "config" / f for f in ("controller.yaml", "quantizer.yaml", "hardware.yaml")] + [overrides]
    args = [a for f in files for a in ("--params-file", str(f))]
    return Proc([sys.executable, str(ROOT / "tests" / "composed_fault.py"), mode, str(after), "--ros-args", *args],
                BASE_DOMAIN + 2), trace


def _exit_code(p: Proc, timeout: float) -> int:
    """The process's exit code; if it does not end in time, every thread's stack (tests/composed_fault.py
    prints them on SIGUSR1) goes into the failure."""
    try:
        return p.proc.wait(timeout)
    except subprocess.TimeoutExpired:
        p.proc.send_signal(signal.SIGUSR1)
        time.sleep(1.0)
        raise AssertionError(f"still running after {timeout:g} s:\n" + p.output()[-6000:]) from None


def _armed_at(events) -> int:
    return next(e["board_ns"] for e in events if e["event"] == "write_digital" and e["digital"] == [1, 1])


def test_composed_hardware_an_exception_in_the_controller_gives_zero_volts_and_amplifiers_off(tmp_path):
    """Composed, the controller runs on the board loop's thread: its exception ends the loop, and the
    board is closed with 0 V, amplifiers off (Exit.LOOP_CRASH, the traceback in the log)."""
    p, trace = _composed_fault("raise", tmp_path)
    try:
        code = _exit_code(p, 60)
    finally:
        p.stop()
    events = _trace(trace)
    assert code == Exit.LOOP_CRASH and "injected controller bug" in p.output(), p.output()[-3000:]
    armed = _armed_at(events)  # the trace has a line per output *change*
    last_volts = max(e["board_ns"] for e in events if e["event"] == "write_analog" and e["analog"] != [0.0, 0.0])
    # commands flowed (the controller raises after 1000 answers: 2 s on an idle machine, longer on a loaded one,
    # where samples pass unanswered: no upper bound in board time), then none (below: 0 V, amplifiers off, closed)
    assert (last_volts - armed) * 1e-9 > 0.5
    last = {e["event"]: e for e in events[-6:]}
    assert events[-1]["event"] == "close" and last["write_analog"]["analog"] == [0.0, 0.0]
    assert last["write_digital"]["digital"] == [0, 0]


def _silent(tmp_path, brake_time: float):
    """The composed graph whose controller goes silent after 1000 answers: the board's output writes, the
    armed sample and the last sample the controller answered (board samples)."""
    p, trace = _composed_fault("silent", tmp_path, brake_time=brake_time)

    def held_at_zero() -> bool:  # the board's last output change is to 0 V (after the brake, if any)
        writes = [e for e in _trace(trace) if e["event"] == "write_analog"]
        return bool(writes) and writes[-1]["analog"] == [0.0, 0.0] and any(e["analog"] != [0.0, 0.0] for e in writes)

    try:
        _wait(lambda: "command watchdog" in p.output(), 60, lambda: "the command watchdog\n" + p.output()[-3000:])
        # until the driver says the brake is over and the trace shows the hold at 0 V (a loaded machine wrote the
        # brake's end late: a fixed 0.3 s + brake_time read the trace before it once), then a moment for any
        # later write, which the tests would catch
        if brake_time > 0:
            _wait(lambda: "holding 0 V" in p.output(), 30, lambda: "the brake's end\n" + p.output()[-3000:])
        _wait(held_at_zero, 30, lambda: "a 0 V hold in the board's trace\n" + p.output()[-3000:], period=0.1)
        time.sleep(0.3)
        events = _trace(trace)
    finally:
        p.stop()
    writes = [e for e in events if e["event"] == "write_analog"]
    armed = next(e["sample"] for e in events if e["event"] == "write_digital" and e["digital"] == [1, 1])
    # the last measurement the controller answered (its 1000th; stamps count board samples from the first
    # armed one, so samples a late loop passed over are in it): armed samples up to it carry commands
    last = re.search(r"faulty controller: silent after the measurement stamped (\d+) ns", p.output())
    assert last, p.output()[-3000:]
    return writes, armed, int(last.group(1)) // 2_000_000 + 1, p.output()


def test_composed_hardware_a_silent_controller_meets_the_command_watchdog(tmp_path):
    """A controller that stops answering, brake_time 0 (stop category 0): the command watchdog holds 0 V within
    command_timeout (20 ms = 10 samples) of the last answered measurement, counted on the board's clock."""
    writes, armed, answered, _out = _silent(tmp_path, 0.0)
    # the trace has a line per output change: after the last voltage, the 0 V onset, and nothing else
    last_volts = max(i for i, e in enumerate(writes) if e["analog"] != [0.0, 0.0])
    assert last_volts + 1 < len(writes) and all(e["analog"] == [0.0, 0.0] for e in writes[last_volts + 1:])
    zero_from = writes[last_volts + 1]["sample"] - armed
    assert zero_from <= answered + 12, (zero_from, answered)  # command_timeout (10 samples) + the write's own


def test_composed_hardware_a_silent_controller_meets_the_controlled_stop(tmp_path):
    """The same with brake_time 0.5 s (stop category 1): from command_timeout on, the driver's brake against the
    body's motion (the body tracks the reference at 1000 steps, so it moves), until the motion is within the
    brake's deadband or command_timeout + brake_time (260 samples) after the last answered measurement have
    passed; then 0 V, and nothing else."""
    writes, armed, answered, out = _silent(tmp_path, 0.5)
    assert "braking the motion" in out and "braked 0.5 s, holding 0 V" in out, out[-3000:]
    last_volts = max(i for i, e in enumerate(writes) if e["analog"] != [0.0, 0.0])
    assert all(e["analog"] == [0.0, 0.0] for e in writes[last_volts + 1:])
    stop = writes[last_volts + 1]["sample"] - armed
    assert answered + 30 <= stop <= answered + 262, (stop, answered)  # braked on past the 20 ms, never past 0.52 s


def test_composed_hardware_a_stalled_process_meets_the_boards_watchdog(tmp_path):
    """The whole composed process stopped (SIGSTOP): nothing reloads the HIL watchdog, and the board turns
    the outputs off hil_watchdog_timeout (0.1 s) after the last reload, on its own clock."""
    p, trace = _composed_fault("raise", tmp_path, after=10**9)  # a controller that never fails
    try:
        p.wait_for("armed", 60)
        # polled slowly: this test's reading of the trace must not be the load that delays the loop
        _wait(lambda: any(e["event"] == "write_analog" and e["analog"] != [0.0, 0.0] for e in _trace(trace))
              or p.proc.poll() is not None, 30, "a voltage written", period=0.1)
        assert p.proc.poll() is None, p.output()[-3000:]
        time.sleep(0.3)
        os.kill(p.proc.pid, signal.SIGSTOP)
        time.sleep(0.5)
        os.kill(p.proc.pid, signal.SIGCONT)
        _wait(lambda: any(e["event"] == "watchdog_expired" for e in _trace(trace)), 30,
              lambda: "the HIL watchdog\n" + p.output()[-3000:], period=0.1)
        # resumed, the driver meets the refused write: a latched trip naming the watchdog, not carrying on
        _wait(lambda: "tripped: HIL watchdog expired" in p.output(), 30, lambda: p.output()[-3000:], period=0.1)
    finally:
        p.stop()
    events = _trace(trace)
    i = next(i for i, x in enumerate(events) if x["event"] == "watchdog_expired")
    e = events[i]
    assert abs((e["board_ns"] - e["reloaded_ns"]) * 1e-9 - 0.1) < 1e-6
    assert e["analog"] == [0.0, 0.0] and e["digital"] == [0, 0]
    # the recovery: the clear restored the outputs from before the expiry (the emulator, as hil.py says), and the
    # driver wrote 0 V and the amplifiers LOW right after it
    c = next(j for j in range(i, len(events)) if events[j]["event"] == "watchdog_clear")
    after = [(x["event"], x["analog"], x["digital"]) for x in events[c + 1:c + 3]]
    assert after[0][:2] == ("write_analog", [0.0, 0.0]) and after[1][0] == "write_digital" and after[1][2] == [0, 0], \
        events[c:c + 3]


def test_the_board_loop_thread_never_writes_a_log_line_itself():
    """rclpy's logger inspects its caller's source: 0.6 ms a line and 27-90 ms for the first one, which
    was the loop's first armed step.  The loop's lines ("armed", a trip) are queued and written by the
    executor, in order, the last ones on shutdown."""
    import threading

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from heli_driver.driver_node import DriverNode

    class Logger:
        def __init__(self):
            self.lines: list[tuple[str, str]] = []

        def _add(self, text):
            self.lines.append((threading.current_thread().name, text))

        info = warning = error = _add

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=BASE_DOMAIN)
    drv = DriverNode(context=ctx, parameter_overrides=[Parameter("board", value="emulated"),
                                                       Parameter("initial_state", value="active")])
    logger = Logger()
    drv.get_logger = lambda: logger
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(drv)
    try:
        end = time.monotonic() + 20.0
        while not any(text == "armed" for _t, text in logger.lines) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        drv.loop.request(lambda: drv.loop.trip("a test's trip"))
        while not any("a test's trip" in text for _t, text in logger.lines) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
    finally:
        drv.on_exit()
        ex.shutdown()
        drv.destroy_node()
        rclpy.try_shutdown(context=ctx)
    texts = [text for _t, text in logger.lines]
    assert "armed" in texts and "tripped: a test's trip" in texts, logger.lines
    assert texts.index("armed") < texts.index("tripped: a test's trip")
    assert {t for t, _text in logger.lines} == {threading.main_thread().name}, logger.lines
