"""Paper-style figures (Figs. 2-5): tracking, u against H(u), errors z11 and z12."""

from __future__ import annotations

from pathlib import Path

from .experiment import Trajectory

__all__ = ["write_figures"]

AXES = ("pitch", "yaw")


def write_figures(runs: list[Trajectory], out_dir: Path, title: str = "") -> list[Path]:
    """Write tracking.png, inputs.png and errors.png with ``runs`` overlaid; returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []

    fig, axs = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for i, ax in enumerate(axs):
        ref = runs[0]
        ax.plot(ref.t, ref.xd[:, i], "k--", lw=1.2, label="$x_d$")
        ax.axhline(ref.kc[i], color="r", lw=0.8, ls=":", label="$\\pm K_c$")
        ax.axhline(-ref.kc[i], color="r", lw=0.8, ls=":")
        for tr in runs:
            ax.plot(tr.t, tr.x[:, i], lw=0.9, label=tr.controller.upper())
        ax.set_ylabel(f"{AXES[i]} (rad)")
        ax.grid(alpha=0.3)
    axs[0].legend(loc="upper right", fontsize=8, ncol=3)
    axs[-1].set_xlabel("t (s)")
    fig.suptitle(f"(a) Tracking {title}")
    paths.append(_save(fig, out_dir / "tracking.png", plt))

    fig, axs = plt.subplots(2, len(runs), figsize=(4.5 * len(runs), 6), sharex=True, squeeze=False)
    for j, tr in enumerate(runs):
        for i in range(2):
            ax = axs[i, j]
            ax.plot(tr.t, tr.u[:, i], lw=0.8, label="u")
            ax.plot(tr.t, tr.h[:, i], lw=0.6, label="H(u)")
            ax.set_title(f"{tr.controller.upper()} {AXES[i]}", fontsize=9)
            ax.grid(alpha=0.3)
        axs[1, j].set_xlabel("t (s)")
    axs[0, 0].set_ylabel("V_p (V)")
    axs[1, 0].set_ylabel("V_y (V)")
    axs[0, 0].legend(fontsize=8)
    fig.suptitle(f"(b) Input u and quantized input H(u) {title}")
    paths.append(_save(fig, out_dir / "inputs.png", plt))

    fig, axs = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for i, ax in enumerate(axs):
        for tr in runs:
            ax.plot(tr.t, tr.x[:, i] - tr.xd[:, i], lw=0.9, label=tr.controller.upper())
        ax.set_ylabel(f"$z_{{1{i + 1}}}$ (rad)")
        ax.grid(alpha=0.3)
    axs[0].legend(loc="upper right", fontsize=8, ncol=4)
    axs[-1].set_xlabel("t (s)")
    fig.suptitle(f"(c) Tracking errors {title}")
    paths.append(_save(fig, out_dir / "errors.png", plt))
    return paths


def _save(fig, path: Path, plt) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
