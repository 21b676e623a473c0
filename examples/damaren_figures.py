"""Redraw Damaren (1998) Figs. 2-6 with flexarm.linear.

    .venv/bin/python examples/damaren_figures.py OUT_DIR [--points N] [--modes M]

Writes into OUT_DIR (which must exist or is created):

- fig2_jalpha_vs_mass_ratio.png   J_alpha vs m_t/m_l (J_t = J_r = 0, theta2 = 90 deg)
- fig3_jalpha_vs_theta2.png       J_alpha vs theta2 (m_t/m_l = 10)
- fig4_jalpha_vs_tip_inertia.png  J_alpha vs J_t/(m_t l^2) (m_t/m_l = 10, theta2 = 90 deg)
- fig5_jalpha_vs_rotor_inertia.png J_alpha vs J_r/(m_t l^2) (m_t/m_l = 10, theta2 = 90 deg)
- fig6_mode_shapes.png            unconstrained mode shapes, 10 clamped-free modes per link

The arm is Damaren's §5 arm (identical links, l = 0.5 m, m_l = 0.1 kg, EI = 1 N m^2) with
``--modes`` (default 2) exact clamped-free mode shapes per link, as in the paper. The axis ranges
of the printed figures are not legible in the source; the ranges used here are stated on each
plot. Every figure is written atomically (temporary file + os.replace).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from flexarm import linear as fl
from flexarm.engine.model import build_model
from flexarm.sim.plot import save_figure
from flexarm.studies.reproduce_damaren import jalpha_figure


def _sweep_plot(x, sweep, xlabel, title, path, logx=True):
    save_figure(jalpha_figure(sweep, x, xlabel, title, logx), path, option="OUT_DIR")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir")
    parser.add_argument("--points", type=int, default=2000, help="points per sweep (default 2000)")
    parser.add_argument("--modes", type=int, default=2, help="clamped-free modes per link (default 2)")
    args = parser.parse_args(argv)
    os.makedirs(args.out_dir, exist_ok=True)
    n = args.points
    arm = fl.damaren_arm(10.0, modes=args.modes)
    out = lambda name: os.path.join(args.out_dir, name)  # noqa: E731

    ratios = np.geomspace(0.1, 1e3, n)
    s2 = fl.jalpha_sweep(arm, "mass_ratio", ratios)
    _sweep_plot(ratios, s2, "m_t / m_l", "Fig. 2: J_alpha vs m_t/m_l (J_t = J_r = 0, theta2 = 90 deg)",
                out("fig2_jalpha_vs_mass_ratio.png"))
    th = np.linspace(1.0, 179.0, n)
    s3 = fl.jalpha_sweep(arm, "theta2", np.radians(th))
    _sweep_plot(th, s3, "theta2 [deg]", "Fig. 3: J_alpha vs theta2 (m_t/m_l = 10)",
                out("fig3_jalpha_vs_theta2.png"), logx=False)
    jt = np.geomspace(1e-4, 1.0, n)
    s4 = fl.jalpha_sweep(arm, "tip_inertia_ratio", jt)
    _sweep_plot(jt, s4, "J_t / (m_t l^2)", "Fig. 4: J_alpha vs J_t/(m_t l^2) (m_t/m_l = 10)",
                out("fig4_jalpha_vs_tip_inertia.png"))
    s5 = fl.jalpha_sweep(arm, "rotor_inertia_ratio", jt)
    _sweep_plot(jt, s5, "J_r / (m_t l^2)", "Fig. 5: J_alpha vs J_r/(m_t l^2) (m_t/m_l = 10)",
                out("fig5_jalpha_vs_rotor_inertia.png"))
    r = fl.modes(build_model(fl.damaren_arm(10.0, modes=10)), (0.0, np.pi / 2), n_points=61)
    fl.plot_mode_shapes(r, out("fig6_mode_shapes.png"), count=4,
                        title="Fig. 6: unconstrained mode shapes (m_t/m_l = 10, J_t = J_r = 0, theta2 = 90 deg)")

    k10 = int(np.argmin(np.abs(ratios - 10.0)))
    print(f"Fig. 2: J_alpha at m_t/m_l = {ratios[k10]:.3g}: {np.round(s2.j_alpha[k10], 5).tolist()}; "
          f"max over m_t/m_l >= 10: {s2.j_alpha[ratios >= 10].max():.4g}")
    print(f"Fig. 3: max J_alpha over theta2 in [1, 179] deg: {s3.j_alpha.max():.4g}")
    kmin = np.argmin(s4.j_alpha, axis=0)
    print("Fig. 4: minima of J_alpha at J_t/(m_t l^2) = " + ", ".join(f"{jt[k]:.4g}" for k in kmin))
    print(f"Fig. 5: J_alpha at J_r/(m_t l^2) = 1: {np.round(s5.j_alpha[-1], 4).tolist()}")
    print(f"Fig. 6: frequencies {np.round(r.frequencies_hz[:4], 3).tolist()} Hz, "
          f"J_alpha {np.round(r.j_alpha[:4], 4).tolist()}")
    print(f"sweeps: {sum(s.elapsed_s for s in (s2, s3, s4, s5)):.3f} s for 4 x {n} points; written to {args.out_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
