"""CPU time of the spatial closed loop (docs/spatial.md section 10): one right-hand-side call of
``spatial_rhs`` on spatial_waist (3 joints, 8 elastic coordinates, geared rotors) under joint PD,
under mu-tip on the 3-D position and on the 6-D pose, with no controller and with every joint
prescribed, measured through the compiled finite-difference Jacobian (2 nq calls of the
right-hand side each), and the 5 s run of issue 18's criterion (default joint PD, 45 deg
quintic of every joint in 5 s): wall and CPU seconds, steps, largest link deflection.

CPU seconds (time.process_time), the minimum of several repeats. Run:
``python benchmarks/bench_spatial_simulate.py``.
"""

from __future__ import annotations

import time

import numpy as np

from flexarm.arm.examples import load_example
from flexarm.control.plan import plan_run
from flexarm.engine.spatial_model import build_spatial_model
from flexarm.sim.simulate import simulate
from flexarm.sim.spatial_loop import spatial_loop_args, spatial_rhs_jacobian
from flexarm.sim.summary import link_deflection_ratios


def rhs_cpu_s(model, plan, repeats: int = 5, jacobians: int = 20) -> float:
    """CPU seconds per right-hand-side call at the plan's initial state, mid-move (t = 0.25 s)."""
    args = spatial_loop_args(model, plan.controller, plan.trajectory, plan.prescribed)
    x = np.concatenate([plan.settings["q0"], np.full(model.nq, 0.1), [0.0, 0.0]])
    f0, jac = np.zeros(x.size), np.zeros((x.size, x.size))
    spatial_rhs_jacobian(0.25, x, args, f0, jac)
    best = np.inf
    for _ in range(repeats):
        started = time.process_time()
        for _ in range(jacobians):
            spatial_rhs_jacobian(0.25, x, args, f0, jac)
        best = min(best, (time.process_time() - started) / (jacobians * (x.size - 2)))
    return best


def main() -> None:
    model = build_spatial_model(load_example("spatial_waist"))
    target = np.radians([45.0, 45.0, 45.0])
    cases = (("joint-pd", {}), ("mu-tip", {}), ("mu-tip", {"task": "pose"}), ("none", {}),
             ("none", {"prescribe": True}))
    for controller, options in cases:
        plan = plan_run(model, to=target, duration=0.5, t_end=0.5, controller=controller,
                        **options)
        print(f"spatial_rhs, {controller} {options or ''}: "
              f"{1e6 * rhs_cpu_s(model, plan, repeats=9):.1f} us CPU per call")
    plan = plan_run(model, to=target, duration=5.0, t_end=5.0, controller="joint-pd",
                    dt_out=0.01)
    result = simulate(model, plan.trajectory, plan.controller, **plan.settings)
    print(f"5 s run ({result.status}): wall {result.meta['wall_s']:.1f} s, CPU "
          f"{result.meta['cpu_s']:.1f} s, compile {result.meta['jit_s']:.1f} s, "
          f"{result.meta['steps']} steps, methods {result.meta['method_changes']}, "
          f"largest link deflection {100 * max(link_deflection_ratios(model, result)):.2f} % "
          f"of the length, energy audit max {result.audit().max_percent:.2g} %")


if __name__ == "__main__":
    main()
