"""Batch reproduction of Section IV (no ROS): the runs, their metrics, ``metrics.json`` and figures."""

from __future__ import annotations

import time
from pathlib import Path

from heli_control.experiment import Scenario, metrics, run

from .results import disturbance_events, run_record, scenario_title, write_metrics

__all__ = ["run_batch", "controller_overrides"]


def controller_overrides(sets: list[str]) -> dict:
    """``heli_controller.PARAM=VALUE`` items (as ``run --set``) -> typed IRLC parameter overrides, checked by
    the controller node's spec (so batch refuses what the node would)."""
    from dataclasses import fields

    import yaml

    from heli_control.controller_params import controller_specs
    from heli_control.irlc import IRLCParams

    from .bag_tools import CONTROLLER_NODE, parse_controller_sets

    specs = {s.name: s for s in controller_specs()}
    names = {f.name for f in fields(IRLCParams)}
    out = {}
    for name, text in parse_controller_sets(sets).items():
        if name not in names:
            raise ValueError(f"--set: {name!r} is not a parameter of the IRLC controllers ({CONTROLLER_NODE})")
        value = specs[name].check(yaml.safe_load(text))
        out[name] = tuple(value) if isinstance(value, list) else value
    return out


def run_batch(names: list[str], scenario: Scenario, out: Path, windows=None,
              overrides: dict | None = None, loop: str = "auto", warm_start=None) -> tuple[list[dict], list[Path]]:
    """Run each controller of ``names`` through ``scenario`` (the IRLC family with ``overrides``, see
    :func:`controller_overrides`; ``loop`` as heli_control.experiment.run's); write ``metrics.json``
    (heli_bringup.results) and the figures (controllers overlaid) into ``out``.  Returns (metrics per controller,
    each with the ``loop`` that ran it, figure paths); ``warm_start`` (heli_control.learned.Learned): where the
    IRLC family starts from (PD learns nothing: it runs as always)."""
    from heli_control.figures import write_figures

    out.mkdir(parents=True, exist_ok=True)
    runs, rows, records = [], [], []
    for name in names:
        t0 = time.perf_counter()
        irlc = name != "pd"  # PD: its own parameters, nothing learned
        tr = run(name, scenario, loop=loop, warm_start=warm_start if irlc else None,
                 **((overrides or {}) if irlc else {}))
        m = metrics(tr, windows=windows)
        m["wall_s"] = time.perf_counter() - t0
        m["loop"] = tr.loop
        runs.append(tr)
        rows.append(m)
        records.append(run_record(name, "batch", m, scenario, tr.params))
    write_metrics(out, "batch", records)
    window = tuple(rows[0]["windows"][-1]) if rows and rows[0]["windows"] else None
    return rows, write_figures(runs, out, title=scenario_title(scenario), events=disturbance_events(scenario),
                               window=window)

