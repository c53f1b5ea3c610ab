"""Plant presets as files (heli_sim.presets, issue 28): the shipped two, a lab's own file, and every way a file can
be wrong refused in one line."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from heli_sim import presets
from heli_sim.presets import PresetError, load, make_plant, plant_params, sensor_model, why_not

ROOT = Path(__file__).resolve().parent.parent


def _rig(tmp_path, name="my_rig", scale=None, **changes) -> Path:
    """aero2.yaml with its parameters scaled (``scale``: field -> factor) and entries replaced (``changes``:
    a dotted key -> value, None deletes it)."""
    doc = yaml.safe_load((ROOT / "config" / "presets" / "aero2.yaml").read_text())
    doc["name"] = name
    for k, f in (scale or {}).items():
        doc["parameters"][k]["value"] *= f
    for dotted, v in changes.items():
        *path, last = dotted.split(".")
        d = doc
        for p in path:
            d = d[p]
        if v is None:
            del d[last]
        else:
            d[last] = v
    f = tmp_path / f"{name}.yaml"
    f.write_text(yaml.safe_dump(doc))
    return f


def test_the_shipped_presets_are_the_numbers_the_code_had():
    p, a = plant_params("paper"), plant_params("aero2")
    assert (p.jp, p.g, p.dp, p.kpp, p.kyp, p.ksp) == (0.0232, 0.98, 0.0071, 0.0011, -0.0027, 0.0)
    assert (a.l_cm, a.g, a.ksp) == (0.0, 9.81, 0.00744)
    assert (a.kpp, a.kpy, a.kyp, a.kyy) == (0.16743 * 0.00321, 0.16743 * 0.00137, 0.16743 * -0.00319,
                                           0.16743 * 0.00610)  # Quanser's gains times Dt, to the last bit
    assert (load("paper").disturbance_amplitude, load("aero2").disturbance_amplitude) == (2.0, 0.2)
    assert (load("paper").reference_ramp, load("aero2").reference_ramp) == (0.0, 2.0)
    assert (sensor_model(None, "paper").name, sensor_model("", "aero2").name) == ("ideal", "aero2")
    assert "Quanser" in load("aero2").source


def test_a_lab_s_own_file_is_a_preset_everywhere_a_name_is(tmp_path):
    from heli_control.experiment import Scenario, metrics, run

    f = _rig(tmp_path, scale={"jp": 1.2, "dp": 0.8, "kpp": 1.25, "kyy": 0.75}, **{"defaults.sensor": "ideal"})
    rig = load(str(f))
    assert rig.name == "my_rig" and rig.params.jp == pytest.approx(0.0232 * 1.2) and rig.sensor == "ideal"
    plant = make_plant(str(f), case=1)
    assert plant.params == rig.params and plant.disturbance.amplitude == 0.2 and plant.uncertainty == -0.1
    own, aero2 = (run("irlc", Scenario(preset=p, duration=3.0, case=1)) for p in (str(f), "aero2"))
    assert own.scenario.ref().ramp == 2.0 and not np.allclose(own.x, aero2.x)  # its own plant, the preset's ramp
    assert metrics(own)["finite"]


@pytest.mark.parametrize("changes,why", [
    ({"parameters.jp": None}, "parameters.jp needs {value, unit: kg m^2}, got None"),
    ({"parameters.jy.value": -0.02}, "parameters.jy = -0.02 kg m^2 is not physical (must be > 0)"),
    ({"parameters.dp.value": -1e-3}, "parameters.dp = -0.001 N m s/rad is not physical (must be >= 0)"),
    ({"parameters.kpp.unit": "N/V"}, "parameters.kpp is in N m/V, got unit 'N/V'"),
    ({"parameters.g.value": "9.81"}, "parameters.g must be a finite number, got '9.81'"),
    ({"parameters.m.value": math.nan}, "parameters.m must be a finite number, got nan"),
    ({"parameters.mass": {"value": 1.0, "unit": "kg"}}, "unknown parameters mass"),
    ({"parameters.kpy.value": 0.0, "parameters.kyp.value": 0.0, "parameters.kyy.value": 0.0},
     "the torque constants' matrix [[kpp, kpy], [kyp, kyy]] is singular"),
    ({"source": None}, "missing source"),
    ({"colour": "red"}, "unknown colour"),
    ({"defaults.sensor": "lidar"}, "defaults.sensor must be one of ideal, aero2, got 'lidar'"),
    ({"defaults.reference_ramp": None}, "defaults needs exactly disturbance_amplitude, reference_ramp, sensor"),
    ({"defaults.disturbance_amplitude": -1.0}, "defaults.disturbance_amplitude and reference_ramp must be >= 0"),
])
def test_a_bad_file_is_refused_in_one_line_naming_the_file_and_the_field(tmp_path, changes, why):
    f = _rig(tmp_path, **changes)
    with pytest.raises(PresetError) as e:
        load(str(f))
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"preset {f}: ") and why in msg, msg
    assert why in why_not(str(f))  # the nodes' parameter check says the same


def test_a_name_that_is_not_a_preset_and_text_that_is_not_yaml(tmp_path):
    assert why_not("mars") == "'mars' is neither a shipped preset (paper, aero2) nor a file"
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    assert why_not(str(bad)).startswith(f"preset {bad}: not YAML (")
    assert why_not("paper") == "" and why_not("aero2") == ""


def test_the_presets_are_found_where_an_install_puts_them(tmp_path, monkeypatch):
    assert presets.preset_dir() == ROOT / "config" / "presets"  # the checkout's
    (tmp_path / "presets").mkdir()
    for name in presets.SHIPPED:
        (tmp_path / "presets" / f"{name}.yaml").write_text((ROOT / "config" / "presets" / f"{name}.yaml").read_text())
    monkeypatch.setenv("HELI_CONFIG_DIR", str(tmp_path))
    assert presets.preset_dir() == tmp_path / "presets"
    monkeypatch.setenv("HELI_CONFIG_DIR", str(tmp_path / "elsewhere"))  # a config dir without presets: the checkout's
    assert presets.preset_dir() == ROOT / "config" / "presets"


def test_batch_and_a_sweep_take_preset_files(tmp_path, capsys):
    from heli_bringup.cli import main
    from heli_bringup.sweep import Sweep, parse_axis, run_sweep

    a, b = _rig(tmp_path, "rig_a", scale={"jp": 1.1}), _rig(tmp_path, "rig_b", scale={"jy": 0.8, "kyy": 1.2})
    assert main(["batch", "--preset", str(a), "--controller", "pd", "--duration", "2", "--out",
                 str(tmp_path / "b")]) == 0
    assert f"preset {a}" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        main(["batch", "--preset", "mars", "--duration", "2"])
    assert e.value.code == 2
    assert "'mars' is neither a shipped preset (paper, aero2) nor a file" in capsys.readouterr().err
    rows = run_sweep(Sweep((parse_axis(f"preset={a},{b}"),), ("pd",), fixed={"duration": 2.0}), tmp_path / "s",
                     workers=1, progress=False)
    assert [r["preset"] for r in rows] == [str(a), str(b)] and all("error" not in r for r in rows)
    assert rows[0]["rms_z1"] != rows[1]["rms_z1"]  # two machines, two rows
