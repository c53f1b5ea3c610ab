"""The identification workflow through the graph (issue 28): ``heli run sim --excite`` recorded, ``heli identify``
on the bag, the preset file it writes used by ``heli batch``."""

from __future__ import annotations

import os
import subprocess

import pytest

from conftest import BASE_DOMAIN, HELI
from test_identify import rig_file

#: c of dL = c L in case 1: the sim's plant is the rig with its L (damping, stiffness) scaled by 1 + c.
CASE_1 = -0.1


def test_an_excited_run_identifies_the_rig_it_ran_and_the_file_runs_in_batch(tmp_path):
    from heli_sim.presets import load

    rig = rig_file(tmp_path)
    env = dict(os.environ, ROS_DOMAIN_ID=str(BASE_DOMAIN + 2))
    bag = tmp_path / "excite"
    r = subprocess.run(HELI + ["run", "sim", "--composed", "--lockstep", "--excite", "4", "--case", "1", "--preset",
                               str(rig), "--duration", "60", "--record", str(bag), "--set",
                               "heli_sim.disturbance_amplitude=0.0"],
                       env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    out = tmp_path / "my_rig.yaml"
    r = subprocess.run(HELI + ["identify", str(bag), "--preset", "aero2", "--out", str(out)], env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "(encoder angles: half a count added)" in r.stdout and out.with_suffix(".png").is_file()
    truth, found = load(str(rig)).params, load(str(out)).params  # the file loads as any preset
    for k in ("dp", "ksp", "dy", "kpp", "kpy", "kyp", "kyy"):
        want = getattr(truth, k) * ((1.0 + CASE_1) if k in ("dp", "ksp", "dy") else 1.0)
        assert getattr(found, k) == pytest.approx(want, rel=0.10), (k, r.stdout)
    r = subprocess.run(HELI + ["batch", "--preset", str(out), "--controller", "pd", "--duration", "2", "--out",
                               str(tmp_path / "b")], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and f"preset {out}" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
