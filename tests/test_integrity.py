"""Recorded data you can trust: nothing lost silently, reports that refuse gaps, reruns that follow the
recorded parameter timeline (issue 13)."""

import json
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from conftest import BASE_DOMAIN, HELI, assert_metrics_equal
from heli_bag.storage import COUNTS_RECORD, PARAMETERS_RECORD, BagWriter, read_counts, read_info
from heli_msgs_py.interface import LOOP_TOPICS, TOPICS
from rosutil import Graph, RosProbe

LOOP = [TOPICS[k] for k in ("joint_states", "clock", *LOOP_TOPICS)]


def _heli(args, timeout=240):
    return subprocess.run([*HELI, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module", params=["composed", "separate"])
def lockstep_bag(request, tmp_path_factory):
    """10 s of plant time in lockstep, recorded (the composed loop runs ~10x faster than a recorder writes)."""
    bag = tmp_path_factory.mktemp(request.param) / "bag"
    extra = ["--composed"] if request.param == "composed" else []
    p = _heli(["run", "sim", "--lockstep", *extra, "--duration", "10", "--record", str(bag)])
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "recorded every published message" in p.stdout
    # the recorder's total explained: what the publishers counted, and what no node counts (issue 34)
    assert "counted by their publishers, and " in p.stdout and "/diagnostics that no node counts" in p.stdout
    return request.param, bag


def _diagnostics_counts(bag):
    """The publishers' counts recomputed from the /diagnostics in the bag (not the recorder's record)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from heli_bag.storage import iter_messages
    from heli_nodekit.counts import PublishedCounts

    counts = PublishedCounts()
    for _t, _l, _p, data in iter_messages(bag, [TOPICS["diagnostics"]]):
        counts.add_array(deserialize_message(data, DiagnosticArray))
    return counts, counts.compare({t["name"]: t["count"] for t in read_info(bag).topics})


def test_lockstep_recording_holds_every_published_message(lockstep_bag):
    _mode, bag = lockstep_bag
    own = read_counts(bag)
    counts, from_diagnostics = _diagnostics_counts(bag)
    assert counts.all_final(), counts.final  # every node's last report (on its way out) is in the bag
    recorded = {t["name"]: t["count"] for t in read_info(bag).topics}
    for topic in LOOP:  # 5001 steps; a measurement the plant resent on a slow answer (and its answers) adds one
        published, got = own[topic]
        assert published == got == recorded[topic] >= 5001 and own[topic] == from_diagnostics[topic], topic
    assert own == from_diagnostics


def test_lockstep_report_equals_batch(lockstep_bag, tmp_path):
    from heli_bringup.bag_tools import report
    from heli_control.experiment import Scenario, metrics, run

    _mode, bag = lockstep_bag
    m = report([bag], tmp_path).metrics[0]
    b = metrics(run("irlc", Scenario(case=2, duration=10.0)))
    assert m["windows"] == [[5.0, 10.0]] and m["steps"] == 5001
    assert_metrics_equal(m, b, rel=1e-9, abs_=1e-12)


def _copy_without(src: Path, dst: Path, drop) -> dict[str, int]:
    """A copy of bag ``src`` in ``dst`` without the messages ``drop(topic, data)`` picks; the recorder's
    count record says what the copy holds (as a recorder that missed them would).  Returns the drops."""
    from rclpy.serialization import deserialize_message

    dropped: dict[str, int] = {}
    with open(next(src.glob("*.mcap")), "rb") as f:
        reader = make_reader(f)
        w = BagWriter(dst, compression="none")
        handles = {}
        for _schema, channel, msg in reader.iter_messages(log_time_order=True):
            if drop(channel.topic, msg.data, deserialize_message):
                dropped[channel.topic] = dropped.get(channel.topic, 0) + 1
                continue
            if channel.topic not in handles:
                qos = yaml.safe_load(channel.metadata["offered_qos_profiles"]) or []
                handles[channel.topic] = w.add_topic(channel.topic, _schema.name, qos)
            w.write(handles[channel.topic], msg.log_time, msg.publish_time, msg.data)
        for record in reader.iter_metadata():
            if record.name.startswith(PARAMETERS_RECORD):
                w.add_metadata(record.name, dict(record.metadata))
            elif record.name == COUNTS_RECORD:
                w.add_metadata(record.name, {t: f"{v.split()[0]} {int(v.split()[1]) - dropped.get(t, 0)}"
                                             for t, v in record.metadata.items()})
    w.close()
    return dropped


def test_a_bag_with_messages_removed_is_refused_by_report_with_the_gap_named(lockstep_bag, tmp_path):
    from sensor_msgs.msg import JointState

    from heli_msgs_py.interface import read_joint_state

    _mode, bag = lockstep_bag

    def drop(topic, data, decode):  # six measurements from t = 2.000 s to 2.010 s
        return topic == TOPICS["joint_states"] and 2.0e9 <= read_joint_state(decode(data, JointState))[0] <= 2.01e9

    gapped = tmp_path / "gapped"
    assert _copy_without(bag, gapped, drop) == {TOPICS["joint_states"]: 6}
    p = _heli(["report", str(gapped), "--out", str(tmp_path / "r")])
    assert p.returncode == 1, p.stdout + p.stderr
    assert "/heli/joint_states: 6 of 5001 steps missing, at t = 2.000-2.010 s" in p.stderr, p.stderr
    published = read_counts(bag)[TOPICS["joint_states"]][0]  # 5001, or more if the plant resent one
    assert f"/heli/joint_states: the bag holds {published - 6} of the {published} messages published" in p.stderr
    assert not (tmp_path / "r" / "metrics.json").exists()
    p = _heli(["report", str(gapped), "--allow-gaps", "--out", str(tmp_path / "r")])
    assert p.returncode == 0, p.stderr
    assert "has gaps" in p.stderr and "2.000-2.010 s" in p.stderr
    run = json.loads((tmp_path / "r" / "metrics.json").read_text())["runs"][0]
    assert run["metrics"]["steps"] == 4995 and run["metrics"]["steps_5_10"] == 2501 and len(run["gaps"]) == 2
    assert "steps in [5, 10] s" in p.stdout


def test_rerun_takes_every_step_the_controller_answered_even_one_the_quantizer_did_not(lockstep_bag, tmp_path):
    """A loaded quantizer drops commands in real time; the controller learned from those steps, so the rerun
    feeds them too (it took only the steps with every message, and a real-time recording next to a CPU hog
    reran with 0.02 V of difference)."""
    from std_msgs.msg import Float64MultiArray

    from heli_bringup.bag_tools import rerun
    from heli_msgs_py.interface import QUANTIZED

    _mode, bag = lockstep_bag

    def drop(topic, data, decode):  # the quantizer's answers to six measurements, t = 2.000 s to 2.010 s
        return topic == TOPICS["voltage_quantized"] and 2.0e9 <= QUANTIZED.read(decode(data,
                                                                                       Float64MultiArray))[1] <= 2.01e9

    unanswered = tmp_path / "unanswered"
    assert _copy_without(bag, unanswered, drop) == {TOPICS["voltage_quantized"]: 6}
    r = rerun(unanswered, [], None)
    assert r.steps == 5001 and max(row["max_abs_diff"] for row in r.rows) < 1e-6, (r.steps, r.rows)


def test_missing_steps_are_gaps_unless_the_counts_show_they_were_never_published():
    """A real-time controller that did not answer a measurement leaves a step incomplete, not a gap in the
    recording; the same hole with the publisher's count above the bag's (or with no count) is a gap."""
    from heli_bringup.from_messages import find_gaps

    period = 2_000_000
    js = set(range(0, 20 * period, period))
    answered = js - {4 * period, 5 * period}
    stamps = {"joint_states": js, "voltage_command": answered}
    cmd = TOPICS["voltage_command"]
    gaps, incomplete = find_gaps(stamps, period, {cmd: (18, 18), TOPICS["joint_states"]: (20, 20)})
    assert gaps == [] and incomplete == [f"{cmd}: 2 of 20 steps missing, at t = 0.008-0.010 s (never published: "
                                         "nothing was lost in the recording)"]
    gaps, incomplete = find_gaps(stamps, period, {cmd: (20, 18)})
    assert incomplete == [] and gaps == [f"{cmd}: 2 of 20 steps missing, at t = 0.008-0.010 s",
                                         f"{cmd}: the bag holds 18 of the 20 messages published"]
    assert find_gaps(stamps, period, {})[0] == [f"{cmd}: 2 of 20 steps missing, at t = 0.008-0.010 s"]


def test_a_run_whose_bag_lacks_published_messages_exits_nonzero_naming_them(tmp_path, capsys):
    from heli_bringup.orchestrate import check_recording
    from heli_nodekit.exit_codes import Exit

    w = BagWriter(tmp_path / "bag")
    h = w.add_topic(TOPICS["joint_states"], "sensor_msgs/msg/JointState", [])
    for k in range(3):
        w.write(h, k, k, b"\x00\x01\x00\x00" + bytes(8))
    w.add_metadata(COUNTS_RECORD, {TOPICS["joint_states"]: "5 3", TOPICS["reference"]: "4 4"})
    w.close()
    assert check_recording(tmp_path / "bag") == Exit.LOST
    err = capsys.readouterr().err
    assert "lacks 2 published messages: /heli/joint_states 2 of 5" in err and "/heli/reference" not in err


def _set(probe, name, value):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    client = probe.node.create_client(SetParameters, "/heli_controller/set_parameters")
    req = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=value))])
    result = probe.call(client, req, timeout=20.0, resend=2.0).results[0]  # a lost request is asked again
    assert result.successful, result.reason


def test_rerun_reproduces_a_run_with_two_live_parameter_changes(tmp_path):
    from heli_bringup.bag_tools import parameter_timeline, rerun

    bag = tmp_path / "bag"
    g = Graph("--realtime", "--duration", "8", "--record", str(bag), domain=BASE_DOMAIN)
    probe = RosProbe("live_changes_probe", domain=BASE_DOMAIN)
    try:
        g.wait_for("starting (real time", timeout=90)  # the plant's first step (graph up can be seconds before)
        time.sleep(2.0)
        _set(probe, "k1", [12.0, 11.0])
        time.sleep(2.0)
        _set(probe, "kc", [0.36, 0.27])
        assert g.proc.wait(60) == 0, g.output()[-3000:]
    finally:
        probe.close()
        g.stop()
    out = g.output()  # each change answered on its own line, the status line showing its effect (issue 34)
    assert "heli: heli_controller applied k1 = [12.0, 11.0] at t = " in out, out[-3000:]
    assert "heli: heli_controller applied kc = [0.36, 0.27] at t = " in out and "since kc = [0.36, 0.27]: " in out
    status = [line for line in out.splitlines() if line.startswith("heli: t = ")]
    assert status and all(a != b for a, b in zip(status, status[1:])), status[-3:]  # the final one said once
    timeline = parameter_timeline(bag)
    assert [list(c) for _ns, c in timeline] == [["k1"], ["kc"]], timeline
    assert 0.5e9 < timeline[0][0] < timeline[1][0] < 8.0e9
    r = rerun(bag, [], None)
    assert [t for t, _c in r.timeline] == [ns * 1e-9 for ns, _c in timeline]
    assert max(row["max_abs_diff"] for row in r.rows) < 1e-6, r.rows
    # the same rerun with both parameters held at their start values: far from the recorded commands
    held = rerun(bag, ["heli_controller.k1=[10.0,10.0]", "heli_controller.kc=[0.368,0.281]"], None)
    assert [name for _t, name in held.overridden] == ["k1", "kc"]
    assert max(row["max_abs_diff"] for row in held.rows) > 0.05, held.rows
    p = _heli(["rerun", str(bag), "--out", str(tmp_path / "rr")])
    assert p.returncode == 0 and "recorded live change applied at t = " in p.stdout and "k1=[12.0, 11.0]" in p.stdout
    doc = json.loads((tmp_path / "rr" / "metrics.json").read_text())["runs"][0]
    assert [c["values"] for c in doc["live_changes"]] == [{"k1": [12.0, 11.0]}, {"kc": [0.36, 0.27]}]
    assert np.isfinite(doc["metrics"]["max_abs_diff_pitch"])
    # the report flags both changes and the window asked beyond the run's end (issue 34)
    p = _heli(["report", str(bag), "--out", str(tmp_path / "rp"), "--window", "5:30"])
    assert p.returncode == 0, p.stdout + p.stderr
    verdict = p.stdout[p.stdout.index("summary over [5, 8] s"):]
    assert "IRLC: live change at t = " in verdict and "k1 = [12.0, 11.0]" in verdict and "kc = [0.36, 0.27]" in verdict
    assert "IRLC: window [5, 30] s clipped to the run's end, 8.00 s" in verdict
    notes = json.loads((tmp_path / "rp" / "metrics.json").read_text())["runs"][0]["notes"]
    assert sum("live change" in n for n in notes) == 2
    # a second rerun never overwrites the first: BAG/rerun-annc, then BAG/rerun-annc-2 (issue 34)
    for _ in range(2):
        assert _heli(["rerun", str(bag), "--controller", "annc"]).returncode == 0
    assert all((bag / d / "metrics.json").is_file() for d in ("rerun-annc", "rerun-annc-2"))


def test_a_5_s_run_has_no_30_s_window():
    """Windows follow the run: a 5 s run is too short for [5, T] and [10, T] (under 1 s), so its table has
    the whole run [0, 5] and nothing labelled 30; chosen windows are clipped to the run."""
    from heli_bringup.tables import format_table
    from heli_control.experiment import Scenario, metrics, run

    tr = run("pd", Scenario(duration=5.0))
    m = metrics(tr)
    assert m["windows"] == [[0.0, 5.0]] and m["steps_0_5"] == 2501
    text = format_table([m])
    assert "[0, 5] s" in text and "30" not in text and not any("30" in k for k in m)
    clipped = metrics(tr, windows=[(2.0, 30.0), (4.5, None)])
    assert clipped["windows"] == [[2.0, 5.0]]  # [4.5, 5] is under 1 s: left out
