"""Simulation speed and accuracy figures (prints; not a test).

1. Damaren's L-shape manoeuvre (Table 1 arm, cycloidal, T = 5 s, 10 s simulated, two modes
   per link) under joint PD: for the explicit (dopri5) and the implicit (radau) integrator at a
   few tolerances and two PD gain levels, wall time (median of 5, JIT excluded and reported
   apart), times faster than real time, steps and the end-effector error (benchmarks/_timing.py).
2. Bascetta et al.'s PP and ST manoeuvres on the prototype: RMS energy-balance error beside
   their Table 3.

Run: .venv/bin/python benchmarks/bench_simulate.py [--quick]
"""

import statistics
import sys
import time

import numpy as np

from flexarm.control import joint_inertia
from flexarm.arm.examples import load_example
from flexarm.engine.model import build_model
from flexarm.sim.simulate import Controller, simulate
from flexarm.sim.trajectory import JointTrajectory

from _timing import HEADER, print_rows


def timed(model, trajectory, controller, repeats=5, **options):
    started = time.perf_counter()
    first = simulate(model, trajectory, controller, **options)
    first_call = time.perf_counter() - started
    walls = [first.meta["wall_s"]]
    for _ in range(repeats - 1):
        walls.append(simulate(model, trajectory, controller, **options).meta["wall_s"])
    return first, statistics.median(walls), first_call


def damaren_l_shape(repeats: int):
    model = build_model(load_example("damaren1998"))
    target = np.radians([90.0, 90.0])
    trajectory = JointTrajectory("cycloidal", np.zeros(2), target, 5.0)
    inertia = joint_inertia(model, target)
    print("Damaren L-shape, 10 s simulated, joint PD Kp = w^2 M_thth(theta_d), Kd = 2 zeta w M_thth")
    cases = [(method, rtol) for method in ("dopri5", "radau") for rtol in (1e-9, 1e-6, 1e-5, 1e-4)]
    for label, omega, zeta in (("Damaren (4, 8 rad/s)", 4.0, 1.0), ("2 Hz, zeta 0.7", 4 * np.pi, 0.7)):
        controller = Controller("joint-pd", Kp=omega ** 2 * inertia, Kd=2 * zeta * omega * inertia)
        print(f"gains {label}\n{HEADER}")
        first = print_rows(model, trajectory, controller, 10.0, cases, repeats)
        print(f"  first call (Numba cache load + run): {first:.2f} s")
    print("  (the collocated PD acting on a light rotor gives the closed loop fast real poles, "
          "~Kd / J_fast, -6900 and -1700 /s at Damaren's gains: they set DP5's stable step, "
          "whatever the tolerance; L-stable Radau steps over them)")


def bascetta_audit():
    print("\nBascetta et al. Table 3, RMS % energy-balance error (25000 points; PD at 2 Hz)")
    print(f"{'manoeuvre':>10} {'motor model':>12} {'flexarm':>10} {'paper':>10} {'steps':>7} {'wall ms':>8}")
    paper = {("quintic", "complete"): 2.53e-4, ("step", "complete"): 2.46e-3,
             ("quintic", "approximate"): 0.1415, ("step", "approximate"): 0.1162}
    spec = load_example("bascetta_prototype")
    target = np.radians([90.0, 90.0])
    for motor_model in ("complete", "approximate"):
        model = build_model(spec, motor_model=motor_model)
        inertia = joint_inertia(model, target)
        omega = 4 * np.pi
        controller = Controller("joint-pd", Kp=omega ** 2 * inertia, Kd=1.4 * omega * inertia)
        for profile in ("quintic", "step"):
            trajectory = JointTrajectory(profile, np.zeros(2), target, 1.0)
            run, wall, _ = timed(model, trajectory, controller, repeats=3, t_end=2.0,
                                 dt_out=2.0 / 25000)
            print(f"{profile:>10} {motor_model:>12} {run.audit().rms_percent:10.2e} "
                  f"{paper[profile, motor_model]:10.2e} {run.meta['steps']:7d} {1e3 * wall:8.1f}")
    print("  (the paper's approximate-model error measures the approximate model against the "
          "complete energy; flexarm's audits each model against its own energy, hence ~1e-13)")


if __name__ == "__main__":
    damaren_l_shape(repeats=3 if "--quick" in sys.argv else 5)
    bascetta_audit()
