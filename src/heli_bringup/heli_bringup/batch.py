"""Batch reproduction of Section IV (no ROS): the runs, their metrics, ``metrics.json`` and figures."""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict
from pathlib import Path

from heli_control.experiment import Scenario, metrics, run

from .tables import clean

__all__ = ["run_batch", "scenario_record", "limit_text"]


def limit_text(voltage_limit: float) -> str:
    return "none" if math.isinf(voltage_limit) else f"{voltage_limit:g} V"


def scenario_record(scenario: Scenario) -> dict:
    """The scenario as written to ``metrics.json`` (with the preset's reference and disturbance filled in)."""
    scen = asdict(scenario)
    ref = scenario.ref()
    scen["reference"] = {"amplitude": list(ref.amplitude), "frequency": ref.frequency, "ramp": ref.ramp}
    scen["disturbance_amplitude"] = scenario.plant().disturbance.amplitude
    return scen


def run_batch(names: list[str], scenario: Scenario, out: Path) -> tuple[list[dict], list[Path]]:
    """Run each controller of ``names`` through ``scenario``; write ``metrics.json`` and the figures
    (controllers overlaid) into ``out``.  Returns (metrics per controller, figure paths)."""
    from heli_control.figures import write_figures

    out.mkdir(parents=True, exist_ok=True)
    runs, rows = [], []
    for name in names:
        t0 = time.perf_counter()
        tr = run(name, scenario)
        m = metrics(tr)
        m["wall_s"] = time.perf_counter() - t0
        runs.append(tr)
        rows.append(m)
    doc = {"scenario": scenario_record(scenario), "runs": [clean(r) for r in rows]}
    (out / "metrics.json").write_text(json.dumps(doc, indent=2, default=str) + "\n")
    title = f"(case {scenario.case}, {scenario.preset}, limit {limit_text(scenario.voltage_limit)})"
    return rows, write_figures(runs, out, title=title)
