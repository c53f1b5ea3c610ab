"""scripts/heli bench: the verdicts and the table from a result, and the round-trip probe (no timing asserted)."""

import copy
import os

import pytest

from heli_bringup import bench
from heli_bringup.bench.batch import spread
from heli_bringup.bench.runs import median_of
from heli_bringup.bench.soak import per_minute


def _graph(steps=500.0, fresh=99.7, jitter=0.1):
    return {"exit_code": 0, "steps_per_s": steps, "fresh_pct": fresh, "period_ms_p50": 2.0,
            "period_ms_p99": 2.0 + jitter, "period_ms_max": 3.0, "jitter_ms_p99": jitter, "latency_ms_p50": 1.0,
            "latency_ms_p99": 1.5, "cpu_pct": {"heli_sim": 20.0}}


RESULT = {
    "machine": {"cpus": 2}, "duration_s": 4.0, "quick": True,
    "controllers": {"irlc": {"p50_us": 17.0, "p99_us": 33.0}, "pd": {"p50_us": 9.0, "p99_us": 18.0}},
    "batch": {"batch_30s_s": spread([0.09, 0.08, 0.12]), "loop_step_us": spread([6.0, 5.5, 8.0]),
              "irlc_step_us": spread([5.0, 4.5, 6.0]), "python_loop_step_us": spread([30.0, 33.0]),
              "sweep": {"jobs": 120, "failed": 0, "wall_s": 12.0, "runs_per_s": 10.0, "study_jobs": 520,
                        "study_s": 52.0, "projected": True}},
    "dds_round_trip": {"round_trips": 100, "rtt_us_p50": 300.0, "rtt_us_p99": 450.0,
                       "lockstep_ceiling_steps_per_s": 2222.0},
    "dds_ring": {"round_trips": 100, "rtt_us_p50": 400.0, "rtt_us_p99": 700.0, "steps_per_s": 2500.0},
    "realtime_500_separate": {**_graph(), "fresh_pct_runs": [99.6, 99.7, 99.8]}, "realtime_500_composed": _graph(),
    "realtime_1000_separate": _graph(1000.0, 98.0), "realtime_1000_composed": _graph(1000.0, 100.0),
    "lockstep_separate": {**_graph(1200.0, 100.0), "ratio_to_real_time": 2.4, "plant_time_s": 12.0},
    "lockstep_composed": {**_graph(5200.0, 100.0), "ratio_to_real_time": 10.4, "plant_time_s": 40.0},
    "recorder_500": {**_graph(), "cpu_pct": {"heli_sim": 20.0, "heli_recorder": 9.0},
                     "published_recorded": {"/heli/joint_states": [2001, 2001]}, "lost": 0},
    "live_500_separate": {**_graph(500.0, 99.5), "cpu_pct": {"heli_sim": 20.0, "heli_foxglove": 8.2},
                          "fresh_pct_runs": [99.4, 99.5, 99.6],
                          "client": {"channels": 8, "messages": 50000, "bytes_per_s": 147700.0}},
    "recorded_lockstep_composed": {**_graph(1400.0, 100.0), "published_recorded": {"/heli/joint_states": [4001, 4001]},
                                   "lost": 0, "plant_time_s": 8.0, "wall_s": 9.5},
    "recorded_lockstep_composed_unpaced": {**_graph(9000.0, 100.0), "lost": 0, "plant_time_s": 8.0, "wall_s": 10.5,
                                           "published_recorded": {"/heli/joint_states": [4001, 4001]}},
    "hardware_separate": _graph(500.0, 88.0), "hardware_composed": _graph(500.0, 100.0),
    "hardware_separate_recorded": {**_graph(500.0, 97.5), "lost": 0, "published_recorded": {}},
    "hardware_composed_recorded": {**_graph(500.0, 99.9), "latency_ms_p99": 0.6, "lost": 0, "published_recorded": {},
                                   "budget_ms": {"published_ms_p50": 0.05, "published_ms_p99": 0.1,
                                                 "published_ms_max": 0.4, "answered_ms_p50": 0.3,
                                                 "answered_ms_p99": 0.6, "answered_ms_max": 2.0,
                                                 "written_ms_p50": 0.35, "written_ms_p99": 0.7, "written_ms_max": 2.1}},
    "hardware_composed_recorded_rt": {**_graph(500.0, 99.8), "latency_ms_p99": 0.5, "lost": 0,
                                      "published_recorded": {}},
    "hardware_split_recorded": {**_graph(500.0, 96.0), "lost": 0},
}
SPLIT = "two hosts (split hardware graph + recorder): fresh within 2 points of the one-host separate graph, no losses"


def test_verdicts_follow_the_targets():
    v = bench.verdicts(RESULT)
    met = {name for name, (_value, ok) in v.items() if ok}
    assert {n for n in v if n.startswith("lockstep")} == set(v) - met  # the two lockstep figures miss here
    worse = copy.deepcopy(RESULT)
    worse["realtime_500_separate"]["fresh_pct"] = 99.4
    worse["recorder_500"]["lost"] = 3
    del worse["controllers"]["irlc"]
    v = bench.verdicts(worse)
    assert not v["500 Hz separate: fresh >= 99.5 %, p99 jitter <= 0.5 ms"][1]
    assert v["recorder: no losses"] == ("3 lost", False)
    assert v["IRLC step <= 30 us (p50)"] == ("n/a", False)  # a missing figure is not a pass
    worse["recorded_lockstep_composed"]["lost"] = 7
    assert bench.verdicts(worse)["recorded composed lockstep: no losses"] == ("7 lost at 1400 steps/s", False)
    ring = "lockstep separate >= 60 % of the round-trip ceiling (same bench run: the loop's ring, measured)"
    assert v[ring] == ("1200 steps/s = 48 % of 2500 (54 % of the ping-pong's 1 / (1.5 RTT) = 2222)", False)
    worse["dds_ring"]["steps_per_s"] = 1900.0  # judged against the measured ring, not the ping-pong's figure
    assert bench.verdicts(worse)[ring] == ("1200 steps/s = 63 % of 1900 (54 % of the ping-pong's 1 / (1.5 RTT) = "
                                           "2222)", True)
    assert v["live view: fresh within 0.5 points of the run without it (500 Hz separate, one client on every "
             "channel)"] == ("99.50 % against 99.40 %", True)
    worse["live_500_separate"]["fresh_pct"] = 98.8
    assert not bench.verdicts(worse)["live view: fresh within 0.5 points of the run without it (500 Hz separate, "
                                     "one client on every channel)"][1]
    assert v[SPLIT] == ("96.00 % against 97.50 %, 0 lost", True)
    worse["hardware_split_recorded"]["fresh_pct"] = 95.4
    assert not bench.verdicts(worse)[SPLIT][1]
    worse["hardware_split_recorded"] = {"skipped": "network namespaces need root"}
    assert bench.verdicts(worse)[SPLIT] == ("n/a", False)  # skipped is not met
    assert "hardware_split_recorded            skipped: network namespaces need root" in bench.table(worse)
    worse["recorder_500"]["cpu_pct"]["heli_recorder"] = 12.5
    assert bench.verdicts(worse)["recorder at 500 Hz, every topic: <= 10 % of a core"] == ("12.5 %", False)


def test_the_batch_rows_judge_the_median_the_loop_against_the_step_and_the_study_s_time():
    batch, loop = "30 s batch (the compiled loop) <= 0.1 s (median of 5)", \
        "loop step: the whole compiled loop <= 1.5 x the IRLC step alone (medians)"
    study = "sweep: the robustness study's 520 runs of 30 s <= 60 s (default workers)"
    v = bench.verdicts(RESULT)
    assert v[batch] == ("0.090 s (0.080-0.120)", True)
    assert v[loop] == ("6.00 us against 5.00 us (1.20 x)", True)
    assert v[study] == ("52.0 s (projected from 120 runs), 10.0 runs/s, 0 failed", True)
    worse = copy.deepcopy(RESULT)
    worse["batch"]["batch_30s_s"] = spread([0.12, 0.09, 0.11])
    worse["batch"]["loop_step_us"] = spread([8.0])
    worse["batch"]["sweep"].update(study_s=61.0)
    v = bench.verdicts(worse)
    assert not v[batch][1] and v[loop] == ("8.00 us against 5.00 us (1.60 x)", False) and not v[study][1]
    worse["batch"]["sweep"].update(study_s=40.0, failed=1)
    assert not bench.verdicts(worse)[study][1]  # a failed run is not a throughput
    text = bench.table(RESULT)
    assert "30 s batch run (irlc, compiled loop), median (min-max) of 3: 0.090 (0.080-0.120) s; per step: the " \
           "whole loop 6.00 (5.50-8.00) us, the IRLC update alone 5.00 (4.50-6.00) us, the Python loop 31.50 " \
           "(30.00-33.00) us" in text
    assert "sweep (robustness study, a subset): 120 runs of 30 s in 12.0 s = 10.0 runs/s -> the study's 520 runs " \
           "52.0 s" in text


def test_a_median_row_keeps_every_run_s_losses():
    """A repeated recorded row is its median run, but a loss in any run stays in its ``lost``."""
    runs = [{**_graph(500.0, f), "lost": n} for f, n in ((97.2, 0), (96.1, 4), (98.0, 0))]
    row = median_of(runs)
    assert row["fresh_pct"] == 97.2 and row["fresh_pct_runs"] == [97.2, 96.1, 98.0] and row["lost"] == 4
    assert "lost" not in median_of([_graph(), _graph(), _graph()])


def test_table_has_every_graph_and_target():
    text = bench.table(RESULT)
    for key in ("realtime_500_separate", "realtime_1000_composed", "lockstep_composed", "recorder_500"):
        assert key in text
    assert "NOT MET  lockstep composed >= 8000 steps/s: 5200" in text
    assert "1 / (1.5 RTT) = 2222 steps/s" in text
    assert "the loop's ring, three processes (JointState -> array -> array, the loop's writers, nothing computed): " \
           "p50 400 us, p99 700 us -> lockstep ceiling 2500 steps/s" in text
    assert "realtime_500_separate: fresh % of 3 runs 99.60 / 99.70 / 99.80" in text
    assert "live view (heli_foxglove) at 500 Hz with one client on every channel: 8 channels, 50000 messages, " \
           "148 kB/s served, bridge 8.2 % of a core" in text
    assert "hardware_composed_recorded budget from the sample (p50/p99/max ms): published 0.050/0.100/0.400, " \
           "answered 0.300/0.600/2.000, written 0.350/0.700/2.100" in text
    assert "hardware_split_recorded: driver | controller + quantizer + recorder across a veth pair" in text
    assert "recorded_lockstep_composed: 8 s of plant time in 9.5 s wall (start to end, drain included), loop 1400 " \
           "steps/s, lost 0" in text


def _soak_bag(path):
    """A bag like a soak's: the driver's cumulative fresh/stale reports over 3 minutes of armed time, and
    measurements filling small chunks."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message

    from heli_bag.storage import BagWriter

    w = BagWriter(path, chunk_size=4096)
    diag = w.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", [])
    js = w.add_topic("/heli/joint_states", "sensor_msgs/msg/JointState", [])
    t0 = 1_700_000_000 * 10**9
    # (armed s, fresh, stale): minute 0 ends with 29990/10, minute 1 adds 29970/30, minute 2 adds 14985/15
    for sim_time, fresh, stale in ((0.0, 0, 0), (30.0, 14995, 5), (59.5, 29990, 10), (61.0, 30480, 20),
                                   (119.9, 59960, 40), (150.0, 74945, 55)):
        values = [KeyValue(key="sim_time", value=repr(sim_time)), KeyValue(key="fresh", value=str(fresh)),
                  KeyValue(key="stale", value=str(stale))]
        msg = DiagnosticArray(status=[DiagnosticStatus(name="heli_driver", values=values),
                                      DiagnosticStatus(name="heli_controller", values=values[:1])])
        w.write(diag, t0 + int(sim_time * 1e9), t0, serialize_message(msg))
    for i in range(300):  # two messages a second, 2 kB each: the chunks spread over 150 s
        w.write(js, t0 + i * 500_000_000, t0, os.urandom(2000))
    w.close()


def test_soak_figures_per_minute_from_the_bag(tmp_path):
    _soak_bag(tmp_path / "bag")
    minutes, sizes = per_minute(tmp_path / "bag")
    assert [(m["minute"], m["fresh"], m["stale"]) for m in minutes] == [(0, 29990, 10), (1, 29970, 30), (2, 14985, 15)]
    assert minutes[1]["fresh_pct"] == pytest.approx(99.9)
    assert len(sizes) == 3 and sizes[0] > 200_000 and sizes[2] < sizes[0]  # 120, 120 and 60 messages of 2 kB
    res = {"soak_minutes": 2.5, "exit_code": 0, "wall_s": 160.0, "minutes": minutes, "bag_bytes_per_minute": sizes,
           "rss_mb": {"heli_composed": [80.0, 82.0], "heli_recorder": [60.0, 66.0]}, "lost": 0,
           "rss_growth_pct": {"heli_composed": 2.5, "heli_recorder": 10.0}, "cpu_pct": {"heli_composed": 40.0},
           "latency_ms_p50": 0.2, "latency_ms_p99": 0.5}
    text = bench.soak_table(res)
    assert "met      every minute fresh >= 99.5 %: worst minute 99.90 %" in text
    assert "NOT MET  RSS growth <= 5 % (every process): composed +2.5 %, recorder +10.0 %" in text
    assert "recorder 60.0 -> 66.0" in text and "met      no losses: 0 lost" in text
    res["rss_timeline_mb"] = {"heli_recorder": [[1.0, 60.0], [50.0, 61.0], [70.0, 62.0], [110.0, 63.5], [125.0, 64.0]]}
    assert "RSS MiB of recorder, the last sample of each minute of its life: 61.0 63.5 64.0" in bench.soak_table(res)


def test_a_process_that_has_exited_keeps_the_figures_of_its_life():
    """The soak's "RSS at the end" is the last sample of the living process: a zombie (exited, not yet
    reaped) reads 0 pages and must not count as the end (it read "composed 199.0 -> 0.0 MiB")."""
    import subprocess
    import sys
    import time

    from heli_bringup.orchestrate.children import ProcStats

    stats = ProcStats(started_at=time.monotonic())
    proc = subprocess.Popen([sys.executable, "-c", "import time; b = bytearray(30 << 20); time.sleep(1.0)"])
    try:
        time.sleep(0.6)
        stats.sample(proc.pid)
        alive = stats.rss_mb
        assert alive > 30.0, alive
        while open(f"/proc/{proc.pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z":
            time.sleep(0.05)  # exited; not reaped until wait()
        stats.sample(proc.pid)
        assert stats.rss_mb == alive
    finally:
        proc.wait()
