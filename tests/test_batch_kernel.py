"""The compiled batch loop (heli_control.batch_kernel) against the Python loop it replaces: the same trajectory to
1e-9 (states, x_d, commands, quantized commands, every internal, the quantizer's change counts) for every
controller, both presets, both sensors, both cases, with and without the voltage limit, and the sweep's scenario
axes; the Python loop taken, and said, where the compiled one cannot run."""

import itertools
import math

import numpy as np
import pytest

from heli_control.experiment import Scenario, run
from heli_sim.presets import sensor_model
from heli_sim.sensor import SENSORS, SensorModel

TOL = 1e-9


def _same(scenario: Scenario, controller: str, **overrides):
    py = run(controller, scenario, loop="python", **overrides)
    co = run(controller, scenario, loop="auto", **overrides)
    assert co.loop == "compiled" and py.loop.startswith("python")
    for name in ("x", "xd", "u", "h", "internals"):
        np.testing.assert_allclose(getattr(co, name), getattr(py, name), rtol=0.0, atol=TOL, err_msg=name)
    assert co.quantizer_changes == py.quantizer_changes
    assert co.labels == py.labels
    return py, co


# the disturbance starts at 1 s (10 s in Section IV) so that a 3 s run has it
MATRIX = list(itertools.product(("irlc", "annc", "rlc", "pd"), ("paper", "aero2"), ("ideal", "aero2"), (1, 2),
                                (24.0, math.inf)))


@pytest.mark.parametrize("controller,preset,sensor,case,limit", MATRIX,
                         ids=["-".join(map(str, m)) for m in MATRIX])
def test_the_compiled_loop_is_the_python_loop(controller, preset, sensor, case, limit):
    py, co = _same(Scenario(case=case, preset=preset, sensor=sensor, duration=3.0, voltage_limit=limit,
                            disturbance_onset=1.0), controller)
    assert np.any(py.h != 0.0) and np.any(py.internals != 0.0)  # the run did something to compare
    if sensor == "aero2":  # the encoders' counts reached the controller: the measured angles are on the grid
        assert not np.allclose(py.internals[1:, 0], (py.x[:, :2] - py.xd)[1:, 0], atol=1e-6)


SWEEP_AXES = [
    dict(uncertainty=0.5), dict(uncertainty=-0.9), dict(disturbance_amplitude=5.0, disturbance_onset=0.5,
                                                       disturbance_end=1.5),
    dict(x0=(0.2, -0.15, 0.0, 0.0)), dict(delta=0.2, u_min=2.0), dict(quantizer_mode="literal"),
    dict(reference=None, period=0.005), dict(voltage_limit=3.0),
]


@pytest.mark.parametrize("values", SWEEP_AXES, ids=[",".join(v) for v in SWEEP_AXES])
@pytest.mark.parametrize("controller", ["irlc", "pd"])
def test_the_sweep_axes_take_the_compiled_loop_unchanged(values, controller):
    _same(Scenario(duration=2.5, **values), controller)


def test_the_reference_axes_and_the_ramp():
    from heli_control.reference import SineReference

    _same(Scenario(duration=2.5, reference=SineReference(amplitude=(0.3, 0.1), frequency=2.0, ramp=1.0)), "irlc")
    _same(Scenario(duration=2.5, preset="aero2"), "annc")  # the aero2 preset's 2 s ramp-in


def test_the_measurement_filter_and_the_model_aid():
    for overrides in (dict(angle_filter_bandwidth=40.0, velocity_filter_tau=0.02),
                      dict(velocity_filter_tau=0.01, velocity_model_aid=True),
                      dict(angle_filter_bandwidth=20.0, velocity_filter_tau=0.02, velocity_model_aid=True,
                           anti_windup=False)):
        py, _ = _same(Scenario(preset="aero2", duration=2.5), "irlc", **overrides)


def test_a_delayed_encoder_only_sensor(monkeypatch):
    monkeypatch.setitem(SENSORS, "late", SensorModel("late", counts_per_rev=(2880, 4096), delay_steps=3))
    monkeypatch.setitem(SENSORS, "late_tach", SensorModel("late_tach", counts_per_rev=(2880, 4096), tachometer=True,
                                                          tach_timeout=0.01, delay_steps=1))
    for name in ("late", "late_tach"):
        _same(Scenario(preset="aero2", sensor=name, duration=2.5), "irlc")
        _same(Scenario(preset="aero2", sensor=name, duration=2.5), "pd")


def test_a_non_finite_state_stops_both_loops_alike():
    # a NaN in x(0): IRLC refuses the step (0 V, its learning undone) and both loops keep that row and stop;
    # PD's command is NaN and the quantizer refuses it in both loops alike
    sc = Scenario(duration=1.0, x0=(math.nan, 0.0, 0.0, 0.0))
    py, co = _same(sc, "irlc")
    assert np.isnan(co.x[0, 0]) and np.all(co.x[1:] == 0.0) and np.all(co.h == 0.0)
    errors = []
    for loop in ("python", "compiled"):
        with pytest.raises(ValueError, match="quantizer input on channel 0 is not finite") as e:
            run("pd", sc, loop=loop)
        errors.append(str(e.value))
    assert errors[0] == errors[1]


def test_a_scenario_the_compiled_loop_cannot_run_takes_the_python_one_and_says_so(monkeypatch):
    monkeypatch.setitem(SENSORS, "shaky", SensorModel("shaky", counts_per_rev=(2880, 4096), angle_noise=1e-3))
    sc = Scenario(sensor="shaky", duration=0.5)
    tr = run("irlc", sc)
    assert tr.loop.startswith("python") and "angle noise" in tr.loop
    with pytest.raises(ValueError, match="compiled loop cannot run this scenario: the sensor's angle noise"):
        run("irlc", sc, loop="compiled")
    with pytest.raises(ValueError, match="loop must be one of"):
        run("irlc", sc, loop="fast")
    assert sensor_model("shaky", "paper").angle_noise == 1e-3


def test_the_compiled_run_reports_its_loop_time_not_a_controller_time():
    from heli_control.experiment import metrics

    m = metrics(run("irlc", Scenario(duration=1.0)))
    assert math.isnan(m["controller_us_median"]) and m["loop_us_per_step"] > 0.0
    m = metrics(run("irlc", Scenario(duration=1.0), loop="python"))
    assert m["controller_us_median"] > 0.0 and m["loop_us_per_step"] > m["controller_us_median"]


def test_the_compiled_loop_writes_the_controller_s_own_internals():
    from heli_control.controllers import make_controller
    from heli_control.loop_kernel import STATE_INTERNALS
    from heli_sim.presets import plant_params

    c = make_controller("irlc", plant_params("paper"))
    c.kernel_state()[STATE_INTERNALS][:] = 7.0  # what closed_loop copies into each row is what internals() says
    assert np.all(c.internals() == 7.0)
