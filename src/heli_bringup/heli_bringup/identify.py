"""``heli identify``: bags of an identification run -> a preset file of the identified rig, a table and a figure
(the maths: heli_sim.identify)."""

from __future__ import annotations

import datetime
import math
from pathlib import Path

import numpy as np

__all__ = ["identify_bags", "preset_text", "table_lines", "figure", "on_encoder_grid"]

def on_encoder_grid(angles: np.ndarray) -> bool:
    """Whether every angle is a whole number of the Aero 2's encoder counts (a rig's or an aero2 sensor's run)."""
    from heli_sim.sensor import ENCODER_COUNTS

    counts = angles * np.array(ENCODER_COUNTS, dtype=float) / (2.0 * math.pi)
    return bool(np.allclose(counts, np.round(counts), rtol=0.0, atol=1e-6))


def _runs(bags) -> list[tuple]:
    """Each bag's (t, measurements, applied voltages) and its preset."""
    from .from_messages import applied_steps, read_run

    return [(*applied_steps(b), read_run(b).trajectory.scenario.preset) for b in bags]


def identify_bags(bags: list, base: str | None = None, name: str = "identified", held_out: float = 0.25):
    """The rig of ``bags`` (one: its last ``held_out`` validates; more: the last bag validates the fit on the
    others), starting from the preset ``base`` (default: the first bag's).  Returns (Identified, base preset,
    whether the angles were encoder counts)."""
    from heli_sim.identify import identify
    from heli_sim.presets import load

    runs = _runs(bags)
    preset = load(base or runs[0][3])
    t = np.concatenate([r[0] - r[0][0] + i * 1e6 for i, r in enumerate(runs)])  # a gap between bags: never crossed
    x = np.concatenate([r[1] for r in runs])
    h = np.concatenate([r[2] for r in runs])
    if len(runs) > 1:
        held_out = len(runs[-1][0]) / len(t)
    from heli_sim.sensor import ENCODER_COUNTS

    encoder = on_encoder_grid(x[:, :2])
    fit = identify(t, x[:, :2], x[:, 2:], h, preset.params, held_out=held_out,
                   encoder_counts=ENCODER_COUNTS if encoder else None, name=name)
    return fit, preset, encoder


def preset_text(fit, base, sources: list[str]) -> str:
    """The identified rig as a preset file (heli_sim.presets' form), the intervals in comments."""
    from heli_sim.identify import ESTIMATED, rounded
    from heli_sim.presets import UNITS

    est = {e.name: e for e in fit.estimates}
    day = datetime.date.today().isoformat()
    fixed = ", ".join(k for k in UNITS if k not in ESTIMATED)
    lines = ["# A plant preset (heli_sim.presets) written by heli identify: the estimated coefficients with their 95 %",
             "# intervals in the comments (a lower bound on the uncertainty: heli_sim/identify.py).",
             f"name: {fit.params.name}",
             f"source: \"heli identify on {day} from {', '.join(sources)}: {', '.join(ESTIMATED)} estimated; "
             f"{fixed} fixed from the {base.name} preset\"",
             "parameters:"]
    for k, unit in UNITS.items():
        v = getattr(fit.params, k)
        note = f"  # +- {rounded(est[k].half_width, 2):g} (95 %), {base.name}: {est[k].base:g}" if k in est else \
            f"  # fixed ({base.name})"
        lines.append(f"  {k}: {{value: {rounded(v) if k in est else v!r}, unit: {unit}}}{note}")
    lines += ["defaults:", f"  disturbance_amplitude: {base.disturbance_amplitude!r}",
              f"  reference_ramp: {base.reference_ramp!r}", f"  sensor: {base.sensor}"]
    return "\n".join(lines) + "\n"


def table_lines(fit, base, truth=None) -> list[str]:
    """The estimates against the starting preset (and ``truth``, PlantParams, where known), and the fit."""
    from heli_sim.identify import INERTIA_OF
    from heli_sim.presets import UNITS

    head = (f"{'':5} {'unit':10} {base.name:>11} {'estimate':>11} {'95 %':>9}  "
            f"{'per inertia (what the run measured)':>36}")
    if truth is not None:
        head += f" {'truth':>11} {'error':>7}"
    out = [head]
    for e in fit.estimates:
        r, rh = fit.ratio(e.name)
        row = (f"{e.name:5} {UNITS[e.name]:10} {e.base:11.5g} {e.value:11.5g} {e.half_width:9.2g}  "
               f"{e.name}/{INERTIA_OF[e.name]} = {r:9.4g} +- {rh:8.2g} {'':8}")
        if truth is not None:
            tv = getattr(truth, e.name)
            row += f" {tv:11.5g} {100.0 * (e.value / tv - 1.0):+6.2f}%"
        out.append(row)
    n_fit, n_val = fit.steps
    out.append(f"fit: {n_fit} samples, NRMSE pitch {100 * fit.fit_nrmse[0]:.2f} %, yaw {100 * fit.fit_nrmse[1]:.2f} %; "
               f"held out: {n_val} samples, the model simulated from the recorded voltages: NRMSE pitch "
               f"{100 * fit.held_out_nrmse[0]:.2f} %, yaw {100 * fit.held_out_nrmse[1]:.2f} %")
    return out


def figure(fit, path: Path) -> Path:
    """Measured against simulated angles on the held-out part, and the residuals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, meas, sim = fit.held_out
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), dpi=110, sharex=True)
    for i, axis in enumerate(("pitch", "yaw")):
        axes[0, i].plot(t, meas[:, i], ".", ms=1.5, label="measured")
        axes[0, i].plot(t, sim[:, i], lw=0.8, label="identified model, simulated from the recorded voltages")
        axes[0, i].set_ylabel(f"{axis} (rad)")
        axes[1, i].plot(t, 1e3 * (sim[:, i] - meas[:, i]), lw=0.6)
        axes[1, i].set_ylabel(f"{axis} residual (mrad)")
        axes[1, i].set_xlabel("t (s)")
        axes[0, i].set_title(f"{axis}: NRMSE {100 * fit.held_out_nrmse[i]:.2f} % (held out)")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
