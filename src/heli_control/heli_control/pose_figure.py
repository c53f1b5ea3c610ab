"""The pose figure of a run (``pose.png``, ``heli report``): the Aero 2 drawn in 3D at chosen instants -- the
disturbance's onset, the largest |z1| of each axis, the closest approach to a bound -- for people without
Foxglove.  The geometry is ``heli_msgs_py.aero2_geometry``'s, the one the live view's 3D scene draws: the
measured machine solid, the reference x_d as a blue ghost, the bounds +-Kc as arcs with a marker at each end
(red when the body is within ``warn`` x Kc of it), the rotors coloured by the applied volts H(u).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from heli_msgs_py import aero2_geometry as geo

from .experiment import Trajectory

__all__ = ["write_pose_figure", "draw", "instants"]

FIGSIZE = (11.0, 9.0)
DPI = 110
GHOST = geo.GHOST_COLOUR[:3]  # a dashed outline: the colour opaque


def instants(tr: Trajectory, events=()) -> list[tuple[int, str]]:
    """``(sample index, why)`` of the instants drawn, in time order, each once: the events' (the disturbance
    onset), the largest |z1| of pitch and of yaw, the smallest margin to a bound."""
    z1 = np.abs(tr.x[:, :2] - tr.xd)
    margin = (np.asarray(tr.kc) - np.abs(tr.x[:, :2])) / np.asarray(tr.kc)
    picks = [(int(np.searchsorted(tr.t, t)), label) for t, label in events if tr.t[0] <= t <= tr.t[-1]]
    for i, axis in enumerate(("pitch", "yaw")):
        k = int(np.argmax(z1[:, i]))
        picks.append((k, f"largest |z1| {axis}: {z1[k, i]:.3g} rad"))
    k, axis = np.unravel_index(int(np.argmin(margin)), margin.shape)
    picks.append((int(k), f"closest to a bound: {('pitch', 'yaw')[axis]} {100 * margin[k, axis]:.0f} % of Kc left"))
    out: dict[int, str] = {}
    for k, why in picks:
        out[k] = f"{out[k]}; {why}" if k in out else why
    return sorted(out.items())


def _perpendicular(axis):
    a = np.asarray(axis, float)
    u = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    return u, np.cross(a, u)


def _outline(part: geo.Part) -> list[np.ndarray]:
    """``part``'s outline in its frame: a box's 12 edges, a cylinder's end circles and four lines between them (a
    disc: its circle)."""
    c, s = np.asarray(part.centre), np.asarray(part.size) / 2
    if part.shape == "box":
        corners = [c + s * np.array([i, j, k]) for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]
        return [np.array([corners[a], corners[b]]) for a in range(8) for b in range(a + 1, 8)
                if bin(a ^ b).count("1") == 1]
    u, v = _perpendicular(part.axis)
    ring = [np.cos(a) * u + np.sin(a) * v for a in np.linspace(0.0, 2 * math.pi, 33)]
    if part.size[2] < 0.01:  # a disc
        return [np.array([c + s[0] * r for r in ring])]
    a = np.asarray(part.axis)
    ends = [np.array([c + e * a + s[0] * r for r in ring]) for e in (-s[2], s[2])]
    quarter = (len(ring) - 1) // 4
    return ends + [np.array([ends[0][i * quarter], ends[1][i * quarter]]) for i in range(4)]  # lines along it


def _world(frame: str, points, pitch: float, yaw: float) -> np.ndarray:
    return np.array([geo.to_world(frame, p, pitch, yaw) for p in points])


def _machine(ax, pitch, yaw, volts, limit, ghost: bool) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    for part in geo.PARTS:
        if ghost and part.frame != "body":
            continue
        for line in _outline(part):
            w = _world(part.frame, line, pitch, yaw)
            if ghost:
                ax.plot(*w.T, color=GHOST, lw=0.9, ls="--", alpha=0.8)
            elif part.rotor is not None:  # a disc: filled with the volts' colour
                ax.add_collection3d(Poly3DCollection([w], facecolor=geo.voltage_colour(volts[part.rotor], limit),
                                                     edgecolor="0.2", lw=0.6))
            else:
                ax.plot(*w.T, color="0.25", lw=1.0)


def _bounds(ax, tr: Trajectory, k: int) -> None:
    for axis in (0, 1):
        kc, angle = tr.kc[axis], float(tr.x[k, axis])
        frame, yaw = geo.BOUND_FRAMES[axis], float(tr.x[k, 1])
        ax.plot(*_world(frame, geo.bound_arc(axis, kc), 0.0, yaw).T, color="0.55", lw=1.0)
        for seg, margin in zip(geo.bound_ticks(axis, kc), geo.bound_margins(angle, kc)):
            ax.plot(*_world(frame, seg, 0.0, yaw).T, color=geo.bound_colour(margin, geo.BOUND_WARNING), lw=2.5)


def _panel(ax, tr: Trajectory, k: int, why: str) -> None:
    pitch, yaw = float(tr.x[k, 0]), float(tr.x[k, 1])
    _bounds(ax, tr, k)
    _machine(ax, float(tr.xd[k, 0]), float(tr.xd[k, 1]), tr.h[k], tr.scenario.voltage_limit, ghost=True)
    _machine(ax, pitch, yaw, tr.h[k], tr.scenario.voltage_limit, ghost=False)
    r = geo.BOUND_RADIUS * 1.15
    ax.set(xlim=(-r, r), ylim=(-r, r), zlim=(geo.PIVOT_HEIGHT - r, geo.PIVOT_HEIGHT + r))
    ax.set_box_aspect((1, 1, 1), zoom=1.25)
    ax.view_init(elev=22, azim=-60)
    ax.set_axis_off()  # no box: the base stands for the table
    ax.set_title(f"t = {tr.t[k]:.2f} s\n{why}", fontsize=9)
    ax.text2D(0.5, -0.02, f"pitch {pitch:+.3f} (x_d {tr.xd[k, 0]:+.3f}) rad, yaw {yaw:+.3f} (x_d {tr.xd[k, 1]:+.3f}) "
              f"rad\nH(u) {tr.h[k, 0]:+.1f} / {tr.h[k, 1]:+.1f} V", transform=ax.transAxes, ha="center", va="top",
              fontsize=8)


def draw(tr: Trajectory, title: str = "", events=()):
    """The figure: one 3D panel per instant of :func:`instants` (up to four)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    picks = instants(tr, events)[:4]
    cols = 2 if len(picks) > 1 else 1
    rows = math.ceil(len(picks) / cols)
    fig = plt.figure(figsize=FIGSIZE, layout="constrained")
    for j, (k, why) in enumerate(picks):
        _panel(fig.add_subplot(rows, cols, j + 1, projection="3d"), tr, k, why)
    fig.suptitle(f"The Aero 2 at chosen instants{' — ' + title if title else ''}\nmeasured (solid), x_d (blue, "
                 f"dashed), ±Kc (arcs; a marker red within {geo.BOUND_WARNING:.0%} of Kc); rotors red +V, blue -V",
                 fontsize=10)
    return fig


def write_pose_figure(tr: Trajectory, path: Path, title: str = "", events=()) -> Path:
    """``pose.png`` (:func:`draw`) at ``path``."""
    import matplotlib.pyplot as plt

    fig = draw(tr, title, events)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
