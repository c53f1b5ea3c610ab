"""Paper-style figures (Figs. 2-5): tracking, u against H(u), errors z11 and z12."""

from __future__ import annotations

from pathlib import Path

from .experiment import Trajectory

__all__ = ["write_figures", "write_rerun_figure"]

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


def write_rerun_figure(t, u_recorded, u_rerun, path: Path, title: str = "") -> Path:
    """The recorded commands against a rerun's, per axis, with their difference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    for i in range(2):
        axs[i, 0].plot(t, u_recorded[:, i], lw=0.8, label="recorded")
        axs[i, 0].plot(t, u_rerun[:, i], lw=0.8, label="rerun")
        axs[i, 0].set_ylabel(f"u {AXES[i]} (V)")
        axs[i, 1].plot(t, u_rerun[:, i] - u_recorded[:, i], lw=0.8, color="C2")
        axs[i, 1].set_ylabel(f"rerun - recorded {AXES[i]} (V)")
        for ax in axs[i]:
            ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=8)
    axs[1, 0].set_xlabel("t (s)")
    axs[1, 1].set_xlabel("t (s)")
    fig.suptitle(f"Offline rerun (open loop): {title}")
    return _save(fig, Path(path), plt)


def _save(fig, path: Path, plt) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
