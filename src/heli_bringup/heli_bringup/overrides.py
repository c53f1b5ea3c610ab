"""``--set`` and ``--params`` checked against the nodes' parameter specs before any process starts.

Every value a run would give a node — its config files, the extra ``--params`` files, the
``--set NODE.PARAM=VALUE`` items — is resolved here, in that order, and checked as the node would
at start-up (name, type, range), plus the rule across nodes (the voltage limits may not disagree).
A refusal is one line naming what is wrong; nothing has started yet.
"""

from __future__ import annotations

import difflib
import importlib
import math
from pathlib import Path

import yaml

from heli_msgs_py.interface import NODE_NAMES
from heli_nodekit.peers import VOLTAGE_LIMITS

__all__ = ["parse_value", "resolve", "check_limits", "check_live", "node_specs", "EXTRA_PARAMETERS"]

#: Parameters a node has besides its spec: rclpy's use_sim_time on all (the driver is armed through its lifecycle,
#: not a parameter: heli arm, ros2 lifecycle set heli_driver activate).
EXTRA_PARAMETERS = {"use_sim_time": False}


def node_specs(node_def) -> dict:
    """``{name: ParamSpec}`` of a graph node (``NodeDef.specs``: "module:function")."""
    module, _, func = node_def.specs.partition(":")
    return {s.name: s for s in getattr(importlib.import_module(module), func)()}


def parse_value(text: str):
    """A ``--set`` value as ROS reads ``-p name:=value`` (YAML)."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def _check(node: str, name: str, value, spec, where: str, known=()):
    """The value as the node will get it, or ValueError (one line); ``known``: the node's parameter names."""
    if spec is None:
        if name in EXTRA_PARAMETERS:
            if not isinstance(value, bool):
                raise ValueError(f"{where}: {node}.{name} must be true or false, got {value!r}")
            return value
        if node == NODE_NAMES["driver"] and name == "armed":  # a parameter once; one way to arm now
            raise ValueError(f"{where}: {node} is armed through its lifecycle, not a parameter: heli arm | disarm "
                             f"(ros2 lifecycle set {node} activate | deactivate)")
        raise ValueError(f"{where}: {node} has no parameter {name!r}{_did_you_mean(name, known)}")
    try:
        value = spec.coerce(value)  # 12 for a double: what the user meant (ROS itself would refuse it)
        spec.check(value)
    except ValueError as e:
        raise ValueError(f"{where}: {node}.{e}{_nan_hint(value)}") from None
    return list(value) if isinstance(value, tuple) else value


def _did_you_mean(name: str, known) -> str:
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _nan_hint(value) -> str:
    """A hint when ``value`` (or an item of it) is text that is a float to Python but not to YAML: nan, inf."""
    items = value if isinstance(value, (list, tuple)) else [value]
    for v in items:
        if isinstance(v, str):
            try:
                float(v)
            except ValueError:
                continue
            return " (YAML writes not-a-number .nan and infinity .inf)"
    return ""


def check_live(node: str, name: str, text: str):
    """``heli param set NODE NAME TEXT`` checked as ``--set`` is, for a node of the graphs (None for any
    other node: its own services judge): the value to send, of the node's declared type (12 for a double is
    12.0), or ValueError in the start-time checks' words (the node's cross-parameter rules stay the node's)."""
    from .graphs import GRAPHS, LIVE, RECORDER

    defs = {d.name: d for g in (*GRAPHS.values(), (RECORDER, LIVE)) for d in g}
    if node not in defs or not defs[node].specs:
        return None
    specs = node_specs(defs[node])
    return _check(node, name, parse_value(text), specs.get(name), "heli param set", known=specs)


def resolve(graph, config_dir: Path, files: list[str], sets: dict[str, list[tuple[str, str]]],
            extra: dict[str, dict] | None = None) -> dict[str, dict]:
    """``{node: {param: value}}`` after config files, ``files`` and ``sets`` (``{node: [(param, text)]}``);
    ``extra``: what the orchestrator itself sets (case, duration, ...).  Raises ValueError."""
    defs = {n.name: n for n in graph}
    specs = {name: node_specs(d) for name, d in defs.items() if d.specs}
    values: dict[str, dict] = {name: {} for name in defs}

    def apply(node, name, value, where):
        if node not in defs:
            raise ValueError(f"{where}: no node {node!r} in this graph (nodes: {', '.join(defs)})")
        if node in specs:
            value = _check(node, name, value, specs[node].get(name), where, known=specs[node])
        values[node][name] = value

    for d in graph:
        for cfg in d.configs:
            _apply_file(config_dir / cfg, apply, only=set(defs), strict=False)
    for f in files:
        _apply_file(Path(f), apply, only=None, strict=True)
    for node, items in (extra or {}).items():
        for name, value in items.items():
            apply(node, name, value, "the run")
    for node, items in sets.items():
        for name, text in items:
            apply(node, name, parse_value(text), "--set")
    for node, spec in specs.items():  # what nobody set is the spec's default
        for name, s in spec.items():
            values[node].setdefault(name, list(s.default) if isinstance(s.default, tuple) else s.default)
    return values


def _apply_file(path: Path, apply, only: set | None, strict: bool) -> None:
    where = f"--params {path}" if strict else str(path.name)
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ValueError(f"{where}: not a readable params file ({e.__class__.__name__}: {e})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{where}: a params file maps node names to ros__parameters")
    for node, body in doc.items():
        node = str(node).lstrip("/")
        if only is not None and node not in only:
            continue  # a shared config file (hardware.yaml) also configures the other graph's nodes
        if not isinstance(body, dict) or not isinstance(body.get("ros__parameters"), dict):
            raise ValueError(f"{where}: {node}: expected '{node}: {{ros__parameters: {{...}}}}'")
        for name, value in body["ros__parameters"].items():
            apply(node, str(name), value, where)


def check_warm_start(values: dict[str, dict]) -> None:
    """The controller's ``warm_start`` file against the networks the run configures (ValueError, one line): the
    node would refuse it at start, after the graph came up."""
    from types import SimpleNamespace

    ctl = values.get(NODE_NAMES["controller"], {})
    if ctl.get("warm_start"):
        from heli_control.learned import load

        load(ctl["warm_start"]).check(SimpleNamespace(**ctl))


def check_limits(values: dict[str, dict]) -> None:
    """The voltage limits along the loop in order (heli_nodekit.peers.VOLTAGE_LIMITS)."""
    chain = [(NODE_NAMES[r], p) for r, p in VOLTAGE_LIMITS if NODE_NAMES[r] in values]
    for (a, pa), (b, pb) in zip(chain, chain[1:]):
        va, vb = float(values[a][pa]), float(values[b][pb])
        if va > vb and not (math.isinf(va) and math.isinf(vb)):
            raise ValueError(f"{a}.{pa} {va:g} V is above {b}.{pb} {vb:g} V, which would clip it: give them "
                             f"the same value (e.g. --set {a}.{pa}={vb:g} or {b}.{pb}={va:g})")
