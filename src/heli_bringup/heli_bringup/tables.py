"""The metrics table of batch and report: one row per metric, one column per run (fits 100 columns)."""

from __future__ import annotations

import math

from heli_control.experiment import window_label, window_tag

__all__ = ["metric_rows", "format_table", "clean", "TIMINGS"]

#: Wall-clock rows, left out where no run has them (a bag's, the controller's own time in the compiled loop).
TIMINGS = ("controller_us_median", "loop_us_per_step")


def metric_rows(windows) -> list[tuple[str, str, str, str]]:
    """``(key, label, unit, format)`` of every metric in the table, in order (keys of ``experiment.metrics``);
    ``windows``: the (a, b) windows of the runs shown.  A format is a str.format pattern, or ``%`` for a
    fraction shown as a percentage."""
    rows = [("steps", "steps", "", "{}")]
    for a, b in windows:
        tag, win = window_tag(a, b), window_label(a, b)
        rows += [(f"steps_{tag}", f"steps in {win}", "", "{}"),
                 (f"rms_z1_pitch_{tag}", f"rms |z1| pitch {win}", "rad", "{:.5f}"),
                 (f"rms_z1_yaw_{tag}", f"rms |z1| yaw {win}", "rad", "{:.5f}"),
                 (f"max_z1_pitch_{tag}", f"max |z1| pitch {win}", "rad", "{:.5f}"),
                 (f"max_z1_yaw_{tag}", f"max |z1| yaw {win}", "rad", "{:.5f}")]
    rows += [("constraint_held", "|x1| < Kc held", "", "{}"),
             ("min_margin_pitch", "min margin Kc - |x1| pitch", "rad", "{:.4f}"),
             ("min_margin_yaw", "min margin Kc - |x1| yaw", "rad", "{:.4f}"),
             ("max_abs_u", "max |u|", "V", "{:.2f}"), ("max_abs_h", "max |H(u)|", "V", "{:.2f}"),
             ("quantizer_changes_per_s_pitch", "H changes pitch", "1/s", "{:.1f}"),
             ("quantizer_changes_per_s_yaw", "H changes yaw", "1/s", "{:.1f}"),
             ("du_median_pitch", "|du| median pitch", "V/step", "{:.3f}"),
             ("du_median_yaw", "|du| median yaw", "V/step", "{:.3f}"),
             ("du_p95_pitch", "|du| p95 pitch", "V/step", "{:.3f}"), ("du_p95_yaw", "|du| p95 yaw", "V/step", "{:.3f}"),
             ("du_per_count_pitch", "|du| per encoder count pitch", "V", "{:.3f}"),
             ("du_per_count_yaw", "|du| per encoder count yaw", "V", "{:.3f}"),
             ("saturated_fraction", "steps at the voltage limit", "%", "%"),
             ("controller_us_median", "controller time per step", "us", "{:.1f}"),
             ("loop_us_per_step", "loop time per step", "us", "{:.1f}")]
    return rows


def _cell(v, fmt: str) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return f"{100 * v:.1f}" if fmt == "%" else fmt.format(v)


def format_table(runs: list[dict], names: list[str] | None = None) -> str:
    """The metrics of ``runs`` (dicts from ``experiment.metrics``), one column per run, headed by
    ``names`` (default: each run's controller, as ``IRLC``); the windows of all runs, a metric a run lacks
    as n/a."""
    windows = list(dict.fromkeys(tuple(w) for r in runs for w in r.get("windows", [])))
    head = ["metric", "unit"] + (names or [str(r.get("controller", "?")).upper() for r in runs])
    body = [[label, unit] + [_cell(r.get(key), fmt) for r in runs] for key, label, unit, fmt in metric_rows(windows)
            if key not in TIMINGS or any(_cell(r.get(key), fmt) != "n/a" for r in runs)]
    widths = [max(len(row[i]) for row in [head] + body) for i in range(len(head))]
    fmt_row = lambda row: "  ".join([row[0].ljust(widths[0]), row[1].ljust(widths[1])]  # noqa: E731
                                    + [c.rjust(w) for c, w in zip(row[2:], widths[2:])])
    return "\n".join([fmt_row(head), "  ".join("-" * w for w in widths)] + [fmt_row(r) for r in body])


def clean(d):
    """``d`` for JSON, nested dicts and lists too: NaN as None, infinities as "inf" / "-inf" (JSON has
    neither)."""
    if isinstance(d, dict):
        return {k: clean(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [clean(v) for v in d]
    if isinstance(d, float) and not math.isfinite(d):
        return None if math.isnan(d) else ("inf" if d > 0 else "-inf")
    return d
