"""The figures of docs/large-deflection.md: the segmented cantilever's sag against the exact
elastica at 35 % deflection, and Damaren's plain joint-PD manoeuvre for 1, 2, 4, 8 segments.

    .venv/bin/python benchmarks/large_deflection_figures.py [--out docs/figures]
"""

from __future__ import annotations

import argparse
import os
from dataclasses import replace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flexarm.arm.examples import load_example  # noqa: E402
from flexarm.arm.spec import ArmSpec, Link, TipBody  # noqa: E402
from flexarm.control.plan import plan_run  # noqa: E402
from flexarm.engine.kinematics import point_position  # noqa: E402
from flexarm.engine.model import build_model  # noqa: E402
from flexarm.linear import static_equilibrium  # noqa: E402
from flexarm.link.statics import elastica_deflection  # noqa: E402
from flexarm.sim.plot import save_figure  # noqa: E402
from flexarm.sim.simulate import simulate  # noqa: E402

G = 9.81
LOADS = {"tip load": (1.2044, 0.0), "own weight": (0.0, 3.1120)}   # 35 % tip deflection each
SEGMENTS = (1, 2, 4, 8, 16)


def cantilever(n: int, tip_load: float, weight: float) -> ArmSpec:
    link = Link(length=1.0, EI=1.0, mass=weight / G if weight else 1e-9, modes=3, segments=n,
                tip=TipBody(tip_load / G) if tip_load else None)
    return ArmSpec(links=(link,), gravity=(0.0, -G))


def statics_figure(path: str) -> None:
    fig, (shapes, errors) = plt.subplots(1, 2, figsize=(10, 4))
    for (label, (P, q)), marker in zip(LOADS.items(), "os"):
        exact = elastica_deflection(1.0, 1.0, P=P, q=q, samples=201)
        err = []
        for n in SEGMENTS:
            model = build_model(cantilever(n, P, q))
            qe = static_equilibrium(model, [0.0])
            curve = point_position(model, qe, 0, np.linspace(0.0, 1.0, 201))
            err.append(abs(curve[-1, 1] / exact.tip[1] - 1))
            if label == "tip load" and n in (1, 2, 8):
                shapes.plot(curve[:, 0], curve[:, 1], label=f"{n} segment{'s' * (n > 1)}")
        if label == "tip load":
            shapes.plot(exact.x, exact.y, "k:", lw=2, label="exact elastica")
        errors.loglog(SEGMENTS, err, marker + "-", label=label)
    errors.loglog(SEGMENTS, 0.2 * np.array(SEGMENTS, float) ** -3, "k--", lw=0.8, label="N^-3")
    errors.axhline(1e-3, color="r", lw=0.8, ls=":", label="0.1 %")
    shapes.set(xlabel="x [m]", ylabel="y [m]", aspect="equal",
               title="cantilever, tip load, 35 % deflection")
    errors.set(xlabel="segments N", ylabel="|sag / elastica - 1|", title="sag error at 35 %")
    shapes.legend(fontsize=8)
    errors.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def damaren_figure(path: str) -> None:
    fig, (xy, tip) = plt.subplots(1, 2, figsize=(10, 4))
    arm = load_example("damaren1998")
    for n in (1, 2, 4, 8):
        model = build_model(replace(arm, links=tuple(replace(link, segments=n) for link in arm.links)))
        plan = plan_run(model, profile="cycloidal", to=np.radians([90.0, 90.0]), duration=5.0,
                        t_end=10.0, controller="joint-pd", kp=[1000.0, 1000.0], kd=[2.0, 2.0],
                        rigid_feedforward=False, method="radau", rtol=1e-8, atol=1e-11,
                        dt_out=0.01)
        run = simulate(model, plan.trajectory, plan.controller, **plan.settings)
        ee = run.end_effector_xy
        label = f"{n} segment{'s' * (n > 1)}"
        xy.plot(ee[:, 0], ee[:, 1], lw=1, label=label)
        tip.plot(run.t, 1e3 * np.linalg.norm(ee - run.tip_rigid_xy[:, -1], axis=1), lw=1, label=label)
    xy.set(xlabel="x [m]", ylabel="y [m]", aspect="equal",
           title="Damaren arm, plain joint PD: end-effector path")
    tip.set(xlabel="t [s]", ylabel="|end effector - rigid| [mm]", title="elastic end-effector offset")
    xy.legend(fontsize=8)
    tip.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/figures")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    statics_figure(os.path.join(args.out, "large-deflection-statics.png"))
    damaren_figure(os.path.join(args.out, "large-deflection-damaren-pd.png"))


if __name__ == "__main__":
    main()
