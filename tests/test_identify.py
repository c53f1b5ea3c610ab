"""Identification (heli_sim.identify, issue 28): the excitation signal, and the fit of a rig whose numbers differ
from the aero2 preset's by 10-30 %, from the exact state and from the Aero 2's encoders and tachometers."""

import math

import numpy as np
import pytest
import yaml

from conftest import ROOT
from heli_control.experiment import Scenario, run
from heli_control.loop_kernel import multisine
from heli_sim.identify import ESTIMATED, identify
from heli_sim.presets import load
from heli_sim.sensor import ENCODER_COUNTS, SENSORS, Sensor

#: The test's rig: aero2's numbers scaled (several by 10-30 %).
SCALE = {"dp": 1.25, "ksp": 0.8, "kpp": 1.15, "kpy": 0.9, "dy": 1.3, "kyy": 0.85}


def rig_file(tmp_path, scale=SCALE):
    doc = yaml.safe_load((ROOT / "config" / "presets" / "aero2.yaml").read_text())
    doc["name"] = "test_rig"
    for k, f in scale.items():
        doc["parameters"][k]["value"] *= f
    path = tmp_path / "test_rig.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_the_multisine_is_bounded_uncorrelated_between_rotors_and_off_at_zero():
    t = np.arange(0.0, 60.0, 0.002)
    e = np.array([[multisine(tk, 4.0, 0.05, 2.0, ch) for ch in (0, 1)] for tk in t])
    assert np.max(np.abs(e)) <= 4.0
    assert np.sqrt(np.mean(e**2, axis=0)) == pytest.approx([2.0, 2.0], rel=0.1)  # RMS amplitude / 2
    assert abs(np.corrcoef(e[:, 0], e[:, 1])[0, 1]) < 0.1  # two columns of B, told apart
    assert multisine(3.0, 0.0, 0.05, 2.0, 0) == 0.0


def test_the_excited_pd_run_is_the_same_in_both_loops():
    sc = Scenario(preset="aero2", duration=3.0)
    py, co = (run("pd", sc, loop=loop, excitation_amplitude=4.0) for loop in ("python", "compiled"))
    np.testing.assert_allclose(co.h, py.h, rtol=0.0, atol=1e-9)
    assert not np.allclose(co.h, run("pd", sc).h)  # the signal is there


def _excited(path, sensor: str):
    """A 60 s identification run of the rig (no uncertainty, no disturbance: the rig is its preset), measured by
    ``sensor`` as the sim node measures (a Sensor over the true state)."""
    tr = run("pd", Scenario(preset=str(path), duration=60.0, uncertainty=0.0, disturbance_amplitude=0.0),
             excitation_amplitude=4.0)
    s = Sensor(SENSORS[sensor])
    y = np.array([s.measure(tr.t[k], tr.x[k]) for k in range(len(tr.t))])
    return tr, y


@pytest.mark.parametrize("sensor,tolerance", [("ideal", 0.05), ("aero2", 0.10)])
def test_every_identifiable_coefficient_of_a_rig_is_found(tmp_path, sensor, tolerance):
    path = rig_file(tmp_path)
    truth, base = load(str(path)).params, load("aero2").params
    tr, y = _excited(path, sensor)
    fit = identify(tr.t, y[:, :2], y[:, 2:], tr.h, base, encoder_counts=ENCODER_COUNTS if sensor == "aero2" else None)
    for e in fit.estimates:
        want = getattr(truth, e.name)
        assert e.value == pytest.approx(want, rel=tolerance), (e.name, e.value, want)
        assert e.half_width > 0.0 and math.isfinite(e.half_width)
    moved = [k for k in ESTIMATED if abs(getattr(base, k) / getattr(truth, k) - 1.0) > 0.09]
    assert len(moved) >= 5  # the fit did move away from the preset it started from
    assert max(fit.held_out_nrmse) < 0.10 and max(fit.fit_nrmse) < 0.10
    assert fit.params.jp == base.jp and fit.params.m == base.m  # fixed: the data cannot tell them
    r, _ = fit.ratio("kpp")
    assert r == pytest.approx(truth.kpp / truth.jp, rel=tolerance)


def test_a_run_too_short_is_refused():
    with pytest.raises(ValueError, match="at least 100 samples"):
        identify(np.arange(10) * 0.002, np.zeros((10, 2)), np.zeros((10, 2)), np.zeros((10, 2)),
                 load("aero2").params)
