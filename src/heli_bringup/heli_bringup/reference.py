"""The reference pages written from the code's own definitions, so they cannot drift: docs/parameters.md from
every node's parameter specs (tests/test_pages.py holds the page equal to :func:`parameters_page`).

    python -m heli_bringup.reference > docs/parameters.md
"""

from __future__ import annotations

import math

from .graphs import HARDWARE_GRAPH, LIVE, RECORDER, SIM_GRAPH
from .overrides import node_specs

__all__ = ["parameters_page", "NODES"]

#: The nodes the page lists, in its order (the driver from the hardware graph).
NODES = (*SIM_GRAPH, HARDWARE_GRAPH[0], RECORDER, LIVE)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "inf" if v == math.inf else "-inf" if v == -math.inf else f"{v:g}"
    if isinstance(v, tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, str):
        return f'"{v}"' if v else '""'
    return str(v)


def _allowed(spec) -> str:
    if spec.choices:
        return " \\| ".join(_value(c) for c in spec.choices)
    if spec.lo is None and spec.hi is None:
        return ""
    text = spec.allowed()
    return text + (f", {spec.length} values" if spec.length else "")


def parameters_page() -> str:
    lines = ["# Parameters", "",
             "Every node's parameters, written from its spec (`python -m heli_bringup.reference > docs/parameters.md`;",
             "a test holds this page to the code). *live*: retunable while the node runs (`ros2 param set`,",
             "`heli param set`); a refused value is answered with the reason and the node keeps the old one. Defaults",
             "are the batch defaults; `config/*.yaml` carries them (and `config/hardware.yaml` the hardware graph's).",
             "How the parameters, the live changes and the voltage-limit rule work: [graph.md](graph.md#parameters).",
             ""]
    for node in NODES:
        lines += [f"## {node.name}", "", "| parameter | default | allowed | | meaning |", "|---|---|---|---|---|"]
        for spec in node_specs(node).values():
            meaning = spec.description.replace("|", "\\|")
            lines.append(f"| `{spec.name}` | `{_value(spec.default)}` | {_allowed(spec)} | "
                         f"{'read-only' if spec.read_only else 'live'} | {meaning} |")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


if __name__ == "__main__":
    print(parameters_page(), end="")
