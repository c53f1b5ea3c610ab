"""docs/performance.md's measured part, rendered from the dated results under docs/bench/: a new measurement is a
data file (``heli bench --json docs/bench/<date>-<label>.json``), and ``heli bench --markdown docs/bench``
rewrites the part between the page's markers; no figure is edited by hand (tests/test_pages.py holds the page
to the files)."""

from __future__ import annotations

import json
from pathlib import Path

from .report import table
from .soak import soak_table
from .targets import TARGETS, verdicts

__all__ = ["BEGIN", "END", "render", "rewrite", "results"]

BEGIN = "<!-- bench: rendered by `heli bench --markdown docs/bench` from docs/bench/*.json; not edited by hand -->"
END = "<!-- /bench -->"


def results(bench_dir: Path) -> list[tuple[str, dict]]:
    """``(file name, result)`` of every ``*.json`` in ``bench_dir``, newest first (by the result's date)."""
    out = [(p.name, json.loads(p.read_text())) for p in sorted(Path(bench_dir).glob("*.json"))]
    return sorted(out, key=lambda r: (r[1].get("date", ""), r[0]), reverse=True)


def _machine(res: dict) -> str:
    m = res.get("machine", {})
    parts = [f"{m.get('cpus', '?')} CPUs" + (f" ({m['cpu']})" if m.get("cpu") else "")]
    parts += [f"{m['memory_gib']:g} GiB" if m.get("memory_gib") else "",
              f"Linux {m['kernel']}" if m.get("kernel") else "", f"Python {m['python']}" if m.get("python") else "",
              f"host {m['host']}" if m.get("host") else ""]
    return ", ".join(p for p in parts if p)


def _section(name: str, res: dict) -> list[str]:
    kind = "soak" if "soak_minutes" in res else "faults" if "baseline" in res else "bench"
    title = {"bench": "the bench" + (" (`--quick`)" if res.get("quick") else ""),
             "soak": f"soak, {res.get('soak_minutes', 0):g} min", "faults": "stalls (`--faults`)"}[kind]
    lines = [f"### {res.get('date', '(no date)')[:10]}: {title}", "",
             f"`docs/bench/{name}`, measured on {_machine(res)}.", ""]
    if kind == "bench":
        lines += ["| target | measured | met |", "|---|---|---|"]
        lines += [f"| {target} | {value} | {'yes' if met else '**no**'} |"
                  for target, (value, met) in verdicts(res).items()]
        lines += ["", "```text", table(res), "```"]
    elif kind == "soak":
        lines += ["```text", soak_table(res), "```"]
    else:
        from ..stalls import fault_table

        lines += ["```text", fault_table(res), "```"]
    return lines + [""]


def render(bench_dir: Path) -> str:
    """The page's measured part: the targets, then every result, newest first."""
    lines = [BEGIN, "", "The targets (set for a 2-core lab PC):", ""]
    lines += [f"- {target}" for target in TARGETS]
    lines.append("")
    for name, res in results(bench_dir):
        lines += _section(name, res)
    return "\n".join([*lines, END])


def rewrite(page: Path, bench_dir: Path) -> bool:
    """Replace ``page``'s part between the markers with :func:`render`; True if it changed."""
    text = page.read_text()
    start, end = text.index(BEGIN), text.index(END) + len(END)
    new = text[:start] + render(bench_dir) + text[end:]
    if new != text:
        page.write_text(new)
    return new != text
