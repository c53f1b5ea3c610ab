"""A run's trajectory as CSV or MATLAB (.mat) for the labs that analyse in MATLAB.

Columns (CSV) / variables (MAT): ``t`` (s), ``x`` = [pitch, yaw, pitch rate, yaw rate] (rad, rad/s),
``x_d`` = [pitch, yaw] reference (rad), ``u`` = [V_p, V_y] controller output (V), ``H`` = quantized,
applied (V), then the controller's internals (named by ``internal_labels``; NaN where the step had
none).  MAT files also carry ``controller`` and the scenario's ``case``, ``preset``, ``voltage_limit``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from heli_control.experiment import Trajectory

__all__ = ["write_trajectory", "columns", "KINDS"]

KINDS = ("csv", "mat")


def columns(tr: Trajectory) -> tuple[list[str], np.ndarray]:
    """The header and the (n, k) matrix of the CSV."""
    names = (["t", "pitch", "yaw", "pitch_rate", "yaw_rate", "x_d_pitch", "x_d_yaw", "u_p", "u_y", "H_p", "H_y"]
             + list(tr.labels))
    data = np.column_stack([tr.t, tr.x, tr.xd, tr.u, tr.h, tr.internals]) if len(tr.t) else np.zeros((0, len(names)))
    return names, data


def write_trajectory(tr: Trajectory, path: Path, kind: str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == "csv":
        names, data = columns(tr)
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(names)
            w.writerows([repr(float(v)) for v in row] for row in data)
    elif kind == "mat":
        from scipy.io import savemat

        savemat(path, {"t": tr.t.reshape(-1, 1), "x": tr.x, "x_d": tr.xd, "u": tr.u, "H": tr.h,
                       "internals": tr.internals, "internal_labels": np.array(tr.labels, dtype=object),
                       "controller": tr.controller, "case": tr.scenario.case, "preset": tr.scenario.preset,
                       "voltage_limit": tr.scenario.voltage_limit}, do_compression=True)
    else:
        raise ValueError(f"export kind must be one of {', '.join(KINDS)}, got {kind!r}")
    return path
