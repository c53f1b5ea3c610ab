"""Bag tools as library functions (they return data; the ``heli`` verbs print it): report, rerun,
the publishers' counts against the bag's, and the summary ``bag info`` shows."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from heli_msgs_py.bag import BagError, read_info, read_parameters

from .tables import clean

__all__ = ["report", "rerun", "rerun_values", "published_vs_recorded", "RerunResult", "CONTROLLER_NODE"]

CONTROLLER_NODE = "heli_controller"


def report(bag: Path, out: Path, title: str = "") -> tuple[dict, list[Path], int]:
    """Metrics (as batch computes them) and figures of the run in ``bag``; returns (metrics, figures, steps)."""
    from heli_control.experiment import metrics
    from heli_control.figures import write_figures

    from .from_messages import trajectory_from_bag

    tr = trajectory_from_bag(bag)
    if len(tr.t) == 0:
        raise BagError(f"{bag}: no complete control step recorded")
    m = metrics(tr)
    m["controller_us_median"] = float("nan")  # wall time per step is not in the bag
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(clean(m), indent=2) + "\n")
    paths = write_figures([tr], out, title=title or f"({Path(bag).name})")
    return m, paths, len(tr.t)


def parse_controller_sets(sets: list[str]) -> dict[str, str]:
    """``heli_controller.PARAM=VALUE`` items (the syntax of ``run --set``) -> ``{param: value text}``."""
    out = {}
    for item in sets:
        key, sep, text = item.partition("=")
        node, dot, name = key.partition(".")
        if not sep or not dot or node != CONTROLLER_NODE or not name:
            raise ValueError(f"--set wants {CONTROLLER_NODE}.PARAM=VALUE (rerun runs the controller only), "
                             f"got {item!r}")
        out[name] = text
    return out


def rerun_values(recorded: dict, sets: list[str], controller: str | None) -> dict:
    """The recorded controller parameters with ``controller`` and ``sets`` applied (checked by the spec)."""
    import yaml

    from heli_control.controller_node import controller_specs

    specs = {s.name: s for s in controller_specs()}
    values = {name: specs[name].check(recorded[name]) if name in recorded else s.default for name, s in specs.items()}
    if controller:
        values["controller"] = specs["controller"].check(controller)
    for name, text in parse_controller_sets(sets).items():
        if name not in specs:
            raise ValueError(f"--set: {CONTROLLER_NODE} has no parameter {name!r}")
        values[name] = specs[name].check(yaml.safe_load(text))
    return values


@dataclass
class RerunResult:
    bag: Path
    controller: str
    steps: int
    changed: dict  # parameter -> new value (those that differ from the recording)
    rows: list[dict]  # per axis: rms of recorded / rerun commands, rms and max of the difference (V)
    reference_max_error: float  # max |x_d recomputed - x_d recorded|, rad
    t: np.ndarray
    u_recorded: np.ndarray
    u_rerun: np.ndarray


def rerun(bag: Path, sets: list[str], controller: str | None) -> RerunResult:
    """Offline what-if: the recorded measurements through another controller (or other gains), open loop."""
    from heli_control.controller_node import build_config
    from heli_control.controllers import controller_from_params
    from heli_control.experiment import open_loop
    from heli_sim.model import PRESETS

    from .from_messages import trajectory_from_bag

    parse_controller_sets(sets)  # the command line first, before the bag is read
    tr = trajectory_from_bag(bag)
    recorded = read_parameters(bag).get(CONTROLLER_NODE)
    if recorded is None:
        raise BagError(f"{bag}: no {CONTROLLER_NODE} parameters recorded")
    values = rerun_values(recorded, sets, controller)
    cfg = build_config(values)
    ctrl = controller_from_params(cfg.controller, cfg.params, PRESETS[cfg.preset])
    n = len(tr.t)
    u = open_loop(ctrl, tr.t, tr.x, cfg.reference)
    ref_err = float(np.max(np.abs(np.array([cfg.reference(t).xd for t in tr.t]) - tr.xd))) if n else 0.0
    diff = u - tr.u
    rows = []
    for i, axis in enumerate(("pitch", "yaw")):
        rows.append({"axis": axis, "rms_recorded": float(np.sqrt(np.mean(tr.u[:, i] ** 2))),
                     "rms_rerun": float(np.sqrt(np.mean(u[:, i] ** 2))),
                     "rms_diff": float(np.sqrt(np.mean(diff[:, i] ** 2))),
                     "max_abs_diff": float(np.max(np.abs(diff[:, i])))})
    plain = lambda v: list(v) if isinstance(v, tuple) else v  # noqa: E731
    changed = {k: plain(v) for k, v in values.items() if k not in recorded or recorded[k] != plain(v)}
    return RerunResult(Path(bag), cfg.controller, n, changed, rows, ref_err, tr.t, tr.u, u)


def published_vs_recorded(bag) -> dict[str, tuple[int, int]]:
    """``{topic: (published, recorded)}`` for every topic whose publishers count what they send (the
    ``published[<topic>]`` values in their last /diagnostics report in the bag); /diagnostics is
    counted per node (``/diagnostics <node>``), the recorder's own excluded (it reports while recording)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from heli_msgs_py.bag import iter_messages
    from heli_msgs_py.interface import NODE_NAMES, TOPICS

    diag = TOPICS["diagnostics"]
    last, statuses = {}, {}
    for _t, _l, _p, data in iter_messages(bag, [diag]):
        for st in deserialize_message(data, DiagnosticArray).status:
            last[st.name] = {kv.key: kv.value for kv in st.values}
            statuses[st.name] = statuses.get(st.name, 0) + 1
    recorded = {t["name"]: t["count"] for t in read_info(bag).topics}
    out: dict[str, tuple[int, int]] = {}
    for node, values in sorted(last.items()):
        for key, value in values.items():
            if not key.startswith("published["):
                continue
            topic = key[len("published["):-1]
            if topic == diag:
                if node != NODE_NAMES["recorder"]:
                    out[f"{diag} {node}"] = (int(value), statuses[node])
                continue
            sent = out.get(topic, (0, 0))[0] + int(value)
            out[topic] = (sent, recorded.get(topic, 0))
    return out
