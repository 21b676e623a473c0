"""Figures of a sweep's table: a metric along one parameter (lines, one per value of a second),
or over two parameters (a heat map).

    plot_sweep(table, x="link[*].tip.mass", metrics=["j_alpha1", "j_alpha2"], path="fig2.png")
    plot_heatmap(table, x="theta1", y="theta2", metric="f1_hz", path="f1.png")
"""

from __future__ import annotations

import os

import numpy as np

from flexarm.errors import OptionError

__all__ = ["plot_sweep", "plot_heatmap", "default_plot"]


def _column(table, name: str, what: str) -> np.ndarray:
    if name not in table.columns:
        raise OptionError(what, name, "expected a column of the sweep: " + ", ".join(map(str, table.columns)))
    return table[name].to_numpy(float)


def _spread(values: np.ndarray) -> bool:
    """Values spanning more than a decade (and positive): drawn on a log axis."""
    finite = values[np.isfinite(values)]
    return finite.size > 0 and finite.min() > 0 and finite.max() / finite.min() > 10


def _geometric(values: np.ndarray) -> bool:
    """A parameter axis of geometrically spaced values (a ``log`` SPEC): drawn on a log axis."""
    u = np.unique(values[np.isfinite(values)])
    if u.size < 3 or u[0] <= 0:
        return False
    steps = np.diff(np.log(u))
    return bool(np.allclose(steps, steps[0], rtol=1e-6) and not np.allclose(np.diff(u), u[1] - u[0], rtol=1e-6))


def plot_sweep(table, x: str, metrics, path=None, by: str | None = None, title: str = "",
               log_y: bool | None = None, fig=None):
    """Each metric column against the parameter ``x`` (a line per value of ``by``, if given);
    written atomically to ``path`` if given. Returns the Figure."""
    from flexarm.sim.plot import _pyplot, save_figure

    xs = _column(table, x, "x")
    groups = [(None, np.ones(len(table), bool))]
    if by is not None:
        values = _column(table, by, "by")
        groups = [(v, values == v) for v in np.unique(values)]
    fig = fig or _pyplot().figure(figsize=(6.4, 4.6))
    ax = fig.subplots()
    for metric in metrics:
        ys = _column(table, metric, "metrics")
        for value, rows in groups:
            order = np.argsort(xs[rows])
            label = metric if value is None else f"{metric}, {by} = {value:.4g}"
            ax.plot(xs[rows][order], ys[rows][order], label=label)
        if log_y if log_y is not None else _spread(ys):
            ax.set_yscale("log")
    if _geometric(xs):
        ax.set_xscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(", ".join(metrics) if len(metrics) < 3 else "metric")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, os.fspath(path), option="path")
    return fig


def plot_heatmap(table, x: str, y: str, metric: str, path=None, title: str = "", fig=None):
    """``metric`` over the grid of ``x`` and ``y`` (a colour map; log colours when it spans
    decades). Returns the Figure."""
    from matplotlib.colors import LogNorm

    from flexarm.sim.plot import _pyplot, save_figure

    xs, ys, zs = _column(table, x, "x"), _column(table, y, "y"), _column(table, metric, "metric")
    ux, uy = np.unique(xs), np.unique(ys)
    grid = np.full((uy.size, ux.size), np.nan)
    grid[np.searchsorted(uy, ys), np.searchsorted(ux, xs)] = zs
    fig = fig or _pyplot().figure(figsize=(6.4, 4.8))
    ax = fig.subplots()
    norm = LogNorm() if _spread(zs) else None
    mesh = ax.pcolormesh(ux, uy, grid, shading="nearest", norm=norm)
    fig.colorbar(mesh, ax=ax, label=metric)
    if _geometric(xs):
        ax.set_xscale("log")
    if _geometric(ys):
        ax.set_yscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(title or f"{metric} over {x} and {y}", fontsize=10)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, os.fspath(path), option="path")
    return fig


def default_plot(table, parameters, metric_columns, path) -> None:
    """The figure a sweep asks for without saying more: ``metric_columns`` (up to six) as lines
    over the one swept parameter, or a heat map of the first over the first two swept parameters
    (the others held at their first value)."""
    swept = [name for name in parameters if table[name].nunique() > 1]
    if not swept:
        raise OptionError("plot", os.fspath(path), "expected a parameter with more than one value")
    if len(swept) == 1:
        plot_sweep(table, swept[0], metric_columns[:6], path)
        return
    rows = np.ones(len(table), bool)
    for name in swept[2:]:
        rows &= table[name].to_numpy() == table[name].iloc[0]
    plot_heatmap(table[rows], swept[0], swept[1], metric_columns[0], path)
