"""The metrics table of batch and report: one row per metric, one column per run (fits 100 columns)."""

from __future__ import annotations

import math

from heli_control.experiment import METRIC_WINDOWS

__all__ = ["metric_rows", "format_table", "clean"]


def metric_rows() -> list[tuple[str, str, str]]:
    """``(key, label, format)`` of every metric in the table, in order (keys of ``experiment.metrics``)."""
    rows = []
    for a, b in METRIC_WINDOWS:
        tag, win = f"{a:g}_{b:g}", f"[{a:g},{b:g}] s"
        rows += [(f"rms_z1_pitch_{tag}", f"rms |z1| pitch {win}", "{:.5f}"),
                 (f"rms_z1_yaw_{tag}", f"rms |z1| yaw {win}", "{:.5f}"),
                 (f"max_z1_pitch_{tag}", f"max |z1| pitch {win}", "{:.5f}"),
                 (f"max_z1_yaw_{tag}", f"max |z1| yaw {win}", "{:.5f}")]
    rows += [("constraint_held", "|x1| < Kc held", "{}"), ("min_margin_pitch", "min margin pitch", "{:.4f}"),
             ("min_margin_yaw", "min margin yaw", "{:.4f}"), ("max_abs_u", "max |u| V", "{:.2f}"),
             ("max_abs_h", "max |H(u)| V", "{:.2f}"),
             ("quantizer_changes_per_s_pitch", "H changes/s pitch", "{:.1f}"),
             ("quantizer_changes_per_s_yaw", "H changes/s yaw", "{:.1f}"),
             ("saturated_fraction", "steps at the limit", "{:.3f}"),
             ("controller_us_median", "controller us/step", "{:.1f}")]
    return rows


def _cell(v, fmt: str) -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)


def format_table(runs: list[dict]) -> str:
    """The metrics of ``runs`` (dicts from ``experiment.metrics``), one column per run, headed by its
    controller; a metric a run lacks shows as n/a."""
    head = ["metric"] + [str(r.get("controller", "?")) for r in runs]
    body = [[label] + [_cell(r.get(key), fmt) for r in runs] for key, label, fmt in metric_rows()]
    widths = [max(len(row[i]) for row in [head] + body) for i in range(len(head))]
    fmt_row = lambda row: "  ".join([row[0].ljust(widths[0])] + [c.rjust(w) for c, w in zip(row[1:], widths[1:])])  # noqa: E731
    return "\n".join([fmt_row(head), "  ".join("-" * w for w in widths)] + [fmt_row(r) for r in body])


def clean(d: dict) -> dict:
    """``d`` with NaN floats as None (JSON has no NaN)."""
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}
