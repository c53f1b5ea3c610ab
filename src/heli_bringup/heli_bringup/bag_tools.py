"""Bag tools as library functions (they return data; the ``heli`` verbs print it): report (refusing
gapped data), rerun (with the recorded parameter timeline), the recorded parameters that differ
from the defaults."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from heli_bag.storage import BagError, read_parameters

__all__ = ["report", "Report", "GapsError", "rerun", "parameter_timeline", "rerun_values", "RerunResult",
           "recorded_config", "non_defaults", "CONTROLLER_NODE", "run_notes", "paper_case"]

CONTROLLER_NODE = "heli_controller"
#: Parameters each run sets for itself (heli_bringup.orchestrate), not settings of the experiment.
RUN_PLUMBING = {"expected_publishers", "wait_for_subscribers", "duration", "lockstep", "wait_for_recorder",
                "emulated_case", "board", "use_sim_time"}


class GapsError(BagError):
    """A report asked of gapped data (without ``allow_gaps``): ``gaps`` names each, per bag."""

    def __init__(self, gaps: dict[str, list[str]]):
        lines = [f"{bag}: {g}" for bag, items in gaps.items() for g in items]
        super().__init__("the recording has gaps; metrics over it would not be the run's:\n  " + "\n  ".join(lines)
                         + "\n(--allow-gaps computes them over the steps present, each saying over how many)")
        self.gaps = gaps


@dataclass
class Report:
    labels: list[str]
    metrics: list[dict]
    gaps: dict[str, list[str]]  # bag -> what it lost (only bags with gaps)
    incomplete: dict[str, list[str]]  # bag -> steps never published (only bags with such)
    non_defaults: dict[str, list[str]]  # bag -> recorded parameters that differ from the defaults
    figures: list[Path]
    exports: list[Path]
    steps: list[int]
    notes: list[list[str]]  # per run: what the verdict should flag (stale commands, live changes, clipped windows)
    case: int | None  # the paper's case every run is of (paper preset), else None


def recorded_config(params: dict[str, dict]):
    """The controller configuration (heli_control.controller_node.Config) the run started with."""
    from heli_control.controller_node import build_config

    recorded = params.get(CONTROLLER_NODE)
    if recorded is None:
        raise BagError(f"no {CONTROLLER_NODE} parameters recorded")
    return build_config(rerun_values(recorded, [], None))


def non_defaults(params: dict[str, dict]) -> list[str]:
    """``node.name = value (default d)`` for every recorded parameter of the loop nodes that differs from
    what the graph gets from the config files (heli_bringup.overrides.resolve); the per-run plumbing
    (duration, lockstep, ...) left out."""
    from .graphs import GRAPHS
    from .overrides import resolve
    from .paths import config_dir

    graph = GRAPHS["hardware" if "heli_driver" in params else "sim"]
    defaults = resolve(graph, config_dir(), [], {})
    out = []
    for node in (n.name for n in graph):
        for name, value in sorted(params.get(node, {}).items()):
            if name in RUN_PLUMBING or name not in defaults[node]:
                continue
            if value != defaults[node][name]:
                out.append(f"{node}.{name} = {value} (default {defaults[node][name]})")
    return out


def file_name(label: str) -> str:
    """A run's label as a file name: ``IRLC (rec1)`` -> ``irlc-rec1`` (lower case, one dash between words)."""
    import re

    return re.sub(r"[^a-z0-9.]+", "-", label.lower()).strip("-.") or "run"


def run_labels(controllers: list[str], bags: list[Path]) -> list[str]:
    """Column and legend names: the controller, with the bag's name where that is not unique."""
    unique = len(set(controllers)) == len(controllers)
    return [c.upper() if unique else f"{c.upper()} ({Path(b).name})" for c, b in zip(controllers, bags)]


def run_notes(bag: Path, end: float, requested, used) -> list[str]:
    """What a person should know of a recorded run before trusting its metrics: stale commands (the plant
    held the previous one), live parameter changes (the metrics mix the settings), resumes after stalls,
    and windows clipped to the run or to the shortest of the runs compared (``requested``: the windows
    asked for, None: the defaults; ``used``: the windows the metrics are over; ``end``: the run's end, s)."""
    from .from_messages import last_diagnostics, lifecycle_events
    from heli_control.experiment import window_label
    from .verdict import STALE_FRACTION

    out = []
    diag = last_diagnostics(bag)
    plant = diag.get("heli_sim") or diag.get("heli_driver") or {}
    stale = float(plant.get("stale_fraction", "0") or 0)
    if stale > STALE_FRACTION:
        out.append(f"{100 * stale:.2f} % stale commands (the plant held the previous command)")
    warm = read_parameters(bag).get(CONTROLLER_NODE, {}).get("warm_start", "")
    if warm:
        out.append(f"warm start: the controller started from the learned state in {warm}")
    events = lifecycle_events(bag)
    if events:
        out.append("the driver " + ", ".join(f"{what} at t = {t:.2f} s" for t, what in events)
                   + " (its lifecycle, /heli_driver/transition_event)")
    resumes = int(diag.get(CONTROLLER_NODE, {}).get("resumes", "0") or 0)
    if resumes:
        out.append(f"{resumes} resume(s) after a stall (the controller's /diagnostics)")
    try:
        timeline = parameter_timeline(bag)
    except BagError as e:
        timeline, out = [], out + [str(e)]
    for ns, change in timeline:
        values = ", ".join(f"{k} = {v}" for k, v in change.items())
        out.append(f"live change at t = {ns * 1e-9:.2f} s: {values} (the metrics span both settings)")
    for a, b in requested or []:
        if b is not None and b > end + 1e-6:
            out.append(f"window {window_label(a, b)} clipped to the run's end, {end:.2f} s")
    if requested is None and used and used[-1][1] < end - 1e-6:
        out.append(f"metrics up to {used[-1][1]:.2f} s, the shortest run's end (this run goes on to {end:.2f} s)")
    return out


def report(bags: list[Path], out: Path, allow_gaps: bool = False, windows=None, export=()) -> Report:
    """Metrics (as batch computes them), figures and exports of the runs in ``bags`` (overlaid); refuses
    gapped data (:class:`GapsError`) unless ``allow_gaps``."""
    from heli_control.experiment import WINDOW_STARTS, metrics
    from heli_control.figures import write_figures
    from heli_control.pose_figure import write_pose_figure

    from .export import write_trajectory
    from .from_messages import read_run
    from .results import disturbance_events, run_record, scenario_title, write_metrics

    bags = [Path(b) for b in bags]
    runs = [read_run(b) for b in bags]
    for b, r in zip(bags, runs):
        if len(r.trajectory.t) == 0:
            raise BagError(f"{b}: no complete control step recorded")
    gaps = {str(b): r.gaps for b, r in zip(bags, runs) if r.gaps}
    if gaps and not allow_gaps:
        raise GapsError(gaps)
    trs = [r.trajectory for r in runs]
    labels = run_labels([tr.controller for tr in trs], bags)
    requested = windows
    if windows is None and len(trs) > 1:  # runs compared over the same windows: up to the shortest run's end
        end = min(float(tr.t[-1]) for tr in trs)
        windows = [(a, end) for a in WINDOW_STARTS]
    rows, records, exports, notes = [], [], [], []
    for label, b, r, tr in zip(labels, bags, runs, trs):
        m = metrics(tr, windows=windows)
        notes.append(run_notes(b, float(tr.t[-1]), requested, [tuple(w) for w in m["windows"]]))
        m["controller_us_median"] = float("nan")  # wall time per step is not in the bag
        rows.append(m)
        records.append(run_record(label, str(b), m, tr.scenario, recorded_config(r.parameters).params,
                                  gaps=r.gaps, incomplete=r.incomplete, non_defaults=non_defaults(r.parameters),
                                  notes=notes[-1]))
        stem = "trajectory" if len(bags) == 1 else f"trajectory-{file_name(label)}"
        exports += [write_trajectory(tr, out / f"{stem}.{kind}", kind) for kind in export]
    write_metrics(out, "report", records)
    scen = {scenario_title(tr.scenario) for tr in trs}
    title = scen.pop() if len(scen) == 1 else f"{len(trs)} runs"
    if len(trs) == 1:
        title = scenario_title(trs[0].scenario, trs[0].controller)
    sims = [tr.scenario for r, tr in zip(runs, trs) if "heli_sim" in r.parameters]  # the rig has no such event
    events = disturbance_events(sims[0]) if sims and len({(s.case, s.preset) for s in sims}) == 1 else []
    window = tuple(rows[0]["windows"][-1]) if rows[0]["windows"] else None
    figures = write_figures(trs, out, title=title, labels=labels, events=events, window=window)
    for label, tr in zip(labels, trs):  # the machine in 3D at chosen instants, per run (the live view's geometry)
        name = "pose.png" if len(trs) == 1 else f"pose-{file_name(label)}.png"
        figures.append(write_pose_figure(tr, out / name, title=label if len(trs) > 1 else title, events=events))
    return Report(labels, rows, gaps, {str(b): r.incomplete for b, r in zip(bags, runs) if r.incomplete},
                  {str(b): non_defaults(r.parameters) for b, r in zip(bags, runs)}, figures, exports,
                  [len(tr.t) for tr in trs], notes, paper_case([tr.scenario for tr in trs]))


def paper_case(scenarios) -> int | None:
    """The case of Section IV every scenario reproduces (the paper preset, one case), else None."""
    cases = {s.case for s in scenarios if s.preset == "paper"}
    return cases.pop() if len(cases) == 1 and all(s.preset == "paper" for s in scenarios) else None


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

    from heli_control.controller_params import controller_specs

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
    timeline: list[tuple[float, dict]]  # (plant time, {parameter: value}) of each recorded live change applied
    overridden: list[tuple[float, str]]  # (plant time, parameter) of recorded changes --set replaced
    trajectory: object = None  # the recorded heli_control.experiment.Trajectory
    parameters: object = None  # the rerun's controller parameters at t = 0


def parameter_timeline(bag: Path) -> list[tuple[int, dict]]:
    """The controller's live parameter changes: ``[(stamp_ns, {name: value}), ...]``, each in effect from
    the measurement stamped ``stamp_ns`` on.  The values come from /parameter_events; the step from
    /heli/controller/parameters_applied (the count of changes the controller had accepted when it
    took them).  Changes made before the recorder subscribed are in its parameter snapshot."""
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.parameter import parameter_value_to_python
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    from heli_bag.storage import iter_messages
    from heli_control.controller_params import controller_specs
    from heli_msgs_py.interface import APPLIED, TOPICS

    names = {spec.name for spec in controller_specs()}
    events, applied = [], []
    for topic, _log, _pub, data in iter_messages(bag, [TOPICS["parameter_events"], TOPICS["parameters_applied"]]):
        if topic == TOPICS["parameters_applied"]:
            values, ns = APPLIED.read(deserialize_message(data, Float64MultiArray))
            applied.append((int(values[0]), ns))
            continue
        ev = deserialize_message(data, ParameterEvent)
        if ev.node.lstrip("/") != CONTROLLER_NODE:
            continue
        change = {p.name: parameter_value_to_python(p.value) for p in ev.changed_parameters if p.name in names}
        if change:
            events.append(change)
    if not applied:
        if events:
            raise BagError(f"{bag}: {len(events)} live parameter changes of {CONTROLLER_NODE} recorded, but not "
                           f"the steps they took effect at (a bag from before parameters_applied)")
        return []
    applied.sort(key=lambda a: a[0])
    offset = applied[-1][0] - len(events)  # accepted before the recorder heard the events: in the snapshot
    timeline, done = [], 0
    for count, ns in applied:
        upto = max(count - offset, 0)
        if upto <= done:
            continue
        merged = {}
        for change in events[done:upto]:
            merged.update(change)
        timeline.append((ns, merged))
        done = upto
    return timeline


def rerun(bag: Path, sets: list[str], controller: str | None) -> RerunResult:
    """Offline what-if: the recorded measurements through the controller again, open loop, with the
    recorded parameter timeline (:func:`parameter_timeline`) applied at its steps; ``controller`` and
    ``sets`` override from t = 0 (a recorded change of an overridden parameter is not applied)."""
    from heli_control.controller_node import build_config
    from heli_control.controllers import controller_from_params
    from heli_sim.presets import plant_params

    from .from_messages import answered_steps, trajectory_from_bag

    fixed = parse_controller_sets(sets)  # the command line first, before the bag is read
    if controller:
        fixed["controller"] = controller
    tr = trajectory_from_bag(bag)
    recorded = read_parameters(bag).get(CONTROLLER_NODE)
    if recorded is None:
        raise BagError(f"{bag}: no {CONTROLLER_NODE} parameters recorded")
    values = rerun_values(recorded, sets, controller)
    timeline = parameter_timeline(Path(bag))
    cfg = build_config(values)
    start = cfg.params
    ctrl = controller_from_params(cfg.controller, cfg.params, plant_params(cfg.preset))
    if cfg.warm_start is not None:  # the recorded run started from it: so does its rerun
        ctrl.warm_start(cfg.warm_start)
    # the steps the controller answered (a step whose command the quantizer dropped is one it learned from)
    stamps, ys, recorded_u, refs = answered_steps(bag)
    t = stamps * 1e-9
    n = len(t)
    u = np.zeros((n, 2))
    ref_err = 0.0
    applied, overridden, pending = [], [], list(timeline)
    for k in range(n):
        change = {}
        while pending and pending[0][0] <= stamps[k]:
            change.update(pending.pop(0)[1])
        if change:
            overridden += [(t[k], name) for name in change if name in fixed]
            change = {name: v for name, v in change.items() if name not in fixed}
        if change:
            values = rerun_values({**values, **change}, [], None)
            new = build_config(values)
            if new.controller != cfg.controller:
                ctrl = controller_from_params(new.controller, new.params, plant_params(new.preset))
            else:
                ctrl.set_params(new.params)
            cfg = new
            applied.append((float(t[k]), change))
        ref = cfg.reference(t[k])
        if stamps[k] in refs:
            ref_err = max(ref_err, float(np.max(np.abs(ref.xd - refs[stamps[k]]))))
        u[k] = ctrl.update(t[k], t[k] - t[k - 1] if k else 0.0, ys[k], ref)
    diff = u - recorded_u
    rows = []
    for i, axis in enumerate(("pitch", "yaw")):
        rows.append({"axis": axis, "rms_recorded": float(np.sqrt(np.mean(recorded_u[:, i] ** 2))),
                     "rms_rerun": float(np.sqrt(np.mean(u[:, i] ** 2))),
                     "rms_diff": float(np.sqrt(np.mean(diff[:, i] ** 2))),
                     "max_abs_diff": float(np.max(np.abs(diff[:, i])))})
    start_values = rerun_values(recorded, sets, controller)
    plain = lambda v: list(v) if isinstance(v, tuple) else v  # noqa: E731
    changed = {k: plain(v) for k, v in start_values.items() if k not in recorded or recorded[k] != plain(v)}
    return RerunResult(Path(bag), build_config(start_values).controller, n, changed, rows, ref_err, t, recorded_u,
                       u, applied, overridden, tr, start)
