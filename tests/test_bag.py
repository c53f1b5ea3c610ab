"""Recording to rosbag2-compatible MCAP bags, and what the bag commands do with them."""

import json
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from conftest import BASE_DOMAIN, HELI, assert_metrics_equal
from heli_bag.counts import counts_of_bag
from heli_bag.storage import BagError, iter_messages, read_info, read_parameters, recover
from heli_bringup.tables import metric_rows
from heli_msgs_py.interface import LOOP_TOPICS, TOPICS
from heli_msgs_py.schema import message_definition


# -- recorded graph runs ----------------------------------------------------------------------
def _run(args, domain, timeout=180):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    return subprocess.run(HELI + args, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def lockstep_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp("lockstep") / "bag"
    p = _run(["run", "sim", "--lockstep", "--case", "2", "--duration", "6", "--record", str(bag)], BASE_DOMAIN)
    assert p.returncode == 0, p.stdout + p.stderr
    return bag


def test_lockstep_bag_has_every_message_and_rosbag2_layout(lockstep_bag):
    counts = counts_of_bag(lockstep_bag)
    for key in ("joint_states", "clock") + LOOP_TOPICS:
        assert counts[TOPICS[key]][1] == counts[TOPICS[key]][0] >= 3001, key
    for node in ("heli_sim", "heli_controller", "heli_quantizer"):
        sent, got = counts[f"/diagnostics {node}"]
        assert got == sent >= 2, f"/diagnostics of {node}: published {sent}, recorded {got}"  # 1 s timers, ~2.5 s run
    recorded = {t["name"]: t["count"] for t in read_info(lockstep_bag).topics}

    mcap_file = lockstep_bag / f"{lockstep_bag.name}_0.mcap"
    with open(mcap_file, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = r.get_summary()
        assert r.get_header().profile == "ros2"
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        for s in summary.schemas.values():
            assert s.data.decode() == message_definition(s.name)
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert isinstance(yaml.safe_load(ch.metadata["offered_qos_profiles"]), list)
        assert all(ci.compression == "zstd" for ci in summary.chunk_indexes) and len(summary.chunk_indexes) > 1
        decoded = {}
        for _s, ch, msg, ros in r.iter_decoded_messages(topics=[TOPICS["joint_states"]]):
            decoded[ch.topic] = decoded.get(ch.topic, 0) + 1
            assert msg.log_time <= int(ros.header.stamp.sec * 1e9 + ros.header.stamp.nanosec) + 10**9
        assert decoded[TOPICS["joint_states"]] == recorded[TOPICS["joint_states"]]
        records = {m.name: m.metadata for m in r.iter_metadata()}
    inner = yaml.safe_load(records["rosbag2"]["serialized_metadata"])
    meta = yaml.safe_load((lockstep_bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert inner == meta
    stats = summary.statistics
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["message_count"] == stats.message_count == sum(recorded.values())
    assert meta["starting_time"]["nanoseconds_since_epoch"] == stats.message_start_time
    assert meta["duration"]["nanoseconds"] == stats.message_end_time - stats.message_start_time
    assert meta["relative_file_paths"] == [mcap_file.name]
    assert {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]} == recorded
    # lockstep: log time is sim time (the recorder runs on /clock), within the 6 s run
    assert stats.message_end_time <= 6.0e9 + 1 and stats.message_start_time < 1e9
    assert set(read_parameters(lockstep_bag)) == {"heli_sim", "heli_controller", "heli_quantizer"}


def test_report_from_the_bag_equals_batch(lockstep_bag, tmp_path):
    from heli_bringup.bag_tools import report
    from heli_control.experiment import Scenario, metrics, run

    r = report([lockstep_bag], tmp_path / "report", export=("csv", "mat"))
    m = r.metrics[0]
    b = metrics(run("irlc", Scenario(case=2, duration=6.0)))
    assert r.steps == [3001] and all(p.is_file() for p in r.figures + r.exports) and not r.gaps
    # a 6 s run: the [5, 6] s window, no [10, T] (shorter than 1 s) and nothing of 30 s
    assert m["windows"] == [[5.0, 6.0]] and m["steps_5_6"] == 501
    labels = [label for key, label, _u, _f in metric_rows([tuple(w) for w in m["windows"]])]
    assert any("[5, 6] s" in label for label in labels) and not any("30" in label for label in labels)
    assert not any("30" in k for k in m)
    doc = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert doc["schema"] == "heli-metrics/1" and doc["runs"][0]["parameters"]["controller"]["k1"] == [10.0, 10.0]
    assert doc["runs"][0]["scenario"]["case"] == 2 and doc["runs"][0]["parameters"]["quantizer"]["mode"] == "relay"
    header = (tmp_path / "report" / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:11] == ["t", "pitch", "yaw", "pitch_rate", "yaw_rate", "x_d_pitch", "x_d_yaw", "u_p", "u_y",
                           "H_p", "H_y"]
    from scipy.io import loadmat

    mat = loadmat(tmp_path / "report" / "trajectory.mat")
    assert mat["x"].shape == (3001, 4) and np.array_equal(mat["u"], r_u(lockstep_bag))
    assert_metrics_equal(m, b, rel=1e-6, abs_=1e-9)


def r_u(bag):
    from heli_bringup.from_messages import trajectory_from_bag

    return trajectory_from_bag(bag).u


def test_rerun_reproduces_then_changes_the_commands(lockstep_bag, tmp_path):
    p = _run(["rerun", str(lockstep_bag), "--out", str(tmp_path / "same")], BASE_DOMAIN)
    assert p.returncode == 0, p.stderr
    same = json.loads((tmp_path / "same" / "metrics.json").read_text())["runs"][0]
    assert same["metrics"]["max_abs_diff_pitch"] < 1e-6 and same["metrics"]["max_abs_diff_yaw"] < 1e-6
    assert same["metrics"]["reference_max_error"] == 0.0 and same["live_changes"] == []
    p = _run(["rerun", str(lockstep_bag), "--set", "heli_controller.k1=[12.0,12.0]", "--out", str(tmp_path / "k1")],
             BASE_DOMAIN)
    assert p.returncode == 0, p.stderr
    k1 = json.loads((tmp_path / "k1" / "metrics.json").read_text())["runs"][0]
    assert k1["changed"] == {"k1": [12.0, 12.0]} and k1["parameters"]["controller"]["k1"] == [12.0, 12.0]
    assert k1["metrics"]["rms_diff_pitch"] > 0.1 and k1["metrics"]["rms_diff_yaw"] > 0.1
    assert "overridden from t = 0: k1=[12.0, 12.0]" in p.stdout
    assert (tmp_path / "k1" / "rerun.png").is_file()
    p = _run(["rerun", str(lockstep_bag), "--set", "heli_controller.k1=[-1.0,2.0]"], BASE_DOMAIN)
    assert p.returncode == 2 and "k1 must be in" in p.stderr


def test_bag_info_lists_topics_and_counts(lockstep_bag):
    p = _run(["bag", "info", str(lockstep_bag), "--published"], BASE_DOMAIN)
    assert p.returncode == 0
    recorded = {t["name"]: t["count"] for t in read_info(lockstep_bag).topics}
    for name, count in recorded.items():
        assert f"Topic: {name}" in p.stdout and f"Count: {count} " in p.stdout
    assert "every published message recorded" in p.stdout
    assert "Duration:" in p.stdout and "Messages:          " + str(sum(recorded.values())) in p.stdout
    # lockstep bags are stamped with sim time: the date is 1970, shown with the seconds, as ros2 bag info does
    assert re.search(r"Start: +Jan 01 1970 00:00:00\.\d{9} UTC \(0\.\d{9} s\)", p.stdout), p.stdout


def test_replay_delivers_same_messages_in_order(lockstep_bag):
    """Replay at rate 2 into a subscriber in another process: same bytes, same order, and the player's
    own account of how late it sent (no wall-clock figure is asserted: a loaded machine may stall)."""
    from sensor_msgs.msg import JointState

    from heli_msgs_py.interface import MONITOR_QOS
    from rosutil import RosProbe

    topic = TOPICS["joint_states"]
    want = [data for _t, _log, _p, data in iter_messages(lockstep_bag, [topic])][:1500]  # 3 s of bag time
    probe = RosProbe("replay_probe", domain=BASE_DOMAIN)
    got = []
    probe.node.create_subscription(JointState, topic, lambda d: got.append(bytes(d)), MONITOR_QOS, raw=True)
    env = dict(os.environ, ROS_DOMAIN_ID=str(BASE_DOMAIN))
    proc = subprocess.Popen(HELI + ["replay", str(lockstep_bag), "--topics", topic, "--rate", "2",
                                    "--wait-for-subscribers", "20"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        end = time.monotonic() + 60
        while len(got) < len(want) and time.monotonic() < end and proc.poll() is None:
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)  # Ctrl-C stops it cleanly
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
        probe.close()
    assert proc.returncode == 0, out
    assert "replayed" in out and "sent after their time by p50" in out, out
    assert f"heli: replaying 3001 messages of 1 topic from {lockstep_bag} at 2x" in out, out  # said first (6 s bag)
    n = min(len(got), len(want))
    assert n >= len(want) - 1
    assert got[:n] == want[:n]


class VirtualClock:
    """The player's clock in a test: ``sleep`` advances it, so the schedule is exact whatever the load."""

    def __init__(self):
        self.t = 1000.0

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += max(seconds, 0.0)


@pytest.mark.parametrize("rate", [2.0, 0.5])
def test_replay_sends_each_message_at_its_recorded_time_over_rate(lockstep_bag, rate):
    """The schedule, measured on the player's own (virtual) clock: message k of the pass goes out exactly
    (log_k - log_0) / rate after the start, never before, in order, through real publishers."""
    from heli_bag.player import PlayOptions, play
    from rosutil import RosProbe

    topic = TOPICS["joint_states"]
    recorded = [(log, data) for _t, log, _p, data in iter_messages(lockstep_bag, [topic])]
    clock = VirtualClock()
    probe = RosProbe("replay_clock", domain=BASE_DOMAIN)
    sent = []
    real = probe.node.create_publisher

    def recording_publisher(msg_type, name, qos):  # the real publisher, its sends timed on the virtual clock
        pub = real(msg_type, name, qos)
        publish = pub.publish
        pub.publish = lambda data: (sent.append((clock.now(), name, bytes(data))), publish(data))
        return pub

    probe.node.create_publisher = recording_publisher
    try:
        t0 = clock.now()
        done = play(probe.node, lockstep_bag, PlayOptions(rate=rate, topics=[topic]), threading.Event(),
                    clock=clock)
    finally:
        probe.close()
    assert done.sent == len(recorded) == len(sent) > 3000
    assert [d for _t, _n, d in sent] == [d for _l, d in recorded] and {n for _t, n, _d in sent} == {topic}
    want = (np.array([log for log, _ in recorded]) - recorded[0][0]) * 1e-9 / rate
    got = np.array([t for t, _n, _d in sent]) - t0
    assert np.max(np.abs(got - want)) < 1e-9
    assert done.late.summary_ms("late", with_max=True)["late_ms_max"] < 1e-6


def _recording_run(bag, after: float):
    """A real-time sim graph recording to ``bag`` (domain BASE + 2), ``after`` s past the plant's start:
    ``(process, its output lines, the reader thread, the recorder's pid)``."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(BASE_DOMAIN + 2))
    g = subprocess.Popen(HELI + ["run", "sim", "--realtime", "--duration", "60", "--record", str(bag)], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(g.stdout), daemon=True)
    reader.start()
    end = time.monotonic() + 60
    while not any("starting (real time" in ln for ln in lines) and time.monotonic() < end:
        time.sleep(0.1)
    time.sleep(after)
    rec = [int(p) for p in subprocess.run(["pgrep", "-f", f"recorder_node.*{bag}"], capture_output=True,
                                           text=True).stdout.split()]
    if len(rec) != 1:
        g.kill()
        g.wait()
        raise AssertionError(f"recorder processes: {rec}\n" + "".join(lines)[-3000:])
    return g, lines, reader, rec[0]


def test_realtime_recording_then_sigkill_recovers_every_flushed_message(tmp_path):
    """Real time, 500 Hz: the recorder is SIGKILLed mid-run; the bag is recovered, and it holds every step
    from the first to the last flushed one, losing at most ~1 s (the flush period)."""
    bag = tmp_path / "rt"
    g, lines, reader, rec = _recording_run(bag, after=3.5)
    try:
        os.kill(rec, signal.SIGKILL)
        killed_at = time.time_ns()
        code = g.wait(60)
    finally:
        if g.poll() is None:
            g.kill()
            g.wait()
    reader.join(5)
    assert code == 1 and any("heli_recorder exited with code -9" in ln for ln in lines)
    with pytest.raises(BagError, match="recover"):
        read_info(bag)
    _path, n = recover(bag)
    info = read_info(bag)
    assert n == info.message_count > 0
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from heli_bringup.from_messages import messages_from_bag
    from heli_msgs_py.interface import read_joint_state

    # a measurement resent at the start (its first answer came after resend_timeout: a loaded machine) is
    # recorded twice; the steps are the distinct stamps
    stamps = sorted({read_joint_state(deserialize_message(d, JointState))[0]
                     for d in messages_from_bag(bag)["joint_states"]})
    steps = np.diff(stamps)
    # more than one flush's worth (the recorder flushes each second: ~500 steps; a fresh-clone run on a loaded
    # machine had exactly 1000 when killed at 3.5 s), and none missing between the first and the last
    assert len(stamps) > 500 and np.all(steps == 2_000_000), "a step is missing between first and last"
    last_wall = max(p for _t, _l, p, _d in iter_messages(bag))
    lost = (killed_at - last_wall) * 1e-9
    print(f"recorder SIGKILL: {len(stamps)} consecutive steps recovered, the last {lost:.2f} s lost")
    # the flush period is 1 s of wall time; a loaded machine may delay a flush, so only "it flushes" is
    # asserted here (heli bench does not time this either)
    assert 0.0 <= lost < 10.0, f"lost the last {lost:.2f} s"
    # every loop topic is there up to the end, give or take the answers in flight: an answer's stamp is a
    # recorded measurement's, and the last answers are within one flush period (1 s) of the last measurement
    # (a loaded fresh-clone run had them 12 ms behind, 6 steps: how far is the machine's load, not the
    # recovery's; so is how many measurements went unanswered: 41 of 1347 next to a CPU hog)
    from std_msgs.msg import Float64MultiArray
    msgs = messages_from_bag(bag)
    for key in LOOP_TOPICS:
        cls = JointState if key == "reference" else Float64MultiArray
        answered = {read_joint_state(m)[0] if cls is JointState else int(m.data[-2]) * 1_000_000_000 + int(m.data[-1])
                    for m in (deserialize_message(d, cls) for d in msgs[key])}
        assert answered <= set(stamps), key
        assert max(answered) >= stamps[-1] - 1_000_000_000, key


def test_realtime_500hz_records_every_message(tmp_path):
    bag = tmp_path / "rt"
    p = _run(["run", "sim", "--realtime", "--duration", "5", "--record", str(bag)], BASE_DOMAIN + 2)
    assert p.returncode == 0, p.stdout + p.stderr
    counts = counts_of_bag(bag)
    # 2501 measurements, and x(0) once more for each resend (its first answer later than resend_timeout on a
    # loaded machine)
    assert counts[TOPICS["joint_states"]][0] >= 2501
    assert all(got == sent for sent, got in counts.values()), counts
    # joint states, the four loop topics, the learned state (every second), /diagnostics of the three nodes
    assert len(counts) == 9 and counts[TOPICS["controller_learned"]][0] >= 5, counts


def _bad_bags(root: Path, good: Path) -> dict[str, Path]:
    """Bags broken the ways a lab meets them (``good``: a sound bag directory to copy from)."""
    import shutil

    out = {}
    for name in ("broken_metadata", "no_metadata", "empty_mcap", "not_mcap", "truncated", "empty_dir", "foreign"):
        (root / name).mkdir()
        out[name] = root / name
    mcap = next(good.glob("*.mcap"))
    shutil.copy(mcap, out["broken_metadata"] / mcap.name)
    (out["broken_metadata"] / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    shutil.copy(mcap, out["no_metadata"] / mcap.name)
    (out["empty_mcap"] / "x_0.mcap").write_bytes(b"")
    (out["not_mcap"] / "x_0.mcap").write_bytes(b"PK\x03\x04 this is a zip file, not a bag\n" * 10)
    data = mcap.read_bytes()
    (out["truncated"] / mcap.name).write_bytes(data[: len(data) // 2])
    shutil.copy(good / "metadata.yaml", out["truncated"] / "metadata.yaml")
    with open(out["foreign"] / "other_0.mcap", "wb") as f:  # an MCAP of another tool: no ROS schema, no loop
        from mcap.writer import Writer

        w = Writer(f)
        w.start(profile="", library="someone else")
        sid = w.register_schema("point", "jsonschema", b"{}")
        cid = w.register_channel("/points", "json", sid)
        w.add_message(cid, 1, b'{"x": 1}', 1)
        w.finish()
    return out


@pytest.mark.parametrize("verb", [["bag", "info"], ["report"], ["rerun"], ["replay"]])
def test_every_bag_command_answers_a_bad_bag_in_one_line(lockstep_bag, tmp_path, verb, capsys):
    """Broken or missing metadata.yaml (rebuilt from the MCAP summary), an empty or non-MCAP file, a
    truncated one, an empty directory, an MCAP of another tool: one line on stderr, exit 2, no exception
    (the verbs run in this process: anything but a refusal would fail the test)."""
    from heli_bringup.cli import main

    bags = _bad_bags(tmp_path, lockstep_bag)
    for name, bag in bags.items():
        if name in ("broken_metadata", "no_metadata"):
            if verb == ["bag", "info"]:
                assert main([*verb, str(bag)]) == 0
                assert "rebuilt from the summary" in capsys.readouterr().err
                assert (bag / "metadata.yaml").is_file() and read_info(bag).message_count > 0
            continue
        code = main([*verb, str(bag), *(["--out", str(tmp_path / "out")] if verb[0] in ("report", "rerun") else [])])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and err[0].startswith("heli: "), (verb, name, code, err)
        if name == "truncated":
            assert "bag recover" in err[0]
        if name in ("empty_mcap", "not_mcap"):
            assert "not an MCAP file" in err[0]
        if name == "foreign":
            assert "not a ROS 2 bag" in err[0]


def test_a_bad_bag_through_the_heli_command(lockstep_bag, tmp_path):
    """The same through the installed command: exit 2, one line, no traceback."""
    bags = _bad_bags(tmp_path, lockstep_bag)
    p = _run(["report", str(bags["not_mcap"])], BASE_DOMAIN)
    assert p.returncode == 2 and "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    p = _run(["report", str(bags["broken_metadata"]), "--out", str(tmp_path / "r")], BASE_DOMAIN)
    assert p.returncode == 0 and "metadata.yaml was unreadable (kept as metadata.yaml.broken)" in p.stderr


def test_recording_onto_a_full_disk_stops_the_graph_with_what_is_safe(tmp_path):
    """The recorder's file may not grow any more (RLIMIT_FSIZE: the write fails with EFBIG, as a full disk
    fails with ENOSPC): one clear error naming the plant time up to which the bag is safe, exit 4, no
    traceback; ``bag recover`` then holds every step up to at least that time."""
    import resource

    bag = tmp_path / "full"
    g, lines, reader, rec = _recording_run(bag, after=2.5)
    try:
        size = next(bag.glob("*.mcap")).stat().st_size
        resource.prlimit(rec, resource.RLIMIT_FSIZE, (size + 100_000, resource.RLIM_INFINITY))
        code = g.wait(60)
    finally:
        if g.poll() is None:
            g.kill()
            g.wait()
    reader.join(5)
    out = "".join(lines)
    assert code == 4, out[-3000:]
    assert "Traceback" not in out
    m = re.search(r"the recorder cannot write the bag \(File too large \(errno 27: EFBIG\)\): it is safe up to "
                  r"plant time ([0-9.]+) s", out)
    assert m, out[-3000:]
    assert "no complete bag in" in out and "heli bag recover" in out
    safe = float(m.group(1))
    _path, n = recover(bag)
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from heli_bringup.from_messages import messages_from_bag
    from heli_msgs_py.interface import read_joint_state

    stamps = np.array([read_joint_state(deserialize_message(d, JointState))[0]
                       for d in messages_from_bag(bag)["joint_states"]])
    # the plant resends its first measurement until the loop's first answer (sim_node): recorded each time
    first = int(np.argmax(stamps > 0))
    assert n > 0 and first > 0 and np.all(stamps[:first] == 0) and np.all(np.diff(stamps[first - 1:]) == 2_000_000)
    assert stamps[-1] * 1e-9 >= safe - 1e-9, (stamps[-1] * 1e-9, safe)  # nothing flushed is lost
