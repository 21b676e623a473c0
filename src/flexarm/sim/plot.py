"""Figures and animations of simulated runs (Matplotlib; files written atomically).

The plot functions return their Figure and draw into a ``fig=`` or ``ax=`` given to them; they
write a file only when given a path. They leave the user's Matplotlib backend alone: the
non-interactive Agg backend is chosen only when pyplot has not been imported yet (a script or
the command line), never under a notebook's or an application's.
"""

from __future__ import annotations

import shutil
import sys
from typing import Callable

import numpy as np

from flexarm.errors import OptionError
from flexarm.files import atomic_write, check_writable

ANIMATION_SUFFIXES = (".gif", ".mp4")

__all__ = ["plot_run", "plot_snapshots", "animate_run", "save_figure", "check_animation_path"]


def _pyplot():
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:   # nobody chose a backend: draw off screen
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def save_figure(fig, path: str, option: str = "path") -> None:
    """Save a Matplotlib figure atomically (:func:`flexarm.files.atomic_write`) and close it."""
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120), option, FIGURE_SUFFIXES)
    finally:
        _pyplot().close(fig)


def plot_run(result, path: str | None = None, title: str = "", fig=None):
    """Four panels: joint angles, joint rates (Bascetta Fig. 1), root strains (Fig. 2), tip
    deflections; drawn into ``fig`` (a new 11 x 7 in figure if None), saved to ``path`` if
    given. Returns the Figure."""
    if fig is None:
        fig = _pyplot().figure(figsize=(11, 7))
    axes = fig.subplots(2, 2, sharex=True)
    t = result.t
    n = result.n_links
    # root strain needs a section; without one, the curvature it is proportional to
    bending = (1e6 * result.root_strain, "root strain [micro]") if np.any(result.root_strain) \
        else (result.root_curvature, "root curvature [1/m]")
    panels = [
        (axes[0, 0], np.degrees(result.theta), "joint angle [deg]", "theta"),
        (axes[0, 1], np.degrees(result.theta_rate), "joint rate [deg/s]", "theta_dot"),
        (axes[1, 0], *bending, "link"),
        (axes[1, 1], 1e3 * result.tip_deflection, "tip deflection [mm]", "link"),
    ]
    for ax, series, label, prefix in panels:
        for j in range(n):
            ax.plot(t, series[:, j], label=f"{prefix} {j + 1}")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or "flexarm simulation")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_snapshots(result, shape_of: Callable[[np.ndarray], list], path: str | None = None,
                   count: int = 8, title: str = "", ax=None):
    """The deformed arm at ``count`` instants; ``shape_of(q)`` gives each link's (k, 2) points.
    Drawn into ``ax`` (a new 7 x 6 in figure if None), saved to ``path`` if given. Returns the
    Figure."""
    from matplotlib import colormaps

    if ax is None:
        ax = _pyplot().figure(figsize=(7, 6)).subplots()
    fig = ax.figure
    colours = colormaps["viridis"](np.linspace(0, 1, count))
    for colour, k in zip(colours, np.linspace(0, result.t.size - 1, count).astype(int)):
        for j, points in enumerate(shape_of(result.q[k])):
            ax.plot(points[:, 0], points[:, 1], color=colour, lw=2,
                    label=f"t = {result.t[k]:.2f} s" if j == 0 else None)
    ax.plot(result.end_effector_xy[:, 0], result.end_effector_xy[:, 1], "k:", lw=1,
            label="end-effector path")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7, loc="best")
    ax.set_title(title or "deformed arm")
    if path is not None:
        save_figure(fig, path)
    return fig


def check_animation_path(path: str, option: str = "path") -> None:
    """Refuse an animation file that cannot be written: its folder, its suffix, and for .mp4 a
    missing ffmpeg (checked before a run, not after it)."""
    check_writable(path, option, ANIMATION_SUFFIXES)
    if path.lower().endswith(".mp4") and shutil.which("ffmpeg") is None:
        raise OptionError(option, path, "expected a .gif name: ffmpeg is not installed")


def animate_run(result, shape_of: Callable[[np.ndarray], list], path: str, fps: int = 25,
                magnify: float = 1.0) -> str:
    """Animate the arm: GIF (Pillow), or MP4 when the name asks for it and ffmpeg exists.

    Returns the path written. ``magnify`` is applied by ``shape_of`` callers that support it.
    """
    from matplotlib import animation

    plt = _pyplot()
    wants_mp4 = path.lower().endswith(".mp4")
    check_animation_path(path)
    frames = np.unique(np.searchsorted(result.t, np.arange(result.t[0], result.t[-1], 1.0 / fps)))
    reach = np.max(np.abs(result.tip_xy)) * 1.1 + 1e-9
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    lines = [ax.plot([], [], lw=3)[0] for _ in range(result.n_links)]
    label = ax.text(0.02, 0.95, "", transform=ax.transAxes)

    def draw(k):
        for line, points in zip(lines, shape_of(result.q[k])):
            line.set_data(points[:, 0], points[:, 1])
        label.set_text(f"t = {result.t[k]:.2f} s")
        return (*lines, label)

    anim = animation.FuncAnimation(fig, draw, frames=frames, blit=True)
    writer = animation.FFMpegWriter(fps=fps) if wants_mp4 else animation.PillowWriter(fps=fps)
    try:
        atomic_write(path, lambda tmp: anim.save(tmp, writer=writer), "path", ANIMATION_SUFFIXES)
    finally:
        plt.close(fig)
    return path
