"""Two PCs, one graph (docs/networking.md): ``heli run ... --only``, discovery settings, and the hardware graph
split across two network namespaces joined by a veth pair (heli_bringup.netns) -- real networking between
the driver's "host" and the controller's, so a link can go down under an armed helicopter.

The namespace tests need root (they are skipped with the reason otherwise); their traffic stays on the
veth pair the test made, and the namespaces are deleted on every exit path."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time

import pytest
from test_driver import _last_status, _trace, _wait

from conftest import BASE_DOMAIN
from heli_nodekit import dds
from rosutil import Proc

#: This process's environment as a user's shell has it (without the LOCALHOST transport conftest gave it).
SUBNET_ENV = dict(dds.own_settings_removed(os.environ), ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET")


def test_a_sim_graph_split_in_two_runs_records_every_message(tmp_path):
    """Lockstep, the plant in one run and controller + quantizer + recorder in another (one host): the plant
    waits for the other side's recorder (its orchestrator's name announces it), so the bag has every
    message; the recording side ends when the plant finishes."""
    bag = tmp_path / "bag"
    d = str(BASE_DOMAIN + 1)
    ctl = Proc([sys.executable, "-m", "heli_bringup", "run", "sim", "--lockstep", "--only",
                "heli_controller,heli_quantizer", "--record", str(bag), "--domain", d])
    try:
        ctl.wait_for("waiting for the other side's heli_sim", timeout=60)
        sim = Proc([sys.executable, "-m", "heli_bringup", "run", "sim", "--lockstep", "--only", "heli_sim",
                    "--duration", "3", "--domain", d])
        assert sim.proc.wait(120) == 0, sim.output()[-3000:]
        assert ctl.proc.wait(60) == 0, ctl.output()[-3000:]
    finally:
        _stop(ctl)
    assert "heli_sim (the other side) finished; stopping this side" in ctl.output()
    assert "recorded every published message" in ctl.output(), ctl.output()[-3000:]


# -- across two network namespaces ------------------------------------------------------------------------
@pytest.fixture
def hosts():
    from heli_bringup.netns import VethPair, unavailable

    why = unavailable()
    if why:
        pytest.skip(f"two hosts on one machine: {why}")
    with VethPair() as pair:
        yield pair


def _side(pair, side: str, *argv: str, domain: int) -> Proc:
    """``heli run hardware ARGV`` on ``side``'s host, with subnet discovery (the veth pair is its subnet)."""
    return Proc([*pair.prefix(side), sys.executable, "-m", "heli_bringup", "run", "hardware", "--discovery",
                 "subnet", "--domain", str(domain), *argv], env=SUBNET_ENV)


def _stop(*procs: Proc) -> None:
    for p in procs:
        if p is not None:
            p.stop()


def test_the_split_hardware_graph_tracks_like_one_host_and_records_every_message(hosts, tmp_path):
    """The emulated hardware graph, driver on one host and controller + quantizer + recorder on the other:
    the constraints hold, RMS |z1| within 1.5 x the same graph on one host, and the bag has every message."""
    from heli_bag.counts import counts_of_bag
    from heli_control.experiment import window_tag

    # the tracking comparison is a measurement: on this 2-core machine a separate real-time graph's stale fraction
    # ranges from 5 to 97 % from run to run (issue 14), and past half the emulated body leaves its constraints (or
    # trips, exit 6) whichever host the controller is on. Such a pair is measured again, up to three times; if the
    # machine never keeps up, the recording is still checked and the comparison is skipped, saying why
    kept_up = None
    for attempt in (1, 2, 3):
        one, two = tmp_path / f"one_host_{attempt}", tmp_path / f"two_hosts_{attempt}"
        run = _split_run(hosts, one, two, tmp_path / f"report_{attempt}")
        if run is None:
            print(f"attempt {attempt}: a run tripped (the machine did not keep up)")
            continue
        m1, m2, r = run
        stale = [float(_last_status(bag, "heli_driver")["stale_fraction"]) for bag in (one, two)]
        counts = counts_of_bag(two)
        assert "/diagnostics heli_driver" in counts and "/heli/joint_states" in counts, counts
        assert all(sent == got for sent, got in counts.values()), counts
        assert not r.gaps, r.gaps
        if max(stale) <= 0.5:
            kept_up = (m1, m2)
            break
        print(f"attempt {attempt}: stale fractions {stale}: the machine did not keep up")
    if kept_up is None:
        pytest.skip("the machine did not keep up with a separate real-time graph in three attempts (stale > 50 % "
                    "or a trip): the tracking comparison needs one that does")
    m1, m2 = kept_up
    assert m1["constraint_held"] and m2["constraint_held"], (stale, m1, m2)
    tag = window_tag(*m2["windows"][0])
    for axis in ("pitch", "yaw"):
        key = f"rms_z1_{axis}_{tag}"
        print(f"{key}: one host {m1[key]:.5f}, two hosts {m2[key]:.5f}")
        assert m2[key] <= 1.5 * m1[key], (key, m1[key], m2[key], stale)


def _ended(proc, timeout: float, who: str) -> int:
    """``proc``'s exit code, or a failure that shows what it printed (a fresh-clone run once hung here unseen)."""
    try:
        return proc.proc.wait(timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{who} did not end within {timeout:g} s; it printed:\n{proc.output()[-3000:]}")


def _split_run(hosts, one, two, out):
    """The emulated hardware graph 10 s on one host (``one``), then split across the two (``two``): the report, or
    None if a run tripped (exit 6)."""
    from heli_bringup.bag_tools import report
    from heli_nodekit.exit_codes import Exit

    ref = Proc([sys.executable, "-m", "heli_bringup", "run", "hardware", "--emulated", "--separate", "--duration",
                "10", "--record", str(one), "--domain", str(BASE_DOMAIN + 1)])
    code = ref.proc.wait(120)
    if code == Exit.TRIPPED_RUN:
        return None
    assert code == 0, ref.output()[-3000:]
    ctl = drv = None
    try:
        ctl = _side(hosts, "b", "--only", "heli_controller,heli_quantizer", "--record", str(two), domain=BASE_DOMAIN)
        ctl.wait_for("waiting for the other side's heli_driver", timeout=60)
        drv = _side(hosts, "a", "--emulated", "--only", "heli_driver", "--duration", "10", domain=BASE_DOMAIN)
        code = _ended(drv, 120, "the driver's side")
        if code == Exit.TRIPPED_RUN:
            return None
        assert code == 0, drv.output()[-3000:]
        assert ctl.proc.wait(60) == 0, ctl.output()[-3000:]
    finally:
        _stop(drv, ctl)
    out_text = ctl.output()
    assert "heli_driver (the other side) finished; stopping this side" in out_text, out_text[-3000:]
    assert "recorded every published message" in out_text, out_text[-3000:]
    assert "discovery SUBNET (UDP)" in drv.output() and "this side runs heli_driver" in drv.output()
    r = report([one, two], out)
    m1, m2 = r.metrics
    return m1, m2, r


def test_the_link_down_for_300_ms_gives_zero_volts_then_a_latched_trip_naming_it(hosts, tmp_path):
    """Armed, the link between the hosts down for 300 ms: the emulated board's outputs are 0 V within the
    command timeout plus one period (its own trace, in board samples), the driver latches a trip naming the
    other host's link, and when the link is back nothing re-arms (arming is refused until a reset)."""
    # a run the machine does not keep up with (a CI run: 99 % stale commands, the body past its 1.2 rad) trips on
    # its limits before or while the link is down: that run cannot show the link's trip and is measured again, up to
    # three times; if the machine never keeps up, the test is skipped with what each run tripped on
    lost = []
    for attempt in (1, 2, 3):
        run = _link_down_run(hosts, tmp_path / f"trace_{attempt}.jsonl")
        if isinstance(run, str):
            lost.append(run)
            print(f"attempt {attempt}: {run}")
            continue
        break
    else:
        pytest.skip(f"the machine did not keep up with a separate real-time graph in three attempts: {lost}")
    events, asked, down, up, drv = run
    out = drv.output()  # after its stop: every line it printed
    start = next(e for e in events if e["event"] == "task_start")["board_ns"]
    k_down = (down - start) // 2_000_000
    writes = [e for e in events if e["event"] == "write_analog"]
    zero_from = next(i for i, e in enumerate(writes) if e["sample"] > k_down
                     and all(x["analog"] == [0.0, 0.0] for x in writes[i:]))
    samples = writes[zero_from]["sample"] - k_down
    print(f"link down -> 0 V: {samples} board samples ({(writes[zero_from]['t_ns'] - down) * 1e-6:.1f} ms; "
          f"`ip link set down` took {(down - asked) * 1e-6:.1f} ms)")
    # command_timeout 20 ms = 10 samples, plus the period the output is held and the write's own (test_driver)
    assert samples <= 12, samples
    off = [e for e in events if e["event"] == "write_digital" and e["t_ns"] > down]
    assert off and off[0]["digital"] == [0, 0], off  # amplifiers off: the trip
    assert all(e.get("digital", [0, 0]) == [0, 0] for e in events if e["t_ns"] > up), "re-armed after the link is back"
    assert "tripped: commands lost: none for 2" in out and "runs on the other host: the link to it is down" in out, \
        out[-3000:]


def _link_down_run(hosts, trace):
    """One armed run with the link down 300 ms: (the board's trace, the link's times asked / down / up, the
    driver's side, stopped), or, if the run tripped on something else first, what it tripped on."""
    ctl = drv = None
    try:
        ctl = _side(hosts, "b", "--only", "heli_controller,heli_quantizer", domain=BASE_DOMAIN)
        ctl.wait_for("waiting for the other side's heli_driver", timeout=60)
        # brake_time 0 (stop category 0): 0 V marks the command watchdog's onset in the trace (with the controlled
        # stop the brake's volts would run on until the trip at command_loss_trip, 0.2 s)
        drv = _side(hosts, "a", "--emulated", "--only", "heli_driver", "--duration", "60", "--wait-for-reset",
                    "--set", f"heli_driver.emulated_trace={trace}", "heli_driver.pitch_limit=1.2",
                    "heli_driver.yaw_limit=3.2", "heli_driver.brake_time=0.0", domain=BASE_DOMAIN)
        drv.wait_for("heli: driver armed", timeout=60)
        # the check command of docs/networking.md "Two PCs", on the driver's host: it sees the other host's nodes
        # listening 10 s, not the default 3: a loaded fresh-clone run had not yet discovered heli_controller at 3 s
        look = Proc([*hosts.prefix("a"), sys.executable, "-m", "heli_bringup", "nodes", "--domain", str(BASE_DOMAIN),
                     "--discovery", "subnet", "--timeout", "10"], env=SUBNET_ENV)
        assert look.proc.wait(60) == 0, look.output()
        assert "the hardware graph: every node seen" in look.output(), look.output()
        assert re.search(r"heli_quantizer +on \S+", look.output()), look.output()
        _wait(lambda: sum(e["event"] == "write_analog" and e["analog"] != [0.0, 0.0] for e in _trace(trace)) > 1000
              or "TRIPPED" in ctl.output(), 30, lambda: "2 s of commands\n" + drv.output()[-3000:])
        asked = time.monotonic_ns()
        hosts.link(False)
        down = time.monotonic_ns()  # the link is down by now (`ip` took down - asked)
        time.sleep(0.3)
        hosts.link(True)
        up = time.monotonic_ns()
        _wait(lambda: "TRIPPED: " in ctl.output(), 30,
              lambda: "the controller's side to see the trip\n" + ctl.output()[-3000:])
        first = _first_trip(ctl.output())
        if not first.startswith("commands lost"):
            return f"tripped first on {first!r} ({_last_stale(ctl.output())})"
        time.sleep(1.0)
        again = Proc([*hosts.prefix("b"), sys.executable, "-m", "heli_bringup", "arm", "--domain", str(BASE_DOMAIN),
                      "--timeout", "20"], env=SUBNET_ENV)
        assert again.proc.wait(60) == 1 and "reset" in again.output(), again.output()
        second = _side(hosts, "a", "--emulated", "--only", "heli_driver", "--preflight", "8", domain=BASE_DOMAIN)
        assert second.proc.wait(60) == 3 and "node heli_driver" in second.output(), second.output()
        return _trace(trace), asked, down, up, drv
    finally:
        _stop(drv, ctl)


def _first_trip(status: str) -> str:
    """The trip the first status line saying TRIPPED names (``heli: TRIPPED: <why>  DISARMED ...``)."""
    return re.search(r"TRIPPED: (.*?)  ", status).group(1)


def _last_stale(status: str) -> str:
    found = re.findall(r"stale [\d.]+ %", status)
    return found[-1] if found else "stale not shown"


def test_the_controllers_side_live_view_draws_the_drivers_measurements_in_3d(hosts, tmp_path):
    """The split graph with ``--live`` on the controller's host: a Foxglove client on the driver's host (across the
    link) gets the 3D transforms, and each one's angles are the measurement the controller's side recorded with
    that stamp (to 1e-9)."""
    import json

    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from heli_bag.storage import iter_messages
    from heli_msgs_py import aero2_geometry as geo
    from heli_msgs_py.interface import TOPICS, read_joint_state

    # a host that does not keep up can trip the driver as it arms (a CI run: "commands lost: none for 202 ms" before
    # the other side answered, so it never said "armed"): such a run is measured again, up to three times
    lost = []
    for attempt in (1, 2, 3):
        run = _live_view_run(hosts, tmp_path / f"bag_{attempt}")
        if isinstance(run, str):
            lost.append(run)
            continue
        break
    else:
        pytest.skip(f"the machine did not keep up with a split real-time graph in three attempts: {lost}")
    bag, client = run
    recorded = {}
    for _topic, _log, _pub, data in iter_messages(bag, [TOPICS["joint_states"]]):
        ns, pos, _vel = read_joint_state(deserialize_message(data, JointState))
        recorded[ns] = pos
    shown = [{child: row for _parent, child, *row in rows} for _t, rows in
             (json.loads(line) for line in client.output().splitlines() if line.startswith("["))]
    shown = [frames for frames in shown if "body" in frames]
    assert len(shown) > 30, client.output()[-3000:]
    for frames in shown:
        (ns, *q_yaw), (ns_pitch, *q_pitch) = frames["yoke"], frames["body"]
        assert ns == ns_pitch and ns in recorded, ns
        assert geo.yaw_of(q_yaw) == pytest.approx(recorded[ns][1], abs=1e-9)
        assert geo.pitch_of(q_pitch) == pytest.approx(recorded[ns][0], abs=1e-9)
    print(f"{len(shown)} transforms across the link, each a recorded measurement")


def _live_view_run(hosts, bag):
    """The split run with the controller's side's live view and a 3D client on the driver's host: (the bag, the
    client, stopped), or what ended the run before the driver armed."""
    from pathlib import Path

    from heli_nodekit.exit_codes import Exit

    port = 28765  # a fresh namespace: no other server there
    ctl = drv = client = None
    try:
        ctl = _side(hosts, "b", "--only", "heli_controller,heli_quantizer", "--record", str(bag), "--live", str(port),
                    "--live-host", "0.0.0.0", domain=BASE_DOMAIN)
        ctl.wait_for("waiting for the other side's heli_driver", timeout=60)
        # the limits widened as in the link test: a host that does not keep up (a CI run: 96-100 % stale) trips on
        # 0.5 rad within 3 s; the 3D check needs measurements, not tracking, so a trip still ends the run (exit 6)
        drv = _side(hosts, "a", "--emulated", "--only", "heli_driver", "--duration", "8", "--set",
                    "heli_driver.pitch_limit=1.2", "heli_driver.yaw_limit=3.2", domain=BASE_DOMAIN)
        _wait(lambda: "heli: driver armed" in drv.output() or drv.proc.poll() is not None, 60,
              lambda: "the driver to arm\n" + drv.output()[-3000:])
        if "heli: driver armed" not in drv.output():
            return next((line for line in drv.output().splitlines() if "tripped:" in line), drv.output()[-300:])
        client = Proc([*hosts.prefix("a"), sys.executable, str(Path(__file__).with_name("three_d_client.py")),
                       f"ws://{hosts.addr['b']}:{port}", "3"], env=SUBNET_ENV)
        assert client.proc.wait(90) == 0, client.output()[-3000:]
        assert _ended(drv, 120, "the driver's side") in (Exit.OK, Exit.TRIPPED_RUN), drv.output()[-3000:]
        assert ctl.proc.wait(60) in (Exit.OK, Exit.TRIPPED_RUN), ctl.output()[-3000:]  # a trip over there: 6 here
        return bag, client
    finally:
        _stop(client, drv, ctl)
