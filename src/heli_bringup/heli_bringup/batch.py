"""Batch reproduction of Section IV (no ROS): the runs, their metrics, ``metrics.json`` and figures."""

from __future__ import annotations

import time
from pathlib import Path

from heli_control.experiment import Scenario, metrics, run

from .results import run_record, scenario_title, write_metrics

__all__ = ["run_batch"]


def run_batch(names: list[str], scenario: Scenario, out: Path, windows=None) -> tuple[list[dict], list[Path]]:
    """Run each controller of ``names`` through ``scenario``; write ``metrics.json`` (heli_bringup.results)
    and the figures (controllers overlaid) into ``out``.  Returns (metrics per controller, figure paths)."""
    from heli_control.figures import write_figures

    out.mkdir(parents=True, exist_ok=True)
    runs, rows, records = [], [], []
    for name in names:
        t0 = time.perf_counter()
        tr = run(name, scenario)
        m = metrics(tr, windows=windows)
        m["wall_s"] = time.perf_counter() - t0
        runs.append(tr)
        rows.append(m)
        records.append(run_record(name, "batch", m, scenario, tr.params))
    write_metrics(out, "batch", records)
    return rows, write_figures(runs, out, title=scenario_title(scenario))
