"""Damaren's J_alpha sweeps (Figs. 2-3) on the bundled spatial arm, spatial_waist.

    .venv/bin/python examples/spatial_jalpha_figures.py OUT_DIR [--points N]

Writes into OUT_DIR:

- spatial_jalpha_elbow.png   J_alpha vs the elbow angle (waist 0.3 rad, shoulder 0.5 rad), the
                             planar twin's modes (shoulder and elbow in their plane, planar engine)
                             drawn over them as dots
- spatial_jalpha_waist.png   J_alpha vs the waist angle (shoulder 0.5, elbow 1.0 rad): constant
- spatial_jalpha_mass.png    J_alpha vs m_t/m_l on every link (Fig. 2 on the spatial arm; elbow 1.0 rad)

J_alpha on the 3-D tip position (docs/spatial.md section 11), the first six modes; modes the
joints do not move (J_alpha = inf) are left out. Every figure is written atomically.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace

import numpy as np

from flexarm import linear as fl
from flexarm.arm.examples import load_example
from flexarm.arm.spec import ArmSpec
from flexarm.sim.plot import save_figure
from flexarm.studies.reproduce_damaren import jalpha_figure

MODES_DRAWN = 6


def planar_twin(spec: ArmSpec) -> ArmSpec:
    """The shoulder and elbow links in their plane (the waist column fixed)."""
    return ArmSpec(links=tuple(replace(link, spatial=None) for link in spec.links[1:]), name="planar twin")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir")
    parser.add_argument("--points", type=int, default=361, help="points per sweep (default 361)")
    args = parser.parse_args(argv)
    os.makedirs(args.out_dir, exist_ok=True)
    spec = load_example("spatial_waist")

    def draw(sweep, x, xlabel, title, name, logx=False, extra=None):
        fig = jalpha_figure(sweep, x, xlabel, title, logx, count=MODES_DRAWN)
        if extra is not None:
            extra(fig.axes[0])
        fig.axes[0].legend(fontsize=7, ncol=2)
        save_figure(fig, os.path.join(args.out_dir, name), option="OUT_DIR")

    elbow = np.linspace(-175.0, 175.0, args.points)
    sweep = fl.jalpha_sweep(spec, "theta3", np.radians(elbow), theta=(0.3, 0.5, 0.0))
    twin = fl.jalpha_sweep(planar_twin(spec), "theta2", np.radians(elbow), theta=(0.5, 0.0))
    every = max(1, args.points // 40)

    def dots(ax):
        for a in range(twin.j_alpha.shape[1]):
            ax.plot(elbow[::every], twin.j_alpha[::every, a], "k.", ms=3, label="planar twin" if a == 0 else None)

    draw(sweep, elbow, "elbow angle theta3 [deg]", "spatial_waist: J_alpha vs the elbow (waist 0.3, shoulder 0.5 rad)",
         "spatial_jalpha_elbow.png", extra=dots)
    print(f"elbow: {args.points} points in {sweep.elapsed_s:.2f} s")

    waist = np.linspace(0.0, 360.0, args.points)
    sweep = fl.jalpha_sweep(spec, "theta1", np.radians(waist), theta=(0.0, 0.5, 1.0))
    draw(sweep, waist, "waist angle theta1 [deg]", "spatial_waist: J_alpha vs the waist (shoulder 0.5, elbow 1.0 rad)",
         "spatial_jalpha_waist.png")
    finite = np.isfinite(sweep.j_alpha[0])
    spread = np.abs(sweep.j_alpha[:, finite] / sweep.j_alpha[0, finite] - 1).max()
    print(f"waist: largest relative change of a finite J_alpha over the turn {spread:.1e}")

    ratios = np.geomspace(0.1, 1e3, args.points)
    sweep = fl.jalpha_sweep(spec, "mass_ratio", ratios, theta=(0.0, 0.5, 1.0))
    draw(sweep, ratios, "m_t / m_l (every link)", "spatial_waist: J_alpha vs tip mass (shoulder 0.5, elbow 1.0 rad)",
         "spatial_jalpha_mass.png", logx=True)
    print("mass ratio: J_alpha at m_t/m_l = 0.1, 10, 1000: "
          + "; ".join(np.array2string(sweep.j_alpha[k, :4], precision=3) for k in (0, args.points // 2, -1)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
