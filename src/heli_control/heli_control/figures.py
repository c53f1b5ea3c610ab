"""Paper-style figures (Figs. 2-5) — tracking, u against H(u), errors z11 and z12 — and the rerun
figure: the one figure module of batch, report, rerun and sweeps.

Made to go into a paper as they are: constrained layout (nothing clipped), legends outside the
data, the ±Kc constraint and the voltage limit drawn, one y scale per row across controllers,
H(u) drawn under u (u on top, thinner, so both show), titles naming the scenario.
"""

from __future__ import annotations

import math
from pathlib import Path

from .experiment import Trajectory

__all__ = ["write_figures", "write_rerun_figure", "write_sweep_figures"]

AXES = ("pitch", "yaw")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _legend_below(fig, axs) -> None:
    """One legend for the figure, under the axes (outside every data area)."""
    handles, labels = {}, []
    for ax in axs:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in handles:
                handles[lab] = h
                labels.append(lab)
    fig.legend([handles[lab] for lab in labels], labels, loc="outside lower center", ncol=min(len(labels), 6),
               fontsize=8, frameon=False)


def write_figures(runs: list[Trajectory], out_dir: Path, title: str = "",
                  labels: list[str] | None = None) -> list[Path]:
    """Write tracking.png, inputs.png and errors.png with ``runs`` overlaid (named by ``labels``, default
    their controllers); returns the paths."""
    plt = _pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    labels = labels or [tr.controller.upper() for tr in runs]
    suffix = f" — {title}" if title else ""
    paths = []

    ref = runs[0]

    def bounds(ax, i):
        ax.plot(ref.t, ref.xd[:, i], "k--", lw=1.2, label="$x_d$", zorder=3)
        ax.axhline(ref.kc[i], color="r", lw=0.9, ls=":", label="$\\pm K_c$")
        ax.axhline(-ref.kc[i], color="r", lw=0.9, ls=":")

    paths.append(_per_axis(plt, runs, labels, lambda tr, i: tr.x[:, i], lambda i: f"{AXES[i]} (rad)",
                           f"Tracking{suffix}", out_dir / "tracking.png", bounds))

    fig, axs = plt.subplots(2, len(runs), figsize=(max(4.2 * len(runs), 7.5), 6.5), sharex=True, sharey="row",
                            squeeze=False, layout="constrained")
    for j, (tr, lab) in enumerate(zip(runs, labels)):
        limit = tr.scenario.voltage_limit
        for i in range(2):
            ax = axs[i, j]
            ax.plot(tr.t, tr.h[:, i], lw=1.6, color="C1", alpha=0.8, label="H(u), applied")
            ax.plot(tr.t, tr.u[:, i], lw=0.6, color="C0", label="u", zorder=3)
            if math.isfinite(limit):
                ax.axhline(limit, color="r", lw=0.9, ls=":", label="voltage limit")
                ax.axhline(-limit, color="r", lw=0.9, ls=":")
            ax.set_title(f"{lab}, {AXES[i]}", fontsize=9)
            ax.grid(alpha=0.3)
        axs[1, j].set_xlabel("t (s)")
    axs[0, 0].set_ylabel("V_p (V)")
    axs[1, 0].set_ylabel("V_y (V)")
    _legend_below(fig, axs.ravel())
    fig.suptitle(f"Input u and quantized input H(u){suffix}", fontsize=11)
    paths.append(_save(fig, out_dir / "inputs.png", plt))

    paths.append(_per_axis(plt, runs, labels, lambda tr, i: tr.x[:, i] - tr.xd[:, i],
                           lambda i: f"$z_{{1{i + 1}}}$ = {AXES[i]} $- x_d$ (rad)", f"Tracking errors{suffix}",
                           out_dir / "errors.png"))
    return paths


def _per_axis(plt, runs, labels, value, ylabel, title: str, path: Path, extra=None) -> Path:
    """One panel per axis (pitch, yaw), every run's ``value(tr, i)`` overlaid; ``extra(ax, i)`` adds to a panel."""
    fig, axs = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True, layout="constrained")
    for i, ax in enumerate(axs):
        if extra is not None:
            extra(ax, i)
        for tr, lab in zip(runs, labels):
            ax.plot(tr.t, value(tr, i), lw=0.9, label=lab)
        ax.set_ylabel(ylabel(i))
        ax.grid(alpha=0.3)
    axs[-1].set_xlabel("t (s)")
    _legend_below(fig, axs)
    fig.suptitle(title, fontsize=11)
    return _save(fig, path, plt)


def write_rerun_figure(t, u_recorded, u_rerun, path: Path, title: str = "", changes: str = "") -> Path:
    """The recorded commands against a rerun's, per axis, with their difference; ``changes`` says what
    the rerun changed (shown under the title)."""
    plt = _pyplot()
    fig, axs = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True, layout="constrained")
    for i in range(2):
        axs[i, 0].plot(t, u_recorded[:, i], lw=1.4, color="C1", alpha=0.8, label="recorded")
        axs[i, 0].plot(t, u_rerun[:, i], lw=0.6, color="C0", label="rerun", zorder=3)
        axs[i, 0].set_ylabel(f"u {AXES[i]} (V)")
        axs[i, 1].plot(t, u_rerun[:, i] - u_recorded[:, i], lw=0.8, color="C2", label="rerun $-$ recorded")
        axs[i, 1].set_ylabel(f"difference {AXES[i]} (V)")
        for ax in axs[i]:
            ax.grid(alpha=0.3)
    axs[1, 0].set_xlabel("t (s)")
    axs[1, 1].set_xlabel("t (s)")
    _legend_below(fig, axs.ravel())
    head = f"Offline rerun (open loop){' — ' + title if title else ''}"
    fig.suptitle(head + (f"\n{changes}" if changes else ""), fontsize=10)
    return _save(fig, Path(path), plt)


def _axis_text(v) -> str:
    return "[" + ", ".join(f"{x:g}" for x in v) + "]" if isinstance(v, (list, tuple)) else f"{v:g}" \
        if isinstance(v, float) else str(v)


def write_sweep_figures(rows: list[dict], x: str, y: str, out_dir: Path, title: str = "") -> list[Path]:
    """A sweep's figures (heli_bringup.sweep): per controller, heat maps over axes ``x`` and ``y`` of the
    RMS |z1| (after the transient) and of the smallest constraint margin -- each cell the worst case over
    the other axes, a broken constraint marked with x -- and a box plot of RMS |z1| per controller."""
    import numpy as np
    from matplotlib import colors

    plt = _pyplot()
    out_dir = Path(out_dir)
    ok = [r for r in rows if "error" not in r]
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    xs = sorted({_axis_text(r[x]) for r in ok if x in r}, key=lambda v: _sort_key(v))
    ys = sorted({_axis_text(r[y]) for r in ok if y in r}, key=lambda v: _sort_key(v))
    paths = []
    if xs and ys:
        fig, axs = plt.subplots(2, len(controllers), figsize=(3.2 * len(controllers) + 1.5, 6.5), squeeze=False,
                                layout="constrained")
        for j, c in enumerate(controllers):
            rms = np.full((len(ys), len(xs)), np.nan)
            margin = np.full((len(ys), len(xs)), np.nan)
            for r in ok:
                if r["controller"] != c or x not in r or y not in r:
                    continue
                iy, ix = ys.index(_axis_text(r[y])), xs.index(_axis_text(r[x]))
                rms[iy, ix] = np.nanmax([rms[iy, ix], r["rms_z1"]])
                margin[iy, ix] = np.nanmin([margin[iy, ix], r["min_margin"]])
            # RMS on a log scale (a diverged run is metres of radians beside milliradians); the margin's scale
            # is centred on 0 and clipped at ±0.05 rad, so a broken constraint is red however far it went
            positive = rms[np.isfinite(rms) & (rms > 0)]
            log = colors.LogNorm(vmin=positive.min(), vmax=positive.max()) if positive.size else None
            clip = colors.TwoSlopeNorm(vcenter=0.0, vmin=-0.05, vmax=0.05)
            for i, (data, label, cmap, norm) in enumerate(((rms, "RMS |z1| (rad, log)", "viridis", log),
                                                           (np.clip(margin, -0.05, 0.05),
                                                            "smallest margin Kc - |x1| (rad)", "RdYlGn", clip))):
                ax = axs[i, j]
                shown = np.where(np.isfinite(data), data, np.nan)
                im = ax.imshow(shown, origin="lower", aspect="auto", cmap=cmap, norm=norm)
                for iy in range(len(ys)):
                    for ix in range(len(xs)):
                        if margin[iy, ix] <= 0.0 or not np.isfinite(margin[iy, ix]):
                            ax.text(ix, iy, "x", ha="center", va="center", color="black", fontsize=9)
                ax.set_xticks(range(len(xs)), xs, rotation=90, fontsize=6)
                ax.set_yticks(range(len(ys)), ys, fontsize=6)
                ax.set_title(f"{c}: {label}", fontsize=8)
                if j == 0:
                    ax.set_ylabel(y)
                ax.set_xlabel(x)
                fig.colorbar(im, ax=ax, shrink=0.8)
        fig.suptitle(f"Sweep{' — ' + title if title else ''}: worst case over the other axes; x = constraint "
                     f"broken", fontsize=10)
        paths.append(_save(fig, out_dir / "sweep_heatmaps.png", plt))
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    data = [[r["rms_z1"] for r in ok if r["controller"] == c and math.isfinite(r["rms_z1"])] for c in controllers]
    ax.boxplot(data, tick_labels=controllers)
    ax.set_yscale("log")
    ax.set_ylabel("RMS |z1| (rad), log")
    ax.grid(alpha=0.3)
    ax.set_title(f"RMS |z1| per controller over the sweep{' — ' + title if title else ''}", fontsize=10)
    paths.append(_save(fig, out_dir / "sweep_boxplot.png", plt))
    return paths


def _sort_key(text: str):
    try:
        return (0, float(text), text)
    except ValueError:
        return (1, 0.0, text)


def _save(fig, path: Path, plt) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
