"""Paper-style figures (Figs. 2-5) — tracking, u against H(u), errors z11 and z12 — and the rerun
figure: the one figure module of batch, report, rerun and sweeps.

Made to go into a paper as they are: constrained layout (nothing clipped), legends outside the
data, the ±Kc constraint and the voltage limit drawn, one y scale per row across controllers,
H(u) drawn under u (u on top, thinner, so both show), titles naming the scenario.
"""

from __future__ import annotations

import math
from pathlib import Path

from .experiment import Trajectory, window_label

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


#: Every paper figure (tracking, inputs, errors) is this size: 1210 x 770 px at DPI.
FIGSIZE = (11.0, 7.0)
DPI = 110
#: The inputs figure's zoom: this long a window, where u moves by less than ZOOM_SPAN_V (so the quantizer's levels,
#: a few per cent of |u| apart, show as steps).
ZOOM_S, ZOOM_SPAN_V = 0.4, 1.0
#: The errors figure's zoom: +-this many times the run of interest's 95th percentile |z1| in the metric window
#: (its steady state; a disturbance's transient inside the window leaves the scale, and the title says so).
ZOOM_P95 = 2.0


def _focus(labels: list[str]) -> int:
    """The run of interest: IRLC's (the paper's controller), else the first."""
    return next((j for j, lab in enumerate(labels) if lab.upper().startswith("IRLC")), 0)


def _drawn(runs, labels):
    """``(j, tr, label, style)`` in drawing order: the others first and thinner, the run of interest last, on top."""
    focus = _focus(labels)
    for j in [j for j in range(len(runs)) if j != focus] + [focus]:
        style = ({"lw": 1.5, "zorder": 5, "color": f"C{j}"} if j == focus else
                 {"lw": 0.8, "alpha": 0.8, "zorder": 3, "color": f"C{j}"})
        yield j, runs[j], labels[j], style


def _marks(ax, events, window) -> None:
    """The events (``(t, label)``: the disturbance onset) as vertical lines; the verdict's window shaded."""
    for t, label in events:
        ax.axvline(t, color="0.3", lw=1.0, ls="-.", label=label, zorder=1)
    if window is not None:
        ax.axvspan(window[0], window[1], color="0.85", alpha=0.5, lw=0,
                   label=f"metric window {window_label(*window)}", zorder=0)


def write_figures(runs: list[Trajectory], out_dir: Path, title: str = "", labels: list[str] | None = None,
                  events=(), window=None) -> list[Path]:
    """Write tracking.png, inputs.png and errors.png with ``runs`` overlaid (named by ``labels``, default their
    controllers; IRLC drawn on top); ``events``: ``(t, label)`` lines on every panel (the disturbance onset),
    ``window``: the metric window the verdict is over, (a, b), shaded.  Returns the paths."""
    plt = _pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    labels = labels or [tr.controller.upper() for tr in runs]
    suffix = f" — {title}" if title else ""
    return [_tracking(plt, runs, labels, f"Tracking{suffix}", out_dir / "tracking.png", events),
            _inputs(plt, runs, labels, f"Input u and quantized input H(u){suffix}", out_dir / "inputs.png", events),
            _errors(plt, runs, labels, f"Tracking errors{suffix}", out_dir / "errors.png", events, window)]


def _references(runs, labels):
    """``(t, x_d, label)`` to draw: the longest run's x_d, and any other run's that differs from it."""
    longest = max(range(len(runs)), key=lambda j: len(runs[j].t))
    ref = runs[longest]
    out = [(ref.t, ref.xd, "$x_d$")]
    for j, tr in enumerate(runs):
        n = min(len(tr.t), len(ref.t))
        if j != longest and n and float(abs(tr.xd[:n] - ref.xd[:n]).max()) > 1e-9:
            out.append((tr.t, tr.xd, f"$x_d$ ({labels[j]})"))
    return out


def _tracking(plt, runs, labels, title, path, events) -> Path:
    fig, axs = plt.subplots(2, 1, figsize=FIGSIZE, sharex=True, layout="constrained")
    refs = _references(runs, labels)
    for i, ax in enumerate(axs):
        _marks(ax, events, None)
        for k, (t, xd, lab) in enumerate(refs):  # under the measurements: they are what is judged
            ax.plot(t, xd[:, i], color="k" if k == 0 else "0.5", ls="--", lw=1.0, label=lab, zorder=2)
        kc = runs[0].kc[i]
        ax.axhline(kc, color="r", lw=0.9, ls=":", label="$\\pm K_c$")
        ax.axhline(-kc, color="r", lw=0.9, ls=":")
        for _j, tr, lab, style in _drawn(runs, labels):
            ax.plot(tr.t, tr.x[:, i], label=lab, **style)
        ax.set_ylabel(f"{AXES[i]} (rad)")
        ax.grid(alpha=0.3)
    axs[-1].set_xlabel("t (s)")
    _legend_below(fig, axs)
    fig.suptitle(title, fontsize=11)
    return _save(fig, path, plt)


def _zoom_window(tr) -> tuple[float, float]:
    """A ZOOM_S window of ``tr``'s pitch command where H(u) changes most while u moves by less than ZOOM_SPAN_V
    (after 1 s): where the hysteresis shows (H holds a level until u leaves its band)."""
    import numpy as np

    T = tr.scenario.period
    n = max(int(round(ZOOM_S / T)), 2)
    changes = np.concatenate([[0], np.diff(tr.h[:, 0]) != 0]).astype(int)
    best, start = -1, 0
    for k in range(min(int(round(1.0 / T)), max(len(tr.t) - n, 0)), max(len(tr.t) - n, 1), n // 2):
        if np.ptp(tr.u[k:k + n, 0]) >= ZOOM_SPAN_V:
            continue
        score = int(changes[k:k + n].sum())
        if score > best:
            best, start = score, k
    t0 = float(tr.t[start]) if len(tr.t) else 0.0
    return t0, t0 + ZOOM_S


def _inputs(plt, runs, labels, title, path, events) -> Path:
    """u and H(u) per controller (columns) and axis (rows), and a zoomed row where the quantizer's hysteresis
    shows (the same window for every controller, chosen on the run of interest)."""
    import numpy as np

    fig, axs = plt.subplots(3, len(runs), figsize=FIGSIZE, sharey="row", squeeze=False, layout="constrained",
                            height_ratios=(1, 1, 0.9))
    a, b = _zoom_window(runs[_focus(labels)])
    for j, (tr, lab) in enumerate(zip(runs, labels)):
        limit = tr.scenario.voltage_limit
        for i in range(2):
            ax = axs[i, j]
            _marks(ax, events, None)
            ax.plot(tr.t, tr.h[:, i], lw=1.6, color="C1", alpha=0.8, label="H(u), applied")
            ax.plot(tr.t, tr.u[:, i], lw=0.6, color="C0", label="u", zorder=3)
            if math.isfinite(limit):
                ax.axhline(limit, color="r", lw=0.9, ls=":", label="voltage limit")
                ax.axhline(-limit, color="r", lw=0.9, ls=":")
            ax.set_title(f"{lab}, {AXES[i]}", fontsize=9)
            ax.grid(alpha=0.3)
        axs[0, j].axvspan(a, b, color="C2", alpha=0.3, lw=0, label="zoomed below")
        ax = axs[2, j]
        w = (tr.t >= a) & (tr.t <= b)
        ax.step(tr.t[w], tr.h[w, 0], where="post", lw=1.6, color="C1", alpha=0.8)
        ax.plot(tr.t[w], tr.u[w, 0], lw=0.9, color="C0", zorder=3)
        ax.set_title(f"{lab}, pitch, t in [{a:.2f}, {b:.2f}] s", fontsize=9)
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
        if np.any(w):
            ax.set_xlim(a, b)
    axs[0, 0].set_ylabel("V_p (V)")
    axs[1, 0].set_ylabel("V_y (V)")
    axs[2, 0].set_ylabel("V_p, zoom (V)")
    _legend_below(fig, axs.ravel())
    fig.suptitle(title + "\nzoom: H(u) holds a level until u leaves its hysteresis band (6)", fontsize=10)
    return _save(fig, path, plt)


def _errors(plt, runs, labels, title, path, events, window) -> Path:
    """z1 per axis over the whole run (left) and, right, over the metric window at the run of interest's scale
    (ZOOM_P95): IRLC's 2 mrad are not a flat line under PD's 25; the runs that leave that scale are named."""
    import numpy as np

    fig, axs = plt.subplots(2, 2, figsize=FIGSIZE, sharex="col", layout="constrained")
    f = _focus(labels)
    focus = runs[f]
    end = max((float(tr.t[-1]) for tr in runs if len(tr.t)), default=0.0)
    a, b = window if window is not None else (min(5.0, end / 2), end)
    for i in range(2):
        full, zoom = axs[i]
        for ax in (full, zoom):
            _marks(ax, events, window)
            for _j, tr, lab, style in _drawn(runs, labels):
                ax.plot(tr.t, tr.x[:, i] - tr.xd[:, i], label=lab, **style)
            ax.grid(alpha=0.3)
        w = (focus.t >= a) & (focus.t <= b)
        p95 = float(np.percentile(np.abs(focus.x[w, i] - focus.xd[w, i]), 95)) if np.any(w) else 0.0
        scale = max(ZOOM_P95 * p95, 1e-4) if math.isfinite(p95) else 1.0
        if b > a:
            zoom.set_xlim(a, b)
        zoom.set_ylim(-scale, scale)
        beyond = [lab for tr, lab in zip(runs, labels) if _leaves(tr, i, a, b, scale)]
        zoom.set_title(f"{window_label(a, b)} at {ZOOM_P95:g}x {labels[f]}'s p95 |z1|"
                       + (f"; beyond it: {', '.join(beyond)}" if beyond else "") + " (transients clipped)", fontsize=9)
        full.set_title("the whole run", fontsize=9)
        full.set_ylabel(f"$z_{{1{i + 1}}}$ = {AXES[i]} $- x_d$ (rad)")
    for ax in axs[-1]:
        ax.set_xlabel("t (s)")
    _legend_below(fig, axs.ravel())
    fig.suptitle(title, fontsize=11)
    return _save(fig, path, plt)


def _leaves(tr, i, a, b, scale) -> bool:
    """Is run ``tr``'s |z1| on axis ``i`` beyond ``scale`` for over 5 % of [a, b] (more than a transient)?"""
    import numpy as np

    w = (tr.t >= a) & (tr.t <= b)
    e = np.abs(tr.x[w, i] - tr.xd[w, i])
    return bool(e.size and np.mean(~(e <= scale)) > 0.05)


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


def write_sweep_figures(rows: list[dict], x: str, y: str, out_dir: Path, title: str = "",
                        names: dict[str, str] | None = None) -> list[Path]:
    """A sweep's figures (heli_bringup.sweep): per controller, heat maps over axes ``x`` and ``y`` of the
    RMS |z1| (after the transient) and of the smallest constraint margin -- each cell the worst case over
    the other axes, a broken constraint marked with x, one colour scale per row (the same colour is the same
    value in every panel) -- and a box plot of RMS |z1| per controller.  ``names``: axis -> its label with
    units (default: the axis name)."""
    import numpy as np

    plt = _pyplot()
    out_dir = Path(out_dir)
    ok = [r for r in rows if "error" not in r]
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    xs = sorted({_axis_text(r[x]) for r in ok if x in r}, key=lambda v: _sort_key(v))
    ys = sorted({_axis_text(r[y]) for r in ok if y in r}, key=lambda v: _sort_key(v))
    names = names or {}
    paths = []
    if xs and ys:
        grids = {c: _sweep_grids(ok, c, x, y, xs, ys) for c in controllers}
        fig, axs = plt.subplots(2, len(controllers), figsize=(3.3 * len(controllers) + 1.8, 7.0), squeeze=False,
                                layout="constrained")
        for i, (label, cmap, norm) in enumerate((("RMS |z1| (rad, log)", "viridis", _rms_norm(grids)),
                                                 ("smallest margin Kc - |x1| (rad)", "RdYlGn", _margin_norm(grids)))):
            for j, c in enumerate(controllers):
                rms, margin = grids[c]
                ax = axs[i, j]
                im = ax.imshow(rms if i == 0 else margin, origin="lower", aspect="auto", cmap=cmap, norm=norm)
                for iy, ix in zip(*np.nonzero(~(margin > 0.0))):  # broken, or not finite
                    ax.text(ix, iy, "x", ha="center", va="center", color="black", fontsize=9)
                long = max(len(v) for v in xs) > 5
                ax.set_xticks(range(len(xs)), xs, rotation=35 if long else 0, ha="right" if long else "center",
                              fontsize=8)
                ax.set_yticks(range(len(ys)), ys, fontsize=8)
                ax.set_title(f"{c.upper()}", fontsize=10)
                ax.set_xlabel(names.get(x, x), fontsize=9)
                if j == 0:
                    ax.set_ylabel(names.get(y, y), fontsize=9)
            bar = fig.colorbar(im, ax=axs[i, :], shrink=0.9, label=label)
            if i == 1:  # the margin's two logarithmic sides: ticks at the decades either side of 0
                lo, hi = norm.vmin, norm.vmax
                ticks = [v for v in (-10.0, -1.0, -0.1, -0.01, 0.0, 0.01, 0.1, 1.0) if lo <= v <= hi]
                bar.set_ticks(ticks, labels=[f"{v:g}" for v in ticks])
        fig.suptitle(f"Sweep{' — ' + title if title else ''}: worst case over the other axes; x = constraint "
                     f"broken", fontsize=10)
        paths.append(_save(fig, out_dir / "sweep_heatmaps.png", plt))
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    data = [[r["rms_z1"] for r in ok if r["controller"] == c and math.isfinite(r["rms_z1"])] for c in controllers]
    ax.boxplot(data, tick_labels=[c.upper() for c in controllers])
    ax.set_yscale("log")
    ax.set_ylabel("RMS |z1| (rad), log")
    ax.grid(alpha=0.3)
    ax.set_title(f"RMS |z1| per controller over the sweep{' — ' + title if title else ''}", fontsize=10)
    paths.append(_save(fig, out_dir / "sweep_boxplot.png", plt))
    return paths


def _sweep_grids(ok, c, x, y, xs, ys):
    """Controller ``c``'s (rms, margin) grids over ``ys`` x ``xs``: the worst case over the other axes."""
    import numpy as np

    rms = np.full((len(ys), len(xs)), np.nan)
    margin = np.full((len(ys), len(xs)), np.nan)
    for r in ok:
        if r["controller"] != c or x not in r or y not in r:
            continue
        iy, ix = ys.index(_axis_text(r[y])), xs.index(_axis_text(r[x]))
        rms[iy, ix] = np.nanmax([rms[iy, ix], r["rms_z1"]])
        margin[iy, ix] = np.nanmin([margin[iy, ix], r["min_margin"]])
    return rms, margin


def _rms_norm(grids):
    """One log scale for every controller's RMS (a diverged run is radians beside milliradians)."""
    import numpy as np
    from matplotlib import colors

    values = np.concatenate([g[0].ravel() for g in grids.values()])
    positive = values[np.isfinite(values) & (values > 0)]
    return colors.LogNorm(vmin=positive.min(), vmax=positive.max()) if positive.size else None


def _margin_norm(grids):
    """One scale for every controller's margin: red for a broken constraint (margin <= 0), green for a held one,
    never the pale middle of the map (a cell broken by 1 mm is plainly orange), each side logarithmic beyond
    5 mrad up to that side's worst -- a cell that diverged by metres is the darkest red."""
    import numpy as np
    from matplotlib import colors

    values = np.concatenate([g[1].ravel() for g in grids.values()])
    finite = values[np.isfinite(values)]
    lo = min(float(finite.min()), -0.01) if finite.size else -0.01
    hi = max(float(finite.max()), 0.01) if finite.size else 0.01
    lin, broken, held = 0.005, 0.38, 0.55  # the colours of a margin just below and just above 0
    g = lambda m: np.sign(m) * np.log10(1.0 + np.abs(m) / lin)  # noqa: E731
    g_inv = lambda v: np.sign(v) * lin * (10.0 ** np.abs(v) - 1.0)  # noqa: E731
    glo, ghi = float(g(lo)), float(g(hi))

    def forward(m):
        v = g(np.asarray(m, dtype=float))
        return np.where(v <= 0, broken * (1.0 - v / glo), held + (1.0 - held) * v / ghi)

    def inverse(f):
        f = np.asarray(f, dtype=float)
        return g_inv(np.where(f <= broken, (1.0 - f / broken) * glo, np.maximum(f - held, 0.0) / (1.0 - held) * ghi))

    return colors.FuncNorm((forward, inverse), vmin=lo, vmax=hi)


def _sort_key(text: str):
    try:
        return (0, float(text), text)
    except ValueError:
        return (1, 0.0, text)


def _save(fig, path: Path, plt) -> Path:
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
