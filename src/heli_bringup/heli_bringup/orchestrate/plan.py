"""The run's plan: which processes, with which argv, config files and overrides, in which order, and
what waits for what — a pure function of the options (no process started; tests/test_orchestrate.py).

Every value is checked against the nodes' specs and the voltage-limit rule here, before anything starts.
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from heli_msgs_py.interface import NODE_NAMES

from ..graphs import COMPOSED_MODULES, GRAPHS, LIVE, RECORDER, expected_publishers, node_names
from ..paths import config_dir
from .options import RECORDER_GRACE, RT_PRIORITY, SPLIT_COMMAND_LOSS_TRIP, RunOptions, check_free_space, graph_of, split

__all__ = ["ChildSpec", "Plan", "plan", "parse_sets", "ros_value", "plant_waits_for", "COMPOSED"]

#: The composed graph's process name.
COMPOSED = "heli_composed"


@dataclass(frozen=True)
class ChildSpec:
    """One process of the run: what it runs, the nodes it holds, its role in the start order."""

    name: str
    argv: tuple[str, ...]
    nodes: tuple[str, ...]
    role: str  # "observer" (started first), "consumer", "plant" (started last)
    grace: float = 5.0  # s between SIGTERM and SIGKILL
    files: tuple[tuple[Path, str], ...] = ()  # (path, text): written at its start, removed at its stop
    with_remote_recorder: tuple[str, ...] = ()  # -p items it gets when the other side runs a recorder

    def argv_for(self, remote: set[str]) -> list[str]:
        """Its argv, given the nodes the other side runs (``--only``)."""
        extra = [a for item in self.with_remote_recorder for a in ("-p", item)] if RECORDER.name in remote else []
        return [*self.argv, *extra]


@dataclass(frozen=True)
class Plan:
    """The run's processes in stop order (plant first, its consumers, the live view, the recorder last)."""

    children: tuple[ChildSpec, ...]
    here: tuple[str, ...]  # the graph's nodes this run starts
    elsewhere: tuple[str, ...]  # ... and those another orchestrator runs (--only)

    def role(self, role: str) -> list[ChildSpec]:
        return [c for c in self.children if c.role == role]

    @property
    def plant(self) -> ChildSpec | None:
        plants = self.role("plant")
        return plants[0] if plants else None


def plan(opt: RunOptions, scratch: Path | None = None) -> Plan:
    """The run's plan (ValueError, one line, for anything refused); ``scratch``: where generated params
    files go (default: the temporary directory)."""
    if opt.hardware and opt.lockstep:
        raise ValueError("the hardware graph runs in real time (no --lockstep)")
    graph = graph_of(opt)
    here, elsewhere = split(opt)
    sets = checked_sets(opt, graph, parse_sets(opt.sets, graph))
    per_node = _node_items(opt, graph, here, elsewhere, sets)
    observers = _observers(opt, sets)
    if opt.composed:
        scratch = Path(tempfile.gettempdir()) if scratch is None else scratch
        overrides = scratch / f"heli-overrides-{os.getpid()}-{id(opt):x}.yaml"
        argv = [sys.executable, "-m", COMPOSED_MODULES["hardware" if opt.hardware else "sim"], "--ros-args"]
        argv += [a for cfg in _config_order(graph) for a in ("--params-file", str(config_dir() / cfg))]
        argv += [*_params_files(opt), "--params-file", str(overrides)]
        loop = [ChildSpec(COMPOSED, tuple(argv), node_names(graph), "plant",
                          files=((overrides, _override_text(per_node)),))]
        return Plan(tuple(loop + observers), here, elsewhere)
    loop = []
    for i, n in enumerate(n for n in graph if n.name in here):
        argv = [sys.executable, "-m", n.module, "--ros-args"]
        argv += [a for cfg in n.configs for a in ("--params-file", str(config_dir() / cfg))]
        argv += [*_params_files(opt), *(a for item in per_node[n.name] for a in ("-p", item))]
        is_plant = n.name == graph[0].name
        loop.append(ChildSpec(n.name, tuple(argv), (n.name,), "plant" if is_plant else "consumer",
                              with_remote_recorder=tuple(plant_waits_for(opt, {RECORDER.name})) if is_plant else ()))
    return Plan(tuple(loop + observers), here, elsewhere)


def _params_files(opt: RunOptions) -> list[str]:
    return [a for f in opt.params for a in ("--params-file", str(Path(f).resolve()))]


def _node_items(opt: RunOptions, graph, here, elsewhere, sets: dict[str, list[str]]) -> dict[str, list[str]]:
    """Each loop node's ``-p`` items: what the options say, who publishes what, then the user's ``--set``."""
    subscribers = opt.wait_for_subscribers + (1 if opt.record else 0)
    base = {
        "heli_sim": [f"case:={opt.case}", f"lockstep:={'true' if opt.lockstep else 'false'}",
                     f"duration:={float(opt.duration)!r}", f"wait_for_subscribers:={subscribers}"]
                    + (["wait_for_recorder:=true"] if opt.record and opt.lockstep and _records_measurements(opt)
                       else []),
        # the orchestrator drives the driver's lifecycle (configure, then activate: the "arm" phase)
        "heli_driver": ["initial_state:=unconfigured", f"duration:={float(opt.duration)!r}",
                        f"wait_for_subscribers:={subscribers}",
                        f"emulated_case:={opt.case}"] + (["board:=emulated"] if opt.emulated else [])
                       + (["wait_for_reset:=true"] if opt.wait_for_reset else [])
                       + ([f"realtime_priority:={RT_PRIORITY}", "lock_memory:=true"] if opt.rt else []),
        "heli_controller": [f"controller:={opt.controller}"],
        "heli_quantizer": [],
    }
    if elsewhere and NODE_NAMES["driver"] in here:  # the rest of the loop is on another host
        base["heli_driver"] += [f"remote_nodes:={','.join(elsewhere)}",
                                f"command_loss_trip:={SPLIT_COMMAND_LOSS_TRIP!r}"]
    # lockstep: the plant is the time source and the recorder runs on /clock (log time = sim time); the
    # controller and quantizer are driven by the measurements' stamps (docs/graph.md "Timing modes")
    expected = f"expected_publishers:={expected_publishers(graph)}"
    return {n.name: base[n.name] + [expected] + sets.get(n.name, []) for n in graph}


def _observers(opt: RunOptions, sets: dict[str, list[str]]) -> list[ChildSpec]:
    """The live view and the recorder (they only subscribe), in stop order: the recorder records the
    live view's final report."""
    out = []
    py = sys.executable
    if opt.live is not None:
        argv = [py, "-m", LIVE.module, "--ros-args", "-p", f"port:={opt.live}", "-p", f"host:={opt.live_host}"]
        argv += [a for item in sets.get(LIVE.name, []) for a in ("-p", item)]
        out.append(ChildSpec(LIVE.name, tuple(argv), (LIVE.name,), "observer"))
    if opt.record:
        bag = Path(opt.record).resolve()
        if bag.exists() and any(bag.iterdir()):
            raise ValueError(f"--record: {bag} exists and is not empty")
        check_free_space(bag, opt)
        argv = [py, "-m", RECORDER.module, "--ros-args", "-p", f"output:={bag}"]
        items = (["use_sim_time:=true"] if opt.lockstep else []) + sets.get(RECORDER.name, [])
        argv += [a for item in items for a in ("-p", item)]
        out.append(ChildSpec(RECORDER.name, tuple(argv), (RECORDER.name,), "observer", grace=RECORDER_GRACE))
    return out


def parse_sets(sets: list[str], graph=GRAPHS["sim"]) -> dict[str, list[tuple[str, str]]]:
    """``node.param=value`` -> ``{node: [(param, value text), ...]}``."""
    out: dict[str, list[tuple[str, str]]] = {}
    known = [*node_names(graph), RECORDER.name, LIVE.name]
    for s in sets:
        key, sep, value = s.partition("=")
        node, dot, param = key.partition(".")
        if not sep or not dot or not node or not param:
            raise ValueError(f"--set wants node.param=value, got {s!r}")
        if node not in known:
            raise ValueError(f"--set: unknown node {node!r} (known: {', '.join(known)})")
        out.setdefault(node, []).append((param, value))
    return out


def ros_value(value) -> str:
    """A value as ``-p name:=value`` text (YAML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return ".inf" if value == math.inf else "-.inf" if value == -math.inf else repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(ros_value(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)
    return str(value)


def checked_sets(opt: RunOptions, graph, sets: dict) -> dict[str, list[str]]:
    """Every value of the run checked against the nodes' specs and the limit rule before anything starts
    (ValueError, one line); returns each node's ``-p`` items of ``--set``, as the node will read them."""
    from ..overrides import check_limits, check_warm_start, resolve

    for f in opt.params:
        if not Path(f).is_file():
            raise ValueError(f"--params: no such file {f}")
    values = resolve([*graph, RECORDER, LIVE], config_dir(), opt.params, sets)
    check_limits(values)
    check_warm_start(values)
    return {node: [f"{name}:={ros_value(values[node][name])}" for name, _ in items] for node, items in sets.items()}


def _config_order(graph) -> list[str]:
    """One params-file list for all the graph's nodes that keeps each node's order (a file named again
    moves to the end: hardware.yaml after controller.yaml and quantizer.yaml, which it overrides)."""
    order: list[str] = []
    for n in graph:
        for cfg in n.configs:
            if cfg in order:
                order.remove(cfg)
            order.append(cfg)
    return order


def _records_measurements(opt: RunOptions) -> bool:
    """Does the recorder record /heli/joint_states (its progress is the last one written)?"""
    from heli_msgs_py.interface import TOPICS

    from ..overrides import parse_value

    topics = ""
    for item in opt.sets:
        key, _, value = item.partition("=")
        if key == f"{RECORDER.name}.topics":
            topics = str(parse_value(value) or "")
    return not topics.strip() or TOPICS["joint_states"] in [t.strip() for t in topics.split(",")]


def _override_text(per_node: dict[str, list[str]]) -> str:
    """A params file with each node's overrides (composed mode runs all nodes in one process)."""
    import yaml

    doc = {}
    for node, items in per_node.items():
        params = {}
        for item in items:
            k, _, v = item.partition(":=")
            params[k] = yaml.safe_load(v)
        doc[node] = {"ros__parameters": params}
    return yaml.safe_dump(doc)


def plant_waits_for(opt: RunOptions, remote: set[str]) -> list[str]:
    """The plant's extra ``-p`` items when the other side runs a recorder: it counts among the
    measurements' subscribers (it subscribes last, once the loop is there), and a lockstep plant keeps
    within its window (heli_sim ``wait_for_recorder``), as with a recorder on this side."""
    if RECORDER.name not in remote:
        return []
    extra = [f"wait_for_subscribers:={opt.wait_for_subscribers + (1 if opt.record else 0) + 1}"]
    if opt.lockstep and not opt.record:
        extra.append("wait_for_recorder:=true")
    return extra
