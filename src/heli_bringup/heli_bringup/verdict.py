"""The verdict block of ``heli batch`` and ``heli report``: who wins each metric, whether the constraint
held, what the paper claims beside what was measured, and the warnings an engineer looks for first
(bang-bang commands, saturation, stale commands, live changes, clipped windows).

Pure: metrics dicts (heli_control.experiment.metrics) in, lines out."""

from __future__ import annotations

import math
import re

from heli_control.experiment import window_label, window_tag

__all__ = ["verdict_lines", "run_warnings", "BANG_BANG_V", "SATURATED_FRACTION", "STALE_FRACTION", "TIE"]

#: p95 of |u[k] - u[k-1]| above this (V per step) is a bang-bang command (IRLC: 0.07-0.3 V; RLC: 15-25 V).
BANG_BANG_V = 2.0
#: More steps than this at the voltage limit is worth a warning (the paper's runs never saturate for long).
SATURATED_FRACTION = 0.05
#: More stale commands than this (the plant held the previous command) is worth a warning.
STALE_FRACTION = 0.01
#: Two RMS values closer than this (relative) are a tie: the host's noise, not a winner.
TIE = 0.01

#: What Section IV claims of each case (the paper prints figures, no numbers: Figs. 2-5 and their text).
_HELD = "|x1| < Kc = (0.368, 0.281) rad held"
PAPER_CLAIMS = {1: f"IRLC slightly better than ANNC and RLC, {_HELD} (case 1, Figs. 2-3)",
                2: f"IRLC significantly better than ANNC and RLC, {_HELD} (case 2, Figs. 4-5)"}
#: The block fits this many columns (as the table does); longer lines wrap under their text.
WIDTH = 100
AXES = ("pitch", "yaw")


def _best(values: dict[str, float]) -> str:
    """``best NAME v; OTHER +x %, ...`` of the finite values (lower is better)."""
    finite = {k: v for k, v in values.items() if v is not None and math.isfinite(v)}
    if not finite:
        return "n/a"
    ranked = sorted(finite, key=finite.get)
    best = finite[ranked[0]]
    if len(values) == 1:
        return f"{ranked[0]} {best:.5f} rad"
    others = [f"{k} {_rel(finite[k], best)}" for k in ranked[1:]]
    return f"best {ranked[0]} {best:.5f} rad" + (f"; {', '.join(others)}" if others else "")


def _rel(v: float, best: float) -> str:
    if best <= 0:
        return f"{v:.5f}"
    r = v / best - 1.0
    return "tie" if r < TIE else f"+{100 * r:.0f} %" if r >= 0.1 else f"+{100 * r:.1f} %"


def _constraint(rows: dict[str, dict]) -> str:
    held = [k for k, m in rows.items() if m.get("constraint_held")]
    broken = []
    for k, m in rows.items():
        if m.get("constraint_held"):
            continue
        worst = [f"{a} by {-m[f'min_margin_{a}']:.4f} rad" for a in AXES
                 if m.get(f"min_margin_{a}") is not None and m[f"min_margin_{a}"] <= 0]
        broken.append(f"{k} ({', '.join(worst) or 'not finite'})")
    return "; ".join(p for p in (f"held by {', '.join(held)}" if held else "",
                                  f"broken by {', '.join(broken)}" if broken else "") if p)


def _paper(rows: dict[str, dict], case: int | None, tag: str) -> list[str]:
    """The paper's claim for ``case`` and what this run shows of it (IRLC against ANNC and RLC)."""
    if case not in PAPER_CLAIMS or "IRLC" not in rows:
        return []
    irlc = rows["IRLC"]
    shown, words = [], []
    for other in ("ANNC", "RLC"):
        if other not in rows:
            continue
        rel = {}
        for a in AXES:
            mine, theirs = irlc.get(f"rms_z1_{a}_{tag}"), rows[other].get(f"rms_z1_{a}_{tag}")
            if mine is not None and theirs is not None and math.isfinite(mine) and math.isfinite(theirs) and theirs > 0:
                rel[a] = mine / theirs - 1.0
        if not rel:
            continue
        word = ("better" if all(r <= -TIE for r in rel.values()) else
                "a tie (within 1 %)" if all(abs(r) < TIE for r in rel.values()) else "not better")
        words.append(word)
        shown.append(f"IRLC against {other}: rms " + ", ".join(f"{a} {100 * r:+.1f} %" for a, r in rel.items())
                     + f": {word}")
    if not shown:
        return []
    held = bool(irlc.get("constraint_held"))
    reproduced = held and all(w == "better" for w in words)
    pad = " " * 13
    return ([f"  paper      {PAPER_CLAIMS[case]}", f"  here       {shown[0]}"] + [pad + line for line in shown[1:]]
            + [pad + f"IRLC's constraint {'held' if held else 'BROKEN'} -> "
               + ("reproduced" if reproduced else "NOT reproduced")])


def run_warnings(m: dict, period: float = 0.002) -> list[str]:
    """What a person should look at first in one run's metrics: bang-bang commands, saturation."""
    out = []
    p95 = {a: m.get(f"du_p95_{a}") for a in AXES}
    jumpy = {a: v for a, v in p95.items() if v is not None and math.isfinite(v) and v > BANG_BANG_V}
    if jumpy:
        out.append("bang-bang command: p95 |du| " + ", ".join(f"{v:.1f} V {a}" for a, v in jumpy.items())
                   + f" per {1000 * period:g} ms step (over {BANG_BANG_V:g} V)")
    sat = m.get("saturated_fraction")
    if sat is not None and math.isfinite(sat) and sat > SATURATED_FRACTION:
        out.append(f"{100 * sat:.1f} % of steps at the voltage limit (|u| = {m.get('max_abs_u', math.nan):.1f} V)")
    return out


def verdict_lines(rows: list[dict], labels: list[str], case: int | None = None,
                  notes: list[list[str]] | None = None, period: float = 0.002) -> list[str]:
    """The verdict block: per metric of the last window, the best run and the others relative to it; the
    constraint; the paper's claim for ``case`` (when every run is of that case on the paper preset, else
    None); warnings per run (:func:`run_warnings` and ``notes``: per run, what its source adds, e.g. a
    recording's stale commands and live changes)."""
    by = dict(zip(labels, rows))
    windows = [tuple(w) for w in (rows[0].get("windows") or [])] if rows else []
    head = "verdict" if len(rows) > 1 else "summary"
    out = [head + (f" over {window_label(*windows[-1])} (lower is better):" if windows else ":")]
    if windows:
        tag = window_tag(*windows[-1])
        for kind in ("rms", "max"):
            for a in AXES:
                out.append(f"  {kind} |z1| {a:<5} " + _best({k: m.get(f"{kind}_z1_{a}_{tag}") for k, m in by.items()}))
    else:
        tag = ""
    out.append(f"  |x1| < Kc  {_constraint(by)}")
    out += _paper(by, case, tag)
    warns = [f"  {label}: {w}" for i, (label, m) in enumerate(by.items())
             for w in run_warnings(m, period) + ((notes or [])[i] if notes and i < len(notes) else [])]
    out += (["warnings:"] + warns) if warns else ["warnings: none"]
    return [part for line in out for part in _wrap(line)]


def _wrap(line: str) -> list[str]:
    """``line`` in WIDTH columns, the continuation under the text after its label (``  paper      ...``)."""
    if len(line) <= WIDTH:
        return [line]
    import textwrap

    label = re.match(r"\s*\S+(?: \S+)*?\s{2,}", line[:20]) or re.match(r"\s*", line)
    indent = " " * (len(label.group()) if label.group().strip() else len(label.group()) + 2)
    return textwrap.wrap(line, WIDTH, subsequent_indent=indent, break_on_hyphens=False)
