"""heli sweep (heli_bringup/sweep.py): axes checked before anything runs, resumable after a kill, the
same rows on a Dask cluster as on the local pool, failures recorded, and the disturbance bound against
the simulation."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time

import pytest

from conftest import heli_in_process as heli
from heli_bringup.sweep import JOURNAL, Sweep, jobs_of, parse_axis, run_job, run_sweep
from heli_control.experiment import disturbance_bound

SHORT = {"duration": 3.0}  # plant seconds: the tests check the machinery, not the envelope


def _heli(args, cwd, **kw):
    return subprocess.run([sys.executable, "-m", "heli_bringup", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300, **kw)


@pytest.mark.parametrize("axis, says", [
    ("disturbance_amplitude=-1,2", "axis disturbance_amplitude: disturbance_amplitude must be in [0, 100], got -1.0"),
    ("k1=[[1,1],[-5,1]]", "axis k1: k1 must be in [0, 10000], got -5.0"),
    ("uncertainty=-2:0:3", "axis uncertainty: uncertainty must be in [-0.95, 2], got -2.0"),
    ("lambda_a=abc", "axis lambda_a: lambda_a needs a number, got 'abc'"),
    ("no_such_thing=1,2", "no scenario value or IRLC parameter 'no_such_thing'"),
    ("preset=paper,mars", "axis preset: preset: 'mars' is neither a shipped preset (paper, aero2) nor a file"),
    ("uncertainty=0:1:x", "the number of points in '0:1:x' is not an integer"),
])
def test_a_value_outside_its_range_is_refused_before_any_job_starts_naming_it(axis, says, tmp_path, capsys):
    with pytest.raises(ValueError) as e:
        parse_axis(axis)
    assert says in str(e.value)
    code, _out, err = heli(capsys, "sweep", "--grid", axis, "--out", str(tmp_path / "out"))
    assert code == 2 and says in err and not (tmp_path / "out").exists(), err


def test_an_initial_state_outside_the_constraint_set_is_refused():
    with pytest.raises(ValueError, match=r"x0 \[0.4, 0.0\] is outside the constraint set"):
        jobs_of(Sweep((parse_axis("x0=[[0, 0], [0.4, 0]]"),), ("irlc",)))


def test_grid_jobs_and_samples_are_what_the_axes_say():
    assert parse_axis("heli_controller.k2=[[5,5]]") == parse_axis("k2=[[5,5]]")  # run/batch --set's name too
    s = Sweep((parse_axis("uncertainty=-0.6:0.6:3"), parse_axis("k2=[[5,5],[8,8]]")), ("irlc", "pd"))
    jobs = jobs_of(s)
    assert len(jobs) == 3 * 2 + 3  # PD has no IRLC gains: one job per scenario
    assert sorted({j["values"]["uncertainty"] for j in jobs}) == [-0.6, 0.0, 0.6]
    drawn = jobs_of(Sweep((parse_axis("disturbance_amplitude=0:4"),), ("irlc",), samples=5, seed=3))
    again = jobs_of(Sweep((parse_axis("disturbance_amplitude=0:4"),), ("irlc",), samples=5, seed=3))
    assert drawn == again and len(drawn) == 5 and all(0 <= j["values"]["disturbance_amplitude"] <= 4 for j in drawn)
    with pytest.raises(ValueError, match="are ranges"):
        jobs_of(Sweep((parse_axis("disturbance_amplitude=0:4"),), ("irlc",)))


def test_a_failing_job_is_recorded_with_its_error():
    row = run_job({"key": "k", "controller": "irlc", "values": {"k1": [-1.0, 1.0], **SHORT}})
    assert "error" in row and "k1" in row["error"] and row["controller"] == "irlc"


def test_killed_half_way_the_same_command_finishes_without_rerunning_a_finished_job(tmp_path):
    out = tmp_path / "sw"
    args = ["sweep", "--grid", "uncertainty=-0.6:0.6:7", "disturbance_amplitude=0,2", "duration=6",
            "--controllers", "irlc,pd", "--workers", "1", "--out", str(out)]
    total = 7 * 2 * 2
    p = subprocess.Popen([sys.executable, "-m", "heli_bringup", *args], cwd=tmp_path, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + 240
        while not (out / JOURNAL).is_file() or len((out / JOURNAL).read_text().splitlines()) < 4:
            assert p.poll() is None and time.monotonic() < end, p.communicate()
            time.sleep(0.05)
        p.send_signal(signal.SIGKILL)
        p.wait(30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    end = time.monotonic() + 20
    while _processes_with(str(out)):  # the pool's workers died with the sweep
        assert time.monotonic() < end, _processes_with(str(out))
        time.sleep(0.1)
    before = [json.loads(line) for line in (out / JOURNAL).read_text().splitlines() if line.endswith("}")]
    assert 4 <= len(before) < total  # killed half-way
    r = _heli(args, tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert f"{len(before)} done before: resuming" in r.stdout
    rows = [json.loads(line) for line in (out / JOURNAL).read_text().splitlines() if line.strip().endswith("}")]
    keys = [row["key"] for row in rows]
    assert len(set(keys)) == total == len(keys)  # every job once: none of the finished ones ran again
    assert rows[:len(before)] == before
    table = json.loads((out / "results.json").read_text())["rows"]
    assert len(table) == total and {(t["controller"], t["uncertainty"]) for t in table} >= {("irlc", -0.6), ("pd", 0.6)}
    for f in ("results.csv", "summary.json", "sweep_heatmaps.png", "sweep_boxplot.png"):
        assert (out / f).is_file(), f


def _processes_with(text: str) -> list[int]:
    import os

    pids = []
    for pid in os.listdir("/proc"):
        try:
            if pid.isdigit() and text.encode() in open(f"/proc/{pid}/cmdline", "rb").read():
                pids.append(int(pid))
        except OSError:
            continue
    return pids


def test_a_dask_local_cluster_gives_the_local_pool_s_rows_job_for_job(tmp_path):
    from distributed import LocalCluster

    s = Sweep((parse_axis("uncertainty=-0.6,0.3"), parse_axis("disturbance_amplitude=1,3")), ("irlc", "rlc"),
              fixed=dict(SHORT))
    local = run_sweep(s, tmp_path / "local", workers=2, progress=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        dask = run_sweep(s, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
    assert len(local) == len(dask) == 8

    def same(a, b):
        return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))

    for a, b in zip(local, dask):
        assert a.keys() == b.keys() and all(same(a[k], b[k]) for k in a), (a, b)


def test_the_disturbance_bound_is_where_the_paper_s_case_holds_and_beyond_which_irlc_cannot():
    """The computed bound (±24 V along the reference) against the simulation: the paper's 2 rad/s^2 is
    inside it and held; 1.3 times the bound breaks the constraint."""
    bound = disturbance_bound(uncertainty=-0.6)
    assert 2.0 < bound < 4.0
    inside = run_job({"key": "a", "controller": "irlc", "values": {"uncertainty": -0.6, "disturbance_amplitude": 2.0}})
    beyond = run_job({"key": "b", "controller": "irlc",
                      "values": {"uncertainty": -0.6, "disturbance_amplitude": 1.3 * bound}})
    assert inside["constraint_held"] and not beyond["constraint_held"] and beyond["first_violation_s"] > 10.0


def test_a_list_parameter_given_as_numbers_is_refused_with_the_syntax_and_directories_are_named_by_axes():
    with pytest.raises(ValueError, match=r"k1 needs a list.*each point of a list parameter is a list: "
                                         r"k1=\[\[10.0, 10.0\],\[20.0, 20.0\]\]"):
        parse_axis("k1=5,10")
    from heli_bringup.sweep import sweep_key

    sw = Sweep(axes=(parse_axis("uncertainty=-0.6,0"), parse_axis("disturbance_amplitude=0,2")), controllers=("irlc",))
    key = sweep_key(jobs_of(sw), sw)
    assert key.startswith("uncertainty-disturbance_amplitude-") and key == sweep_key(jobs_of(sw), sw)  # resumable
