"""The front door: heli demo end to end from a fresh directory."""

from __future__ import annotations

import json
import math
import os
import subprocess

import numpy as np

from conftest import BASE_DOMAIN, HELI, assert_metrics_equal


def test_demo_runs_end_to_end_from_a_fresh_directory(tmp_path):
    """``heli demo`` as a newcomer runs it, in an empty directory: runs/<time>/ made there with the bag, the report
    and the figures, both paths printed, exit 0; the report's metrics are the batch run's (README "Quick start")."""
    from heli_control.experiment import Scenario, metrics, run

    env = dict(os.environ, ROS_DOMAIN_ID=str(BASE_DOMAIN + 2))
    r = subprocess.run(HELI + ["demo"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    (run_dir,) = (tmp_path / "runs").iterdir()
    assert (run_dir / "metadata.yaml").is_file() and list(run_dir.glob("*.mcap"))
    report = run_dir / "report"
    figures = sorted(p.name for p in report.glob("*.png"))
    assert figures, list(report.iterdir())
    assert f"heli: bag in {run_dir}" in r.stdout, r.stdout
    assert f"wrote {report / 'metrics.json'} and " in r.stdout, r.stdout
    (written,) = json.loads((report / "metrics.json").read_text())["runs"]
    m = {k: math.nan if v is None else v for k, v in written["metrics"].items()}  # JSON's null: a NaN metric
    b = json.loads(json.dumps(metrics(run("irlc", Scenario(case=2, duration=30.0))), default=str))  # as JSON has it
    # the windows' ends: the last stamp in s (30 000 000 000 ns * 1e-9 is 30.000000000000004, as every node computes
    # it) against the batch's 30.0
    assert np.allclose(m.pop("windows"), b.pop("windows"), rtol=0, atol=1e-12)
    assert_metrics_equal(m, b, rel=1e-6, abs_=1e-9)
