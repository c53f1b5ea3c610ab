"""Warm starts through the graph (issue 28): the learned state a lockstep run records, carried into the next run;
the warm-started graph run equals the warm-started batch run, and report and rerun know it."""

from __future__ import annotations

import json
import math
import os
import subprocess

from conftest import BASE_DOMAIN, HELI, assert_metrics_equal


def _heli(args, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(BASE_DOMAIN + 2))
    return subprocess.run(HELI + args, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)


def test_a_warm_started_lockstep_run_is_the_warm_started_batch_run(tmp_path):
    from heli_bringup.warm import learned_from_bag
    from heli_control.experiment import Scenario, metrics, run

    first, second = tmp_path / "first", tmp_path / "second"
    r = _heli(["run", "sim", "--composed", "--lockstep", "--duration", "4", "--record", str(first)], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    learned = learned_from_bag(first)  # its last /heli/controller/learned: after the run's last step
    assert learned.t == 4.0 and learned.Wa.shape == (256, 2)
    r = _heli(["run", "sim", "--composed", "--lockstep", "--duration", "4", "--warm-start", str(first), "--record",
               str(second), "--report", "--out", str(tmp_path / "rep")], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "warm start: the controller started from the learned state in" in r.stdout, r.stdout[-2000:]
    (written,) = json.loads((tmp_path / "rep" / "metrics.json").read_text())["runs"]
    m = {k: math.nan if v is None else v for k, v in written["metrics"].items()}
    b = json.loads(json.dumps(metrics(run("irlc", Scenario(case=2, duration=4.0), warm_start=learned)), default=str))
    m.pop("windows"), b.pop("windows")
    assert_metrics_equal(m, b, rel=1e-6, abs_=1e-9)
    cold = metrics(run("irlc", Scenario(case=2, duration=4.0)))
    assert cold["max_abs_u"] != b["max_abs_u"] or cold["rms_z1_pitch_0_4"] != b["rms_z1_pitch_0_4"]
    r = _heli(["rerun", str(second)], tmp_path)  # the rerun starts from the same file: the same commands
    assert r.returncode == 0 and "pitch" in r.stdout, r.stderr[-2000:]
    pitch = next(line for line in r.stdout.splitlines() if line.startswith("pitch")).split()
    assert float(pitch[3]) == 0.0 and float(pitch[4]) == 0.0, r.stdout  # rms diff, max diff
    r = _heli(["batch", "--controller", "irlc", "--duration", "2", "--warm-start", str(first), "--out",
               str(tmp_path / "b")], tmp_path)
    assert r.returncode == 0 and f"warm start from {first} (stamp 4.000 s)" in r.stdout, r.stdout[-2000:]
    r = _heli(["run", "sim", "--composed", "--lockstep", "--duration", "2", "--warm-start", str(first), "--set",
               "heli_controller.actor_counts=[3,3,2,2,2,2]"], tmp_path)
    assert r.returncode == 2 and "actor_counts is [4, 4, 2, 2, 2, 2] there, [3, 3, 2, 2, 2, 2] here" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
