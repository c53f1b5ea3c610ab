"""The heli command itself: the console entry point, the service verbs (param, arm, ...) against real
nodes, and the rough edges a new user meets (broken pipes, bad numbers, hidden defaults)."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from conftest import BASE_DOMAIN, HELI, ROOT
from conftest import heli_in_process as heli
from heli_bringup.relay import find_relay, relay_dir
from rosutil import NodeProc

HW = ["--params-file", str(ROOT / "config" / "hardware.yaml"), "-p", "board:=emulated"]


def test_the_console_entry_point_is_installed_next_to_python():
    exe = Path(sys.executable).parent / "heli"
    r = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "param" in r.stdout and "zero-encoders" in r.stdout


@pytest.fixture(scope="module")
def quantizer():
    n = NodeProc("heli_control.quantizer_node", "--params-file", str(ROOT / "config" / "quantizer.yaml"),
                 domain=BASE_DOMAIN)
    try:
        yield n
    finally:
        n.stop()


def test_param_list_get_set_dump_through_the_standard_services(quantizer, capsys):
    code, out, _ = heli(capsys, "param", "list", "heli_quantizer", "--timeout", "30")
    assert code == 0 and {"delta", "u_min", "limit", "mode"} <= {line.strip() for line in out.splitlines()}
    code, out, _ = heli(capsys, "param", "list", "heli_quantizer", "--describe")
    assert code == 0 and re.search(r"delta: delta of \(6\).*allowed: \[1e-06, 0\.999\]", out)
    assert re.search(r"mode \(read-only\)", out)
    code, out, _ = heli(capsys, "param", "set", "heli_quantizer", "delta", "0.05")
    assert code == 0 and "successful" in out
    code, out, _ = heli(capsys, "param", "get", "heli_quantizer", "delta")
    assert code == 0 and out.strip() == "0.05"
    code, _, err = heli(capsys, "param", "set", "heli_quantizer", "delta", "5.0")  # as --set refuses it
    assert code == 2 and "heli param set: heli_quantizer.delta must be in [1e-06, 0.999], got 5.0" in err, err
    code, out, _ = heli(capsys, "param", "set", "heli_quantizer", "u_min", "1")  # an int for a double
    assert code == 0
    code, out, _ = heli(capsys, "param", "dump", "heli_quantizer")
    dumped = yaml.safe_load(out)["heli_quantizer"]["ros__parameters"]
    assert code == 0 and dumped["delta"] == 0.05 and dumped["u_min"] == 1.0 and dumped["mode"] == "relay"
    code, _, err = heli(capsys, "param", "get", "heli_quantizer", "nope")
    assert code == 2 and "no parameter nope" in err


def test_param_verbs_on_a_node_that_is_not_there(capsys):
    code, _, err = heli(capsys, "param", "list", "heli_nobody", "--timeout", "1")
    assert code == 2 and "no service /heli_nobody/list_parameters within 1 s" in err, err
    assert f"in ROS_DOMAIN_ID {BASE_DOMAIN}, discovery LOCALHOST (UDP)" in err and "heli nodes" in err, err


def test_arm_disarm_zero_reset_through_the_drivers_services(capsys):
    n = NodeProc("heli_driver.driver_node", *HW, domain=BASE_DOMAIN)
    try:
        code, out, err = heli(capsys, "arm", "--timeout", "30")
        assert code == 0 and "heli_driver: armed (active" in out, err
        code, _, err = heli(capsys, "zero-encoders")
        assert code == 1 and "disarm before zeroing the encoders" in err
        code, out, _ = heli(capsys, "disarm")
        assert code == 0 and "heli_driver: disarmed (inactive" in out  # its lifecycle: ACTIVE -> INACTIVE
        code, out, _ = heli(capsys, "disarm")
        assert code == 0 and "heli_driver: disarmed (inactive" in out  # already: nothing to do
        code, out, _ = heli(capsys, "zero-encoders")
        assert code == 0 and "encoders zeroed" in out
        code, out, _ = heli(capsys, "reset")
        assert code == 0 and "trip cleared" in out  # nothing latched: a reset is a no-op that succeeds
        code, _, err = heli(capsys, "param", "set", "heli_driver", "voltage_limit", "30.0")  # as --set refuses it
        assert code == 2 and "heli param set: heli_driver.voltage_limit must be in [0.1, 24], got 30.0" in err, err
        # the node's own refusal, through the same service (what ros2 param set gets): its range and its words
        from heli_bringup.services import ServiceClient

        with ServiceClient(timeout=10.0) as c:
            r = c.set_value("heli_driver", "voltage_limit", 30.0)
        assert not r.successful and "Parameter voltage_limit out of range Min: 0.1, Max: 24.0" in r.reason, r
    finally:
        assert n.stop() == 0, n.output()


def test_a_reader_that_leaves_early_ends_the_command_quietly(tmp_path):
    """``heli ... | head``: stdout closed before the command writes -> no traceback, nothing on stderr."""
    p = subprocess.Popen(HELI + ["--help"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    p.stdout.close()
    err = p.stderr.read()
    assert p.wait(60) in (0, 141) and "Traceback" not in err and "BrokenPipe" not in err, err
    p = subprocess.Popen(HELI + ["batch", "--duration", "0.2", "--controller", "pd", "--out", str(tmp_path)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    p.stdout.close()
    err = p.stderr.read()
    assert p.wait(120) == 141 and err == "", err


def test_rerun_takes_set_as_run_does(capsys, tmp_path):
    """``--set`` is NODE.PARAM=VALUE everywhere; rerun runs the controller only, so other forms are refused."""
    code, _, err = heli(capsys, "rerun", str(tmp_path), "--set", "k1=[12.0,12.0]")
    assert code == 2 and "--set wants heli_controller.PARAM=VALUE" in err


def test_the_voltage_limits_cannot_disagree(capsys):
    """The controller's voltage_limit may not exceed the quantizer's limit (nor the driver's): a live
    change that would is refused with the reason; ``heli limit V`` moves them all in an accepted order."""
    from rosutil import Graph

    d = str(BASE_DOMAIN + 2)
    g = Graph("--realtime", "--duration", "60", domain=BASE_DOMAIN + 2)
    try:
        g.wait_for("starting (real time", timeout=60)
        def refused(node, name, value, until):
            """Set until the refusal cites ``until`` (the nodes hear each other's limits through
            get_parameters and /parameter_events: "not known here yet" first, on a slow machine)."""
            end = time.monotonic() + 20
            while True:
                code, _, err = heli(capsys, "param", "set", node, name, value, "--domain", d, "--timeout", "20")
                if code != 1 or until in err or time.monotonic() > end:
                    return code, err
                time.sleep(0.1)

        code, err = refused("heli_controller", "voltage_limit", "1000.0", "24 V")
        assert code == 1 and "voltage_limit 1000 V is above heli_quantizer's limit 24 V" in err, err
        code, out, err = heli(capsys, "limit", "12", "--domain", d, "--timeout", "20")
        assert code == 0 and "heli_controller.voltage_limit = 12 V" in out and "heli_quantizer.limit = 12 V" in out
        assert out.index("heli_controller") < out.index("heli_quantizer")  # lowering: the controller first
        code, err = refused("heli_quantizer", "limit", "6.0", "12 V")
        assert code == 1 and "limit 6 V is below heli_controller's voltage_limit 12 V" in err, err
        code, out, err = heli(capsys, "limit", "20", "--domain", d, "--timeout", "20")
        assert code == 0, out + err
        assert out.index("heli_quantizer") < out.index("heli_controller")  # raising: the quantizer first
        code, out, _ = heli(capsys, "param", "get", "heli_controller", "voltage_limit", "--domain", d)
        assert out.strip() == "20.0"
        _the_relay_answers_as_the_services_do(capsys, d)
    finally:
        g.stop()
    assert find_relay(int(d)) is None and not list(relay_dir().glob(f"relay-d{d}-*"))  # gone with the run


def _the_relay_answers_as_the_services_do(capsys, d: str) -> None:
    """heli run serves heli param on a socket (heli_bringup.relay, issue 34): the same answers as this process's
    own DDS client (--direct), a wrong node name answered at once naming the domain, the start-time checks'
    words for a bad value, and a request that is not one refused while the relay goes on."""
    import json
    import socket

    path = find_relay(int(d))
    assert path is not None and (path.stat().st_mode & 0o777) == 0o600
    via = {flag: heli(capsys, "param", "dump", "heli_controller", "--domain", d, *flag) for flag in ((), ("--direct",))}
    assert via[()][0] == 0 and via[()] == via[("--direct",)]
    code, _, err = heli(capsys, "param", "get", "heli_controler", "k1", "--domain", d)
    assert code == 2 and f"no node 'heli_controler' in ROS_DOMAIN_ID {d}, discovery LOCALHOST" in err, err
    assert "(did you mean 'heli_controller'?)" in err and "within" not in err  # the relay's answer, not the timeout
    code, _, err = heli(capsys, "param", "set", "heli_controller", "k1", "[nan, 10.0]", "--domain", d)
    assert code == 2 and "heli param set: heli_controller.k1 needs a number, got 'nan' (YAML writes" in err, err
    for bad in (b"{not json\n", b'{"op": "rm", "node": "heli_controller"}\n', b'{"op": "get", "node": "a/../b"}\n',
                b'{"op": "get", "node": "heli_controller"}\n', b"x" * (3 << 20)):
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(10)
            s.connect(str(path))
            try:
                s.sendall(bad)
                reply = json.loads(s.makefile("rb").readline())
            except (BrokenPipeError, ConnectionResetError):
                continue  # the relay closed a connection that kept sending past MAX_LINE
        assert "error" in reply and "result" not in reply, (bad[:40], reply)
    code, out, _ = heli(capsys, "param", "get", "heli_controller", "voltage_limit", "--domain", d)
    assert code == 0 and out.strip() == "20.0"  # the relay goes on


@pytest.mark.parametrize("after", [0.0, 0.3])
@pytest.mark.parametrize("inherited", ["default", "ignored"])
def test_a_graph_stopped_during_start_up_stops_quietly(after, inherited):
    """Ctrl-C while the run is still planning (0 s after its start-up lines: before the run's own handlers,
    which gave a KeyboardInterrupt traceback and exit -2) or while the nodes import: exit 130, no traceback --
    also when the process started with SIGINT ignored (a script's background job, a pytest-xdist worker's child:
    such a run used to lose the signal and run its 30 s, exit 0)."""
    import signal

    from rosutil import Proc

    ignore = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if inherited == "ignored" else None
    g = Proc([sys.executable, "-m", "heli_bringup", "run", "sim", "--realtime", "--duration", "30", "--preflight",
              "0"], domain=BASE_DOMAIN + 2, preexec_fn=ignore)
    try:
        g.wait_for("config from", timeout=30)
        time.sleep(after)  # 0.3: the nodes are being started and import
    finally:
        code = g.stop(timeout=90)  # each node stopped in order, within its grace: seconds on a loaded machine
    assert code == 130 and "Traceback" not in g.output() and "KeyboardInterrupt" not in g.output(), g.output()
