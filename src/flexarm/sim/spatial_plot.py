"""A 3-D picture of a deformed spatial arm (docs/spatial.md section 9): each link's centre line
and the flexible base's from the spatial engine's frames and stations, the undeformed arm beside
it as a ghost."""

from __future__ import annotations

import numpy as np

from flexarm.engine.spatial_energy import world_point
from flexarm.engine.spatial_layout import NG, make_work
from flexarm.engine.spatial_model import SpatialModel
from flexarm.engine.spatial_passes import position_pass, station_point
from flexarm.jit import njit
from flexarm.sim.plot import ANIMATION_DPI, _instants, _pyplot, save_figure, write_animation

__all__ = ["spatial_centre_lines", "plot_spatial_arm", "plot_spatial_snapshots",
           "animate_spatial_run"]


def spatial_centre_lines(model: SpatialModel, q, base: bool = False) -> list[np.ndarray]:
    """Per link, the world points (m + 2, 3) of its centre line: root, Gauss stations, tip; with
    ``base``, the flexible base's line (clamp to tip) after the links' (if the arm has one)."""
    a, n = model.arrays, model.n_links
    bodies = len(_body_labels(model)) if base else n     # the packed rows: links, then the base
    points = np.zeros((bodies, a.station_x.shape[1] + 2, 3))
    _centre_line_points(a, make_work(n, max(model.max_elastic, 1)),
                        np.ascontiguousarray(q, dtype=float), bodies, points)
    return [points[i, : a.ints[i, NG] + 2] for i in range(bodies)]


def _body_labels(model: SpatialModel) -> list[str]:
    """The names of the lines of :func:`spatial_centre_lines` with ``base=True`` (the legend's;
    their number is the number of bodies drawn)."""
    return [f"link {k + 1}" for k in range(model.n_links)] + ["base"] * (model.spec.base is not None)


@njit(cache=True, native=True)
def _centre_line_points(a, work, q, n, points):
    """``points[i, :NG_i + 2]`` (3,): body i's root, Gauss stations and tip (world) at q, for
    the first ``n`` packed rows (the links, then the flexible base)."""
    position_pass(a, work, q)
    r, Phi = work.vec3[0], work.Phi
    for i in range(n):
        stations = a.ints[i, NG]
        for c in range(3):
            points[i, 0, c] = work.p[i, c]
            points[i, stations + 1, c] = world_point(work.p, work.R, i, work.d[i], c)
        for g in range(stations):
            station_point(a, i, g, q, r, Phi)
            for c in range(3):
                points[i, g + 1, c] = world_point(work.p, work.R, i, r, c)


def plot_spatial_arm(model: SpatialModel, q, path: str, scale: float = 1.0):
    """Draw the arm at q (deflections times ``scale``) and the rigid arm at the same joint
    angles; saves to ``path`` (png, pdf, svg) and returns the Figure."""
    plt = _pyplot()
    q = np.asarray(q, dtype=float)
    shown = q.copy()
    shown[model.n_links:] *= scale
    rigid = q.copy()
    rigid[model.n_links:] = 0.0
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    for k, line in enumerate(spatial_centre_lines(model, rigid, base=True)):
        ax.plot(*line.T, color="0.75", lw=1, ls="--", label="rigid" if k == 0 else None)
    for line, label in zip(spatial_centre_lines(model, shown, base=True), _body_labels(model)):
        ax.plot(*line.T, lw=2, label=label)
        ax.scatter(*line[-1], s=12)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"{model.spec.name or 'arm'}" + (f" (deflections x {scale:g})" if scale != 1 else ""))
    ax.legend(loc="upper left", fontsize=8)
    save_figure(fig, path)
    return fig


def plot_spatial_snapshots(model: SpatialModel, result, path: str | None = None, count: int = 8,
                           title: str = ""):
    """The deformed arm in 3-D at ``count`` instants spread over the motion (as the planar
    :func:`flexarm.sim.plot.plot_snapshots`: one colour per instant, the end effector's path
    dotted); saved to ``path`` if given. Returns the Figure."""
    from matplotlib import colormaps

    fig = _pyplot().figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    rows = _instants(result, count)
    for colour, k in zip(colormaps["viridis"](np.linspace(0, 1, rows.size)), rows):
        for j, points in enumerate(spatial_centre_lines(model, result.q[k], base=True)):
            ax.plot(*points.T, color=colour, lw=2,
                    label=f"t = {result.t[k]:.2f} s" if j == 0 else None)
    ax.plot(*result.tip_xy[:, -1, :].T, "k:", lw=1, label="end-effector path")
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title=title or "deformed arm")
    ax.legend(fontsize=7, loc="upper left")
    if path is not None:
        save_figure(fig, path)
    return fig


def animate_spatial_run(model: SpatialModel, result, path: str, fps: int = 25) -> str:
    """Animate a spatial run in 3-D (:func:`flexarm.sim.plot.write_animation`: GIF, or MP4
    with ffmpeg): the deflected arm's centre lines, the rigid arm at the same joint angles as a
    grey ghost and the end effector's trace. Returns the path written."""
    return write_animation(result, lambda rows: _spatial_frames(model, result, rows), path, fps)


def _spatial_frames(model: SpatialModel, result, rows):
    """(h, w, 3) uint8 images of the arm at ``rows``, off screen (no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5, 5), dpi=ANIMATION_DPI)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    reach = np.max(np.abs(result.tip_xy)) * 1.1 + 1e-9
    ax.set(xlim=(-reach, reach), ylim=(-reach, reach), zlim=(-reach, reach), xlabel="x [m]",
           ylabel="y [m]", zlabel="z [m]", title=result.meta.get("arm", "") or "flexarm run")
    bodies = len(_body_labels(model))
    ghosts = [ax.plot([], [], [], color="0.7", lw=2, label="rigid arm" if i == 0 else None)[0]
              for i in range(bodies)]
    lines = [ax.plot([], [], [], "C0", lw=3, label="deflected arm" if i == 0 else None)[0]
             for i in range(bodies)]
    tip = result.tip_xy[:, -1, :]
    trace = ax.plot([], [], [], "k:", lw=1, label="end-effector trace")[0]
    label = ax.text2D(0.02, 0.95, "", transform=ax.transAxes)
    ax.legend(fontsize=7, loc="lower right")
    for k in rows:
        rigid = result.q[k].copy()
        rigid[model.n_links:] = 0.0
        for artists, q in ((ghosts, rigid), (lines, result.q[k])):
            for line, points in zip(artists, spatial_centre_lines(model, q, base=True)):
                line.set_data_3d(points[:, 0], points[:, 1], points[:, 2])
        trace.set_data_3d(tip[: k + 1, 0], tip[: k + 1, 1], tip[: k + 1, 2])
        label.set_text(f"t = {result.t[k]:.2f} s")
        canvas.draw()
        yield np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
