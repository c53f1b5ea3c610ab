"""The learned state carried from run to run (heli_control.learned, issue 28): the file, the message, the shape
check, and a warm-started batch run in both loops."""

import json
import math

import numpy as np
import pytest

from heli_control.controllers import make_controller
from heli_control.experiment import Scenario, metrics, run
from heli_control.irlc_params import ControllerConfigError
from heli_control.learned import Learned, from_message_data, load, to_message_data
from heli_sim.presets import plant_params


def _learned(duration=4.0) -> Learned:
    return run("irlc", Scenario(case=2, duration=duration)).learned


def test_a_batch_run_ends_with_what_it_learned_and_a_file_keeps_it_to_the_bit(tmp_path):
    L = _learned()
    assert L.Wa.shape == (256, 2) and L.Wc.shape == (64, 2) and np.any(L.Wa != 0.0) and L.kappa != 1.0
    back = load(L.save(tmp_path / "w.json"))
    assert np.array_equal(back.Wa, L.Wa) and np.array_equal(back.Wc, L.Wc)
    assert (back.kappa, back.zeta, back.t) == (L.kappa, L.zeta, L.t) and back.source == str(tmp_path / "w.json")
    c = make_controller("irlc", plant_params("paper"))
    c.warm_start(back)
    assert np.array_equal(c.Wa, L.Wa) and c.kappa == L.kappa and c.zeta == L.zeta


def test_a_warm_started_run_is_the_same_in_both_loops_and_differs_from_a_cold_one():
    L = _learned()
    sc = Scenario(case=2, duration=3.0)
    co, py, cold = run("irlc", sc, warm_start=L), run("irlc", sc, warm_start=L, loop="python"), run("irlc", sc)
    np.testing.assert_allclose(co.x, py.x, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(co.internals, py.internals, rtol=0.0, atol=1e-9)
    assert not np.allclose(co.u, cold.u) and co.warm_start == L.source and cold.warm_start is None
    assert metrics(co)["finite"]


def test_a_network_of_another_shape_is_refused_in_one_line(tmp_path):
    L = _learned(1.0)
    with pytest.raises(ControllerConfigError) as e:
        run("irlc", Scenario(duration=1.0), warm_start=L, actor_counts=(3, 3, 2, 2, 2, 2))
    msg = str(e.value)
    assert "\n" not in msg and "actor_counts is [4, 4, 2, 2, 2, 2] there, [3, 3, 2, 2, 2, 2] here" in msg, msg
    with pytest.raises(ControllerConfigError, match="width_c is 1.0 there, 2.0 here"):
        run("irlc", Scenario(duration=1.0), warm_start=L, width_c=2.0)
    with pytest.raises(ControllerConfigError, match="pd learns nothing"):
        run("pd", Scenario(duration=1.0), warm_start=L)


@pytest.mark.parametrize("edit,why", [
    (lambda d: d.update(schema="heli-learned/0"), "not a heli-learned/1 file"),
    (lambda d: d.update(Wa=[[1.0, 2.0, 3.0]]), "malformed"),
    (lambda d: d.update(kappa_hat=math.inf), "not finite"),
    (lambda d: d.pop("Wc"), "'Wc'"),
])
def test_a_bad_file_is_refused_naming_it(tmp_path, edit, why):
    path = _learned(1.0).save(tmp_path / "w.json")
    doc = json.loads(path.read_text().replace("Infinity", "1e999"))
    edit(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(ControllerConfigError) as e:
        load(path)
    assert str(e.value).startswith(f"warm start {path}: ") and why in str(e.value), str(e.value)
    with pytest.raises(ControllerConfigError, match="No such file"):
        load(tmp_path / "none.json")


def test_the_message_holds_the_weights_and_refuses_a_malformed_one():
    L = _learned(1.0)
    kappa, zeta, Wc, Wa = from_message_data(to_message_data(L.kappa, L.zeta, L.Wc, L.Wa))
    assert (kappa, zeta) == (L.kappa, L.zeta) and np.array_equal(Wc, L.Wc) and np.array_equal(Wa, L.Wa)
    data = to_message_data(L.kappa, L.zeta, L.Wc, L.Wa)
    for bad in (data[:-1], data[:3], [*data[:4], math.nan, *data[5:]], [1.0, 2.0, 2.5, 1.0, 0, 0, 0, 0, 0, 0]):
        with pytest.raises(ValueError):
            from_message_data(bad)


def test_the_node_refuses_a_warm_start_of_another_shape_at_its_start(tmp_path):
    from heli_control.controller_node import build_config
    from heli_control.controller_params import controller_specs

    values = {s.name: s.default for s in controller_specs()}
    values["warm_start"] = str(_learned(1.0).save(tmp_path / "w.json"))
    assert build_config(values).warm_start is not None
    values["critic_counts"] = (2, 2, 2, 2)
    with pytest.raises(ControllerConfigError, match="critic_counts is"):
        build_config(values)
