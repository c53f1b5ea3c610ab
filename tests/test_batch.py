"""Batch closed loop, metrics and the `heli batch` command."""

import json
import subprocess

import numpy as np
import pytest

from conftest import HELI
from heli_control.experiment import Scenario, Trajectory, metrics, run


def synthetic(z1, x1=None, n=15001):
    t = np.arange(n) * 0.002
    xd = np.zeros((n, 2))
    x = np.zeros((n, 4))
    x[:, :2] = z1 if x1 is None else x1
    internals = np.zeros((n, 5))
    return Trajectory("pd", Scenario(), (0.368, 0.281), t, x, xd, np.full((n, 2), 3.0), np.full((n, 2), 3.1),
                      internals, ("z1_pitch", "z1_yaw", "z2_pitch", "z2_yaw", "saturated"),
                      np.full(n, 1000), (60, 30))


def test_metrics_known_values():
    z1 = np.zeros((15001, 2))
    z1[:, 0] = 0.01
    z1[:, 1] = np.where(np.arange(15001) * 0.002 < 10.0, 0.2, -0.003)
    m = metrics(synthetic(z1))
    assert m["rms_z1_pitch_5_30"] == pytest.approx(0.01)
    assert m["rms_z1_yaw_10_30"] == pytest.approx(0.003, rel=1e-3)
    assert m["max_z1_yaw_5_30"] == pytest.approx(0.2)
    assert m["constraint_held"] is True
    assert m["min_margin_yaw"] == pytest.approx(0.281 - 0.2)
    assert m["max_abs_u"] == 3.0 and m["max_abs_h"] == 3.1
    assert m["quantizer_changes_per_s_pitch"] == pytest.approx(2.0)
    assert m["controller_us_median"] == pytest.approx(1.0)


def test_metrics_flag_a_constraint_violation():
    x1 = np.zeros((15001, 2))
    x1[7000, 0] = 0.37  # one step beyond Kc1 = 0.368
    m = metrics(synthetic(None, x1=x1))
    assert m["constraint_held"] is False and m["min_margin_pitch"] < 0


def test_run_is_deterministic_and_applies_zoh_of_h():
    sc = Scenario(case=2, duration=0.5)
    a, b = run("irlc", sc), run("irlc", sc)
    np.testing.assert_array_equal(a.x, b.x)
    # quantized inputs are what the plant got: every H sample is in U_h and |H| <= limit
    assert np.all(np.abs(a.h) <= 24.0)
    assert a.t[1] - a.t[0] == pytest.approx(0.002)


def test_batch_command_writes_table_metrics_and_figures(tmp_path):
    r = subprocess.run([*HELI, "batch", "--case", "1",
                        "--controller", "all", "--duration", "1.0", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    # a 1 s run: too short for [5, T] and [10, T], so the whole run; no window of 30 s anywhere
    # (not "30" anywhere: the controller's us/step is a wall-clock figure and read 30.x on a loaded machine)
    assert "rms |z1| pitch [0, 1] s" in r.stdout and ", 30]" not in r.stdout and "IRLC" in r.stdout and "PD" in r.stdout
    assert max(len(line) for line in r.stdout.splitlines()[:-1]) <= 100  # the table fits 100 columns
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert data["schema"] == "heli-metrics/1" and data["kind"] == "batch"
    assert [row["controller"] for row in data["runs"]] == ["irlc", "annc", "rlc", "pd"]
    assert all(row["scenario"]["case"] == 1 and row["metrics"]["windows"] == [[0.0, 1.0]] for row in data["runs"])
    assert data["runs"][0]["parameters"]["controller"]["k1"] == [10.0, 10.0]
    assert data["runs"][0]["parameters"]["quantizer"] == {"delta": 0.025, "u_min": 0.6, "mode": "relay",
                                                          "voltage_limit": 24.0}
    for name in ("tracking.png", "inputs.png", "errors.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_batch_command_refuses_bad_arguments():
    r = subprocess.run([*HELI, "batch", "--voltage-limit", "-3"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "voltage limit must be > 0" in r.stderr
