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

__all__ = ["write_animation", "plot_run", "plot_snapshots", "animate_run", "save_figure", "check_animation_path",
           "reference_angles", "motion_span"]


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


SETTLE_FRACTION = 0.25
"""Snapshots and the animation run to the move's end plus this fraction of the move (at least
SETTLE_MIN_S): the motion and its first ringing, not a long settled tail."""
SETTLE_MIN_S = 0.5
MAX_FRAMES = 80      # animation frames: a GIF of a few seconds to write, whatever the run
ANIMATION_DPI = 60   # a 5 x 5 in frame is 300 x 300 pixels


def reference_angles(result) -> np.ndarray | None:
    """(nt, n) joint reference (rad or m) of a run, rebuilt from ``result.meta['options']``; None
    for a run that did not record its trajectory."""
    from flexarm.sim.trajectory import JointTrajectory

    record = result.meta.get("options", {}).get("trajectory")
    if not record:
        return None
    arrays = {key: None if value is None else np.asarray(value, float)
              for key, value in record.items() if key != "profile"}
    trajectory = JointTrajectory(record["profile"], **arrays)
    return np.array([trajectory(t)[0] for t in result.t]).reshape(result.t.size, -1)


def _model_of(result):
    """The run's model, rebuilt from the arm file it recorded."""
    from flexarm.arm.spec import loads_arm
    from flexarm.engine.model import build_model
    from flexarm.engine.spatial_model import build_spatial_model

    spec = loads_arm(result.meta["arm_file"], "the run's arm file")
    return (build_spatial_model if spec.space == "spatial" else build_model)(spec)


def _placement(result):
    """``place(k, polylines)``: the base-frame polylines of row k in the world, for a run on a
    moving base (its arm file's [base.motion]); unchanged otherwise."""
    from flexarm.arm.spec import loads_arm

    text = result.meta.get("arm_file")
    motion = loads_arm(text, "the run's arm file").base_motion if text else None
    if motion is None:
        return lambda k, lines: lines
    from flexarm.engine.base_motion import base_state
    from flexarm.engine.kinematics import in_world

    return lambda k, lines: [in_world(points, base_state(motion, result.t[k])) for points in lines]


def _joint_unit(model) -> tuple[str, float, str]:
    """Angles in degrees; an arm with a prismatic joint keeps SI units (rad, m); the unit of
    the joint efforts."""
    if any(link.joint == "prismatic" for link in model.spec.links):
        return "rad or m", 1.0, "N m or N"
    return "deg", float(np.degrees(1.0)), "N m"


def plot_run(result, path: str | None = None, title: str = "", fig=None, model=None):
    """Six panels over time: joint coordinates with their reference, the tracking error, joint
    rates (Bascetta Fig. 1), joint torques, root strains (Fig. 2) and the signed tip deflections
    w_i(l_i); drawn into ``fig`` (a new 11 x 9 in figure if None), saved to ``path`` if given.
    ``model`` (the run's, rebuilt from its arm file if None) gives w_i(l_i). Returns the Figure."""
    from flexarm.sim.summary import deflection_ratios

    model = model or _model_of(result)
    lengths = np.array([link.length for link in model.spec.links])
    if fig is None:
        fig = _pyplot().figure(figsize=(11, 9))
    axes = fig.subplots(3, 2, sharex=True)
    t, n = result.t, result.n_links
    unit, scale, effort = _joint_unit(model)
    reference = reference_angles(result)
    # root strain needs a section; without one, the curvature it is proportional to
    bending = (1e6 * result.root_strain, "root strain [micro]") if np.any(result.root_strain) \
        else (result.root_curvature, "root curvature w''(0) [1/m]")
    panels = [
        (axes[0, 0], scale * result.theta, f"joint coordinate [{unit}]", "theta"),
        (axes[0, 1], None if reference is None else scale * (result.theta - reference),
         f"tracking error theta - theta_ref [{unit}]", "theta"),
        (axes[1, 0], scale * result.theta_rate, f"joint rate [{unit}/s]", "theta_dot"),
        (axes[1, 1], result.tau, f"joint torque [{effort}]", "tau"),
        (axes[2, 0], *bending, "link"),
        (axes[2, 1], 1e3 * deflection_ratios(model, result.q) * lengths,
         "tip deflection |w_i(l_i)| [mm]" if model.spec.space == "spatial"
         else "signed tip deflection w_i(l_i) [mm]", "w_i(l_i), link"),
    ]
    for ax, series, label, prefix in panels:
        for j in range(n if series is not None else 0):
            ax.plot(t, series[:, j], label=f"{prefix} {j + 1}")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if reference is not None:
        for j in range(n):
            axes[0, 0].plot(t, scale * reference[:, j], "k--", lw=1, label="reference" if j == 0 else None)
    for ax in axes.flat:
        if ax.lines:
            ax.legend(fontsize=8)
    for ax in axes[2]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or "flexarm simulation")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig


def motion_span(result) -> float:
    """The end (s) of the part of a run worth showing: the move plus SETTLE_FRACTION of it (at
    least SETTLE_MIN_S), or the whole run when it has no move or ends sooner."""
    move_end = float(result.meta.get("move_end_s", 0.0))
    if move_end <= 0.0:
        return float(result.t[-1])
    return float(min(result.t[-1], move_end + max(SETTLE_FRACTION * move_end, SETTLE_MIN_S)))


def _instants(result, count: int) -> np.ndarray:
    """Indices of ``count`` rows spread evenly over the motion span."""
    times = np.linspace(result.t[0], motion_span(result), count)
    return np.unique(np.minimum(np.searchsorted(result.t, times), result.t.size - 1))


def plot_snapshots(result, shape_of: Callable[[np.ndarray], list], path: str | None = None,
                   count: int = 8, title: str = "", ax=None):
    """The deformed arm at ``count`` instants spread over the motion (:func:`motion_span`);
    ``shape_of(q)`` gives the (k, 2) polylines of the arm. Drawn into ``ax`` (a new 7 x 6 in
    figure if None), saved to ``path`` if given. Returns the Figure."""
    from matplotlib import colormaps

    if ax is None:
        ax = _pyplot().figure(figsize=(7, 6)).subplots()
    fig = ax.figure
    rows = _instants(result, count)
    colours = colormaps["viridis"](np.linspace(0, 1, rows.size))
    place = _placement(result)
    for colour, k in zip(colours, rows):
        for j, points in enumerate(place(k, shape_of(result.q[k]))):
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


def _rigid(result, q: np.ndarray) -> np.ndarray:
    """q with every elastic coordinate zeroed: the rigid arm at the same joint coordinates."""
    out = q.copy()
    out[result.n_links:] = 0.0
    return out


def animate_run(result, shape_of: Callable[[np.ndarray], list], path: str, fps: int = 25,
                magnify: float = 1.0) -> str:
    """Animate the arm over the motion (:func:`motion_span`): the deflected arm, the rigid arm
    at the same joint coordinates as a grey ghost and the end effector's trace. GIF (Pillow),
    or MP4 when the name asks for it and ffmpeg exists; at most MAX_FRAMES frames at
    ANIMATION_DPI, played at ``fps`` or slower so that it lasts as long as the motion. The axes
    are drawn once and each frame blits the moving lines over them.

    Returns the path written. ``magnify`` is applied by ``shape_of`` callers that support it.
    """
    return write_animation(result, lambda rows: _render_frames(result, shape_of, rows), path, fps)


def write_animation(result, render: Callable, path: str, fps: int = 25) -> str:
    """Write the frames ``render(rows)`` yields ((h, w, 3) uint8 images of the run's rows, at
    most MAX_FRAMES over the motion) as a GIF, or an MP4 (ffmpeg), at ``fps`` or slower so that
    it lasts as long as the motion; returns the path."""
    check_animation_path(path)
    rows = _instants(result, MAX_FRAMES)
    span = max(motion_span(result) - result.t[0], 1e-9)
    rate = float(np.clip(rows.size / span, 1.0, fps))
    frames = list(render(rows))
    write = _write_mp4 if path.lower().endswith(".mp4") else _write_gif
    atomic_write(path, lambda tmp: write(frames, rate, tmp), "path", ANIMATION_SUFFIXES)
    return path


def _render_frames(result, shape_of, rows):
    """(h, w, 3) uint8 images of the arm at ``rows``, off screen (no pyplot, no backend)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5, 5), dpi=ANIMATION_DPI)
    canvas = FigureCanvasAgg(fig)
    ax = fig.subplots()
    reach = np.max(np.abs(result.tip_xy)) * 1.1 + 1e-9
    ax.set(xlim=(-reach, reach), ylim=(-reach, reach), xlabel="x [m]", ylabel="y [m]",
           aspect="equal", title=result.meta.get("arm", "") or "flexarm run")
    ax.grid(alpha=0.3)
    count = len(shape_of(result.q[0]))
    ghosts = [ax.plot([], [], color="0.7", lw=2, animated=True,
                      label="rigid arm" if b == 0 else None)[0] for b in range(count)]
    lines = [ax.plot([], [], "C0", lw=3, animated=True,
                     label="deflected arm" if b == 0 else None)[0] for b in range(count)]
    trace = ax.plot([], [], "k:", lw=1, animated=True, label="end-effector trace")[0]
    label = ax.text(0.02, 0.95, "", transform=ax.transAxes, animated=True)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    tip = result.end_effector_xy
    place = _placement(result)
    for k in rows:
        canvas.restore_region(background)
        for artists, q in ((ghosts, _rigid(result, result.q[k])), (lines, result.q[k])):
            for line, points in zip(artists, place(k, shape_of(q))):
                line.set_data(points[:, 0], points[:, 1])
        trace.set_data(tip[: k + 1, 0], tip[: k + 1, 1])
        label.set_text(f"t = {result.t[k]:.2f} s")
        for artist in (*ghosts, *lines, trace, label):
            ax.draw_artist(artist)
        canvas.blit(fig.bbox)
        yield np.asarray(canvas.buffer_rgba())[:, :, :3].copy()


def _write_gif(frames, rate: float, path: str) -> None:
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:],
                   duration=int(round(1000 / rate)), loop=0)


def _write_mp4(frames, rate: float, path: str) -> None:
    import subprocess

    height, width = frames[0].shape[:2]
    command = ["ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24",
               "-s", f"{width}x{height}", "-r", f"{rate:g}", "-i", "-",
               "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p", "-f", "mp4", path]
    subprocess.run(command, input=b"".join(f.tobytes() for f in frames), check=True)
