"""``metrics.json``: one schema for batch, report and rerun.

    {"schema": "heli-metrics/1", "kind": "batch" | "report" | "rerun",
     "runs": [{"label", "controller", "source",           # source: "batch" or the bag's path
               "scenario": {case, preset, duration, period, voltage_limit, delta, u_min,
                            quantizer_mode, disturbance_amplitude, reference: {...}},
               "parameters": {"controller": {every parameter of the controller},
                              "quantizer": {delta, u_min, mode, voltage_limit}},
               "changed": {...},                          # rerun: what --set / --controller changed
               "live_changes": [...], "overridden": [...], # rerun: the recorded timeline applied / not
               "gaps": [...],                             # report: what the recording lost (empty: nothing)
               "incomplete": [...],                       # report: steps never complete in the run itself
               "notes": [...],                            # report: stale commands, live changes, clipped windows
               "metrics": {steps, windows, steps_<a>_<b>, rms_z1_pitch_<a>_<b>, ...}}]}

NaN is written as null (JSON has no NaN).
"""

from __future__ import annotations

import json
import math
from array import array
from dataclasses import asdict
from pathlib import Path

from heli_control.experiment import Scenario

from .tables import clean

__all__ = ["SCHEMA", "scenario_record", "run_record", "rerun_record", "write_metrics", "limit_text",
           "scenario_title", "disturbance_events"]

SCHEMA = "heli-metrics/1"


def limit_text(voltage_limit: float) -> str:
    return "none" if math.isinf(voltage_limit) else f"{voltage_limit:g} V"


def scenario_title(scenario: Scenario, controller: str | None = None) -> str:
    """What a figure's title says of a run: case, preset, limit (and controller)."""
    who = f"{controller.upper()}, " if controller else ""
    return f"{who}case {scenario.case}, {scenario.preset}, limit {limit_text(scenario.voltage_limit)}"


def scenario_record(scenario: Scenario) -> dict:
    """The scenario as written to ``metrics.json`` (with the preset's reference and disturbance filled in)."""
    scen = asdict(scenario)
    ref = scenario.ref()
    scen["reference"] = {"amplitude": list(ref.amplitude), "frequency": ref.frequency, "ramp": ref.ramp}
    scen["disturbance_amplitude"] = scenario.plant().disturbance.amplitude
    scen["sensor"] = scenario.sensor_model().name
    return scen


def _plain(v):
    return list(v) if isinstance(v, (tuple, array)) else v


def run_record(label: str, source: str, metrics: dict, scenario: Scenario, controller_params, **extra) -> dict:
    """One entry of ``runs``: ``controller_params`` is the controller's parameter dataclass (IRLCParams or
    PDParams) or a dict of its values."""
    params = controller_params if isinstance(controller_params, dict) else asdict(controller_params)
    quantizer = {"delta": scenario.delta, "u_min": scenario.u_min, "mode": scenario.quantizer_mode,
                 "voltage_limit": scenario.voltage_limit}
    return {"label": label, "controller": metrics["controller"], "source": source,
            "scenario": scenario_record(scenario),
            "parameters": {"controller": {k: _plain(v) for k, v in params.items()}, "quantizer": quantizer},
            **extra, "metrics": metrics}


def rerun_record(r) -> dict:
    """A rerun (heli_bringup.bag_tools.RerunResult) as a ``runs`` entry: its metrics compare the commands."""
    m = {"controller": r.controller, "steps": r.steps, "reference_max_error": r.reference_max_error}
    for row in r.rows:
        for key in ("rms_recorded", "rms_rerun", "rms_diff", "max_abs_diff"):
            m[f"{key}_{row['axis']}"] = row[key]
    return run_record(r.controller, str(r.bag), m, r.trajectory.scenario, r.parameters, changed=r.changed,
                      live_changes=[{"t": t, "values": {k: _plain(v) for k, v in c.items()}} for t, c in r.timeline],
                      overridden=[{"t": t, "parameter": name} for t, name in r.overridden])


def write_metrics(out: Path, kind: str, runs: list[dict]) -> Path:
    path = Path(out) / "metrics.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"schema": SCHEMA, "kind": kind, "runs": runs}
    path.write_text(json.dumps(clean(doc), indent=2, default=str) + "\n")
    return path


def disturbance_events(scenario: Scenario) -> list[tuple[float, str]]:
    """The figures' event lines of a simulated scenario: the disturbance onset (49), when there is one."""
    d = scenario.plant().disturbance
    return [(d.onset, "disturbance onset")] if d.amplitude > 0 and d.onset < scenario.duration else []
