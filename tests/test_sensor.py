"""The sensor model (heli_sim/sensor.py): encoder counts, the period-measuring tachometer, the delay line,
and the chatter metrics that show what they do to the command."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heli_control.experiment import Scenario, chatter, metrics, run
from heli_sim.presets import sensor_model
from heli_sim.sensor import ENCODER_COUNTS, SENSORS, Sensor, SensorModel, Tachometer, encoder_counts

Q = [2 * math.pi / c for c in ENCODER_COUNTS]  # rad per count: pitch, yaw


def test_encoder_counts_floor_from_the_zero_and_the_measured_angle_is_a_whole_count():
    assert encoder_counts(0.0, 2880) == 0 and encoder_counts(-1e-12, 2880) == -1
    assert encoder_counts(Q[0] * 10.5, 2880) == 10 and encoder_counts(-Q[0] * 10.5, 2880) == -11
    s = Sensor(SENSORS["aero2"])
    y = s.measure(0.0, [0.1, -0.2, 0.0, 0.0])
    assert y[0] == pytest.approx(math.floor(0.1 / Q[0]) * Q[0]) and abs(y[0] - 0.1) < Q[0]
    assert y[1] == pytest.approx(math.floor(-0.2 / Q[1]) * Q[1]) and abs(y[1] + 0.2) < Q[1]


def test_the_ideal_sensor_is_the_exact_state_and_the_presets_choose_their_own():
    x = np.array([0.1, -0.2, 0.3, -0.4])
    assert np.array_equal(Sensor(SENSORS["ideal"]).measure(0.0, x), x)
    assert sensor_model(None, "paper").name == "ideal" and sensor_model("", "aero2").name == "aero2"
    assert sensor_model("ideal", "aero2").name == "ideal"
    with pytest.raises(ValueError, match="sensor must be one of"):
        sensor_model("perfect", "paper")


@settings(max_examples=200, deadline=None)
@given(rate=st.floats(25.0, 5000.0).flatmap(lambda r: st.sampled_from([r, -r])), start=st.floats(-3.0, 3.0))
def test_at_constant_speed_the_tachometer_reads_the_rate_once_two_edges_have_passed(rate, start):
    """Counts per second, to rounding (the edges' times are interpolated within the sample), whenever the
    edges come faster than the timeout (25 counts/s and up: 0.05 rad/s of pitch; 1 rad/s is 458)."""
    tach, T = Tachometer(timeout=0.05), 0.002
    readings = [tach.update(k * T, start + rate * k * T) for k in range(200)]
    assert readings[-1] == pytest.approx(rate, rel=1e-6)


def test_the_tachometer_is_quantized_and_lags_at_low_speed_and_reads_zero_at_rest():
    tach, T = Tachometer(timeout=0.05), 0.002
    rate = 5.0  # counts/s: an edge every 0.2 s, longer than the timeout
    readings = [tach.update(k * T, 0.5 + rate * k * T) for k in range(1000)]
    assert max(readings) == pytest.approx(rate, rel=1e-6)  # right after an edge: one count per edge period
    assert sum(r == 0.0 for r in readings) > 0.5 * len(readings)  # mostly 0: no edge within the timeout
    still = Tachometer()
    assert all(still.update(k * T, 10.3) == 0.0 for k in range(100))


def test_after_a_reversal_the_rate_is_zero_until_a_period_in_the_new_direction():
    tach, T = Tachometer(timeout=1.0), 0.002
    t, a = 0.0, 0.5
    for _ in range(100):  # up at 50 counts/s
        t += T
        a += 50 * T
        up = tach.update(t, a)
    assert up == pytest.approx(50.0, rel=1e-6)
    readings = []
    for _ in range(100):  # down at 50 counts/s
        t += T
        a -= 50 * T
        readings.append(tach.update(t, a))
    assert readings[-1] == pytest.approx(-50.0, rel=1e-6)
    first_down = next(i for i, r in enumerate(readings) if r < 0)
    assert all(r >= 0.0 for r in readings[:first_down])  # never a negative rate before a full period


def test_the_delay_line_holds_whole_samples():
    s = Sensor(SensorModel("late", delay_steps=2))
    out = [s.measure(k * 0.002, [float(k), 0.0, 0.0, 0.0])[0] for k in range(6)]
    assert out == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0]


def test_noise_is_seeded_and_white():
    a = [Sensor(SensorModel("noisy", angle_noise=1e-3), seed=3).measure(0.0, [0.0] * 4)[0] for _ in range(2)]
    assert a[0] == a[1] != 0.0


def test_chatter_metrics_on_known_commands():
    u = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [3.0, 0.5]])
    q = Q[0]
    x = np.array([[0.0, 0.0, 0, 0], [q * 1.0, 0.0, 0, 0], [q * 1.0, 0.0, 0, 0], [q * 3.0, 0.0, 0, 0]])
    c = chatter(u, x)
    assert c["du_median_pitch"] == 1.0 and c["du_median_yaw"] == 0.0
    assert c["du_p95_yaw"] == pytest.approx(0.45)  # numpy's linear percentile of [0, 0, 0.5]
    assert c["du_per_count_pitch"] == pytest.approx(np.median([1.0 / 1, 0.0 / 2]))  # the steps where pitch moved
    assert math.isnan(c["du_per_count_yaw"])  # yaw never crossed a count


def test_the_aero2_sensor_makes_the_batch_command_chatter_and_the_paper_preset_keeps_the_exact_state():
    """The paper preset measures exactly (its figures are the paper's); the aero2 preset measures through
    the encoders and the command jumps with them."""
    sc = Scenario(preset="aero2", duration=6.0, voltage_limit=18.0)
    ideal = metrics(run("irlc", Scenario(preset="aero2", duration=6.0, voltage_limit=18.0, sensor="ideal")))
    rig = metrics(run("irlc", sc))
    assert sc.sensor_model().name == "aero2" and Scenario().sensor_model().name == "ideal"
    assert rig["du_median_pitch"] > 5 * ideal["du_median_pitch"], (rig["du_median_pitch"], ideal["du_median_pitch"])
    assert rig["quantizer_changes_per_s_pitch"] > ideal["quantizer_changes_per_s_pitch"]


def test_the_measurement_filter_is_off_at_zero_and_interpolates_the_counts():
    """Off (both 0) it returns the measurement itself; on, an angle moving at 0.05 rad/s (a count every 44 ms
    on pitch) measured through the encoder with the exact rate: the raw error is a staircase a whole count
    high, the filtered one flat to a fifth of a count (the counter's half-count floor stays: it is in every
    measurement); a restart (dt = 0) takes the measurement as it is."""
    from heli_control.measurement_filter import MeasurementFilter

    f = MeasurementFilter()
    y = np.array([0.1, -0.2, 0.3, 0.4])
    assert f(y, 0.002, 0.0, 0.0) is y
    T, w, q = 0.002, 0.05, Q[0]
    raw_err, filt_err = [], []
    for k in range(2000):
        truth = 0.01 + w * k * T
        meas = np.array([math.floor(truth / q) * q, 0.0, w, 0.0])
        out = f(meas, T if k else 0.0, 5.0, 0.0)
        if k > 1000:  # settled (1/l = 0.2 s)
            raw_err.append(meas[0] - truth)
            filt_err.append(out[0] - truth)
    assert np.ptp(raw_err) > 0.9 * q and np.ptp(filt_err) < 0.2 * q, (np.ptp(raw_err) / q, np.ptp(filt_err) / q)
    assert abs(np.mean(filt_err) - np.mean(raw_err)) < 0.1 * q  # no lag of its own
    assert f(y, 0.0, 5.0, 0.01) is y  # restart


def test_the_model_aided_rate_filter_does_not_lag():
    """A rate rising at 2 rad/s^2 through the low-pass (tau 0.1 s) lags by a tau = 0.2 rad/s; predicted
    with a nominal acceleration 0.5 rad/s^2 wrong, the filter learns what the model misses and the lag goes."""
    from heli_control.measurement_filter import MeasurementFilter

    T, a, tau = 0.002, 2.0, 0.1
    lag = {}
    for aided in (False, True):
        f = MeasurementFilter()
        for k in range(3000):
            v = 0.1 + a * k * T
            out = f(np.array([0.0, 0.0, v, -v]), T if k else 0.0, 0.0, tau, (a - 0.5, -(a - 0.5)) if aided else None)
        lag[aided] = (v - out[2], -v - out[3])
    assert lag[False] == pytest.approx((a * tau, -a * tau), rel=0.05)
    assert abs(lag[True][0]) < 0.01 * a * tau and abs(lag[True][1]) < 0.01 * a * tau, lag


def test_the_chosen_mitigation_meets_the_chatter_goal_in_the_aero2_batch():
    """The hardware config's filters (angle 6 rad/s, rate 0.1 s model-aided: docs/algorithm.md, "Sensing")
    in the aero2 batch (case 2, 18 V, 14 s, over [5, 14] s) against the exact state: quantizer changes per
    second within 1.5 x, median |du| under 1 V a step (without them: 2.4 V), RMS |z1| within 1.5 x, the
    constraints held."""
    import yaml

    from heli_bringup.paths import config_dir

    rig = yaml.safe_load((config_dir() / "hardware.yaml").read_text())["heli_controller"]["ros__parameters"]
    chosen = {k: rig[k] for k in ("angle_filter_bandwidth", "velocity_filter_tau", "velocity_model_aid")}
    assert chosen == {"angle_filter_bandwidth": 6.0, "velocity_filter_tau": 0.1, "velocity_model_aid": True}
    sc = Scenario(case=2, preset="aero2", duration=14.0, voltage_limit=18.0, sensor="aero2")
    window = [(5.0, 14.0)]
    ideal = metrics(run("irlc", replace(sc, sensor="ideal")), windows=window)
    plain, filtered = (metrics(run("irlc", sc, **p), windows=window) for p in ({}, chosen))
    for axis in ("pitch", "yaw"):
        assert filtered[f"du_median_{axis}"] < 1.0 < plain[f"du_median_{axis}"]
        assert filtered[f"quantizer_changes_per_s_{axis}"] <= 1.5 * ideal[f"quantizer_changes_per_s_{axis}"]
        assert filtered[f"rms_z1_{axis}_5_14"] <= 1.5 * ideal[f"rms_z1_{axis}_5_14"]
    assert filtered["constraint_held"] and filtered["max_abs_u"] <= 18.0 + 1e-9
