"""Figures of docs/spatial.md section 10 on the bundled spatial_waist (gravity on):

- ``docs/figures/spatial-shaper.png``: the tips' vibration about their rest (deflected less
  rigid tip less the static sag at the target) after a 0.5 s quintic to (45, 30, -30) deg under
  the rigid feedforward alone, unshaped and with ZV / ZVD shapers on the first free mode at the
  target (from the spatial linearisation);
- ``docs/figures/spatial-pose-mu-tip.png``: the end effector's distance from its final rest
  and its rotation from its final frame (the settling; the rest sits off the target's rigid tip
  by the sag, about 20 mm and 1.8 deg, printed) under mu-tip on the 6-D pose (default mu, 0 here) and, with
  mu = 0.1, on the pose and on the 3-D position (2 % modal damping, default gains, 1 s quintic);
- ``docs/figures/spatial-snapshots.png``: ``flexarm simulate --snapshots`` of the pose run.

Run: ``python benchmarks/spatial_run_figures.py [--pose-only]`` (a few minutes on a fresh install: it
compiles the spatial closed loop).
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from flexarm.arm.examples import load_example
from flexarm.control.plan import plan_run
from flexarm.engine.spatial_dynamics import make_spatial_data, spatial_tip_pose
from flexarm.engine.spatial_model import build_spatial_model
from flexarm.sim.plot import _pyplot, save_figure
from flexarm.sim.simulate import simulate
from flexarm.sim.spatial_plot import plot_spatial_snapshots
from flexarm.sim.summary import residual_deflection

FIGURES = Path(__file__).resolve().parents[1] / "docs" / "figures"
TARGET = np.radians([45.0, 30.0, -30.0])


def shaper_figure(model) -> None:
    fig, ax = _pyplot().subplots(figsize=(7, 4))
    for shaper in (None, "zv", "zvd"):
        plan = plan_run(model, to=TARGET, duration=0.5, t_end=1.5, controller="feedforward",
                        shaper=shaper, dt_out=2e-3)
        run = simulate(model, plan.trajectory, plan.controller, **plan.settings)
        vibration = np.linalg.norm(run.tip_xy - run.tip_rigid_xy - plan.rest, axis=2).max(axis=1)
        residual = residual_deflection(run, plan.rest)
        print(f"shaper {shaper}: residual vibration {1e3 * residual:.3f} mm, move ends at "
              f"{run.meta['move_end_s']:.3f} s, {run.meta['steps']} steps")
        ax.semilogy(run.t, np.maximum(vibration, 1e-7), lw=1.2,
                    label=f"{shaper or 'unshaped'}: {1e3 * residual:.2f} mm after the move")
    ax.set(xlabel="t [s]", ylabel="largest tip vibration about rest [m]",
           title="spatial_waist, rigid feedforward, 0.5 s quintic (shapers on the 6.32 Hz mode)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, str(FIGURES / "spatial-shaper.png"))


def _rotation_angle(R, R_d) -> np.ndarray:
    return np.arccos(np.clip((np.trace(R @ R_d.T) - 1.0) / 2.0, -1.0, 1.0))


def pose_figure(model) -> None:
    data = make_spatial_data(model)
    target_q = np.concatenate([TARGET, np.zeros(model.nq - 3)])
    target_point, target_frame = spatial_tip_pose(model, data, target_q)
    fig, (top, bottom) = _pyplot().subplots(2, 1, figsize=(7, 6), sharex=True)
    for task, mu in (("pose", None), ("pose", 0.1), ("position", 0.1)):
        plan = plan_run(model, to=TARGET, duration=1.0, t_end=5.0, controller="mu-tip",
                        task=task, mu=mu, dt_out=0.01)
        run = simulate(model, plan.trajectory, plan.controller, **plan.settings)
        frames = [spatial_tip_pose(model, data, q)[1] for q in run.q]
        angle = np.array([_rotation_angle(R, frames[-1]) for R in frames])
        distance = np.linalg.norm(run.tip_xy[:, -1] - run.tip_xy[-1, -1], axis=1)
        print(f"mu-tip {task}: mu {plan.controller.mu:g}, rest "
              f"{1e3 * np.linalg.norm(run.tip_xy[-1, -1] - target_point):.3f} mm and "
              f"{np.degrees(_rotation_angle(frames[-1], target_frame)):.4f} deg from the target, "
              f"{run.meta['steps']} steps, audit {run.audit().max_percent:.2g} %")
        label = f"{task}, mu = {plan.controller.mu:g}" + (" (default)" if mu is None else "")
        top.semilogy(run.t[:-1], distance[:-1], label=label)
        bottom.semilogy(run.t[:-1], np.degrees(angle[:-1]), label=label)
        if mu is None:
            plot_spatial_snapshots(model, run, str(FIGURES / "spatial-snapshots.png"),
                                   title="spatial_waist, pose mu-tip, 1 s quintic")
    top.set(ylabel="end effector to its rest [m]",
            title="spatial_waist (2 % damping, gravity), mu-tip, 1 s quintic to (45, 30, -30) deg")
    bottom.set(xlabel="t [s]", ylabel="tip rotation from its rest [deg]")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    save_figure(fig, str(FIGURES / "spatial-pose-mu-tip.png"))


def main() -> None:
    spec = load_example("spatial_waist")
    if "--pose-only" not in sys.argv:
        shaper_figure(build_spatial_model(spec))
    damped = tuple(replace(link, damping_ratio=0.02) if link.modes else link for link in spec.links)
    pose_figure(build_spatial_model(replace(spec, links=damped)))


if __name__ == "__main__":
    main()
