"""A 3-D picture of a deformed spatial arm (docs/spatial.md section 9): each link's centre line
from the spatial engine's frames and stations, the undeformed arm beside it as a ghost."""

from __future__ import annotations

import numpy as np

from flexarm.engine.spatial_layout import NG, make_work
from flexarm.engine.spatial_model import SpatialModel
from flexarm.engine.spatial_passes import position_pass, station_point
from flexarm.sim.plot import _pyplot, save_figure

__all__ = ["spatial_centre_lines", "plot_spatial_arm"]


def spatial_centre_lines(model: SpatialModel, q) -> list[np.ndarray]:
    """Per link, the world points (m + 2, 3) of its centre line: root, Gauss stations, tip."""
    q = np.ascontiguousarray(q, dtype=float)
    a = model.arrays
    work = make_work(model.n_links, max(model.max_elastic, 1))
    position_pass(a, work, q)
    r, Phi = np.zeros(3), np.zeros((3, max(model.max_elastic, 1)))
    lines = []
    for i in range(model.n_links):
        R, p = work.R[i], work.p[i]
        points = [p.copy()]
        for g in range(a.ints[i, NG]):
            station_point(a, i, g, q, r, Phi)
            points.append(p + R @ r)
        points.append(p + R @ work.d[i])
        lines.append(np.array(points))
    return lines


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
    for k, line in enumerate(spatial_centre_lines(model, rigid)):
        ax.plot(*line.T, color="0.75", lw=1, ls="--", label="rigid" if k == 0 else None)
    for k, line in enumerate(spatial_centre_lines(model, shown)):
        ax.plot(*line.T, lw=2, label=f"link {k + 1}")
        ax.scatter(*line[-1], s=12)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"{model.spec.name or 'arm'}" + (f" (deflections x {scale:g})" if scale != 1 else ""))
    ax.legend(loc="upper left", fontsize=8)
    save_figure(fig, path)
    return fig
