"""The run figure, snapshots, animation, mode-shape and Bode figures (issue 15): each returns its
Figure with labelled axes and units; the reference drawn is the profile's formula; the signed tip
deflection is the geometry of the deflected tip; the demo run's GIF is written in seconds."""

from __future__ import annotations

import time

import numpy as np
import pytest
from matplotlib.figure import Figure

from flexarm import linear as fl
from flexarm.arm.examples import load_example
from flexarm.cli.simulate import shape_of
from flexarm.control.plan import plan_run
from flexarm.engine.model import build_model
from flexarm.sim.plot import MAX_FRAMES, animate_run, motion_span, plot_run, plot_snapshots
from flexarm.sim.simulate import simulate


@pytest.fixture(scope="module")
def damaren():
    return build_model(load_example("damaren1998"))


@pytest.fixture(scope="module")
def quintic_run(damaren):
    """A 0.4 s quintic move to (30, 20) deg under joint PD, 1.5 s simulated."""
    plan = plan_run(damaren, profile="quintic", to=np.radians([30.0, 20.0]), duration=0.4,
                    t_end=1.5, dt_out=0.005)
    return simulate(damaren, plan.trajectory, plan.controller, **plan.settings)


def _line(ax, label):
    return next(line for line in ax.lines if line.get_label() == label)


def test_run_figure_panels_reference_and_signed_tip_deflection(quintic_run):
    run = quintic_run
    fig = plot_run(run, fig=Figure())
    assert isinstance(fig, Figure) and len(fig.axes) == 6
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["joint coordinate [deg]", "tracking error theta - theta_ref [deg]",
                      "joint rate [deg/s]", "joint torque [N m]", "root curvature w''(0) [1/m]",
                      "signed tip deflection w_i(l_i) [mm]"]
    assert [ax.get_xlabel() for ax in fig.axes[4:]] == ["time [s]"] * 2
    # the reference drawn is the quintic 10 s^3 - 15 s^4 + 6 s^5 (Bascetta PP), written here
    s = np.clip(run.t / 0.4, 0.0, 1.0)
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    reference = _line(fig.axes[0], "reference").get_ydata()
    np.testing.assert_allclose(reference, 30.0 * blend, atol=1e-9)
    # link 1's tip in its own frame is (l - 1/2 q S q, w_1(l_1)): w_1 is the tip's component
    # along the link frame's y axis, rotated by theta_1 (round-off only)
    theta = run.theta[:, 0]
    normal = np.column_stack([-np.sin(theta), np.cos(theta)])
    w1 = np.sum(run.tip_xy[:, 0] * normal, axis=1)
    drawn = _line(fig.axes[5], "w_i(l_i), link 1").get_ydata()
    np.testing.assert_allclose(drawn, 1e3 * w1, atol=1e-9)
    assert drawn.min() < -1.0 < 1.0 < drawn.max()   # signed: it swings both ways (mm)


def test_snapshots_spread_over_the_motion(quintic_run, damaren):
    run = quintic_run
    end = motion_span(run)
    assert end == pytest.approx(0.9)   # the 0.4 s move + SETTLE_MIN_S, not the 1.5 s run
    ax = Figure().subplots()
    assert plot_snapshots(run, shape_of(damaren), ax=ax, count=5) is ax.figure
    times = [float(t.get_text().split()[2]) for t in ax.get_legend().get_texts()[:-1]]
    assert times[0] == 0.0 and times[-1] == pytest.approx(end, abs=0.01) and len(times) == 5
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x [m]", "y [m]")


def test_mode_shape_and_bode_figures(damaren):
    r = fl.modes(damaren, (0.0, np.pi / 2))
    mine = Figure()
    assert fl.plot_mode_shapes(r, count=4, fig=mine) is mine
    assert [ax.get_xlabel() for ax in mine.axes] == ["x [m]"] * 4
    bode = fl.bode(fl.transfer_matrix(damaren, (0.0, np.pi / 2), 0.96), points=50)
    fig = fl.plot_bode(bode, fig=Figure())
    assert [ax.get_ylabel() for ax in fig.axes] == ["magnitude [dB]", "phase [deg]"]
    assert fig.axes[1].get_xlabel() == "frequency [Hz]"


def test_demo_gif_is_written_in_seconds(tmp_path, damaren):
    """The demo's run (cycloidal to (90, 90) deg, T = 5 s, 10 s at 4 ms): its GIF took 43 s
    before issue 15; now at most MAX_FRAMES frames blitted over axes drawn once (3.5 s measured
    on a loaded 2-core machine). 10 s is the bound asked for."""
    from PIL import Image

    plan = plan_run(damaren, profile="cycloidal", to=np.radians([90.0, 90.0]), duration=5.0,
                    t_end=10.0, controller="mu-tip", mu=0.96, dt_out=0.004)
    run = simulate(damaren, plan.trajectory, plan.controller, prescribed=plan.prescribed,
                   **plan.settings)
    path = str(tmp_path / "run.gif")
    started = time.perf_counter()
    animate_run(run, shape_of(damaren), path)
    elapsed = time.perf_counter() - started
    print(f"demo GIF written in {elapsed:.2f} s")
    assert elapsed < 10.0
    with Image.open(path) as gif:
        assert 20 <= gif.n_frames <= MAX_FRAMES and gif.size == (300, 300)
