"""The default integrator settings against tight runs (prints; not a test; docs/simulation.md).

For every bundled arm, a manoeuvre under the command line's default controller (joint PD) and,
on Damaren's arm, the L-shape manoeuvre (cycloidal to 90, 90 deg in 5 s, 10 s simulated) under
joint PD and mu-tip: the largest end-effector error over the run (rows every 1 ms) of method
'auto', 'dopri5' and 'radau' at a few rtol with the default atol (rtol x each state entry's
size), against a tight Dormand-Prince run (rtol 1e-11, atol 1e-13). The reference's own error
is bounded by its distance to a tight Radau run (printed). Steps, and the solver's CPU time
(min of the repeats; ``meta['cpu_s']``: the integration alone, compilation excluded).

Run: .venv/bin/python benchmarks/bench_defaults.py [--quick]
"""

import sys

import numpy as np

from flexarm.arm.examples import list_examples, load_example
from flexarm.control.plan import plan_run
from flexarm.engine.model import build_model
from flexarm.engine.spatial_model import build_spatial_model
from flexarm.sim.simulate import DEFAULT_RTOL, simulate

RTOLS = (1e-5, 3e-6, 1e-6, 1e-7)
TIGHT = dict(rtol=1e-11, atol=1e-13)


def cases():
    """(label, model, plan) per case: Damaren's L shape under both feedbacks, then each bundled
    arm (planar or spatial) moving every joint by 0.5 rad (0.2 m for a slide) in 1 s, 2 s
    simulated."""
    damaren = build_model(load_example("damaren1998"))
    for kind in ("joint-pd", "mu-tip"):
        yield (f"damaren1998 L shape, {kind}", damaren,
               plan_run(damaren, profile="cycloidal", to=np.radians([90.0, 90.0]), duration=5.0,
                        t_end=10.0, controller=kind))
    for name in list_examples():
        spec = load_example(name)
        model = build_spatial_model(spec) if spec.space == "spatial" else build_model(spec)
        start = np.asarray(model.spec.initial_theta or np.zeros(model.n_links), float)
        step = np.array([0.2 if kind == "prismatic" else 0.5 for kind in model.joint_kinds])
        yield (f"{name}, joint-pd 1 s", model,
               plan_run(model, start=start, to=start + step, duration=1.0, t_end=2.0))


def end_effector(run) -> np.ndarray:
    return run.tip_xy[:, -1]


def solver_cpu(model, plan, repeats: int, **options):
    """The run and its smallest solver CPU time over ``repeats``."""
    settings = dict(plan.settings, **options)
    runs = [simulate(model, plan.trajectory, plan.controller, prescribed=plan.prescribed,
                     **settings) for _ in range(repeats)]
    return runs[0], min(run.meta["cpu_s"] for run in runs)


def report(label, model, plan, repeats: int) -> float:
    """Print the case's rows; returns the default settings' error (m)."""
    reference, _ = solver_cpu(model, plan, 1, method="dopri5", **TIGHT)
    check, _ = solver_cpu(model, plan, 1, method="radau", **TIGHT)
    floor = np.abs(end_effector(check) - end_effector(reference)).max()
    t_end = reference.t[-1]
    print(f"\n{label} ({t_end:g} s; reference DP5 {reference.meta['steps']} steps, "
          f"tight Radau within {floor:.1e} m)")
    print(f"{'method':>7} {'rtol':>7} {'steps':>7} {'solver CPU ms':>14} {'x real':>7} "
          f"{'tip err m':>10}  method changes")
    default_error = np.nan
    for method in ("auto", "dopri5", "radau"):
        for rtol in RTOLS:
            run, cpu = solver_cpu(model, plan, repeats, method=method, rtol=rtol, atol=None)
            error = np.abs(end_effector(run) - end_effector(reference)).max()
            changes = " ".join(f"{m}@{t:.3g}" for t, m in run.meta["method_changes"])
            mark = " <- default" if method == "auto" and rtol == DEFAULT_RTOL else ""
            print(f"{method:>7} {rtol:7.0e} {run.meta['steps']:7d} {1e3 * cpu:14.1f} "
                  f"{t_end / cpu:7.0f} {error:10.1e}  {changes}{mark}")
            if mark:
                default_error = error
    return default_error


if __name__ == "__main__":
    repeats = 1 if "--quick" in sys.argv else 3
    worst = max(report(label, model, plan, repeats) for label, model, plan in cases())
    print(f"\nlargest end-effector error of the defaults (auto, rtol {DEFAULT_RTOL:g}): "
          f"{worst:.1e} m (target 1e-5 m)")
