"""Benchmark of a closed-loop run (prints medians; not a test).

    .venv/bin/python benchmarks/bench_control.py [--quick]

A 10 s run of the Damaren (1998) Table 1 arm (two links, two clamped-free modes each, motors,
complete motor model, geometric stiffening) under rigid inverse dynamics + mu-tip PD (eq. 39,
mu = 0.96, Damaren's gains in the task-space reading) along the section 5 manoeuvre (0 -> 90, 90
deg in 5 s, cycloidal). Reported per integrator (dopri5, radau) and tolerance: wall time of
``simulate`` (median of 5; the first call, which loads or compiles the Numba code, is timed
separately), the integration alone (``result.meta['wall_s']``), times faster than real time,
accepted + rejected steps and the end-effector error against a tight run (benchmarks/_timing.py). Then
the closed loop's linearised poles at the target: the fastest one bounds the explicit
Dormand-Prince step (stability interval about 3.3 / |lambda| on the negative real axis), i.e. a
floor on the step count whatever the tolerance. Target of issue #6: 1000 x real time.
"""

from __future__ import annotations

import sys

import numpy as np

from flexarm.control import make_controller
from flexarm.arm.examples import load_example
from flexarm.engine.model import build_model
from flexarm.sim.closed_loop import arm_rhs
from flexarm.sim.simulate import loop_args
from flexarm.sim.trajectory import JointTrajectory

from _timing import HEADER, print_rows

T_END = 10.0
DP5_REAL_STABILITY = 3.3  # |h lambda| limit of DP5 on the negative real axis (approx. 3.31)
DP5_IMAG_STABILITY = 3.0  # rough |h omega| limit near the imaginary axis, for lightly damped poles


def setup():
    model = build_model(load_example("damaren1998"))
    theta_d = np.array([np.pi / 2, np.pi / 2])
    trajectory = JointTrajectory("cycloidal", np.zeros(2), theta_d, 5.0)
    controller = make_controller(model, trajectory, "mu-tip", mu=0.96)
    return model, trajectory, controller


def closed_loop_poles(model, trajectory, controller, t: float = T_END) -> np.ndarray:
    """Eigenvalues of the closed loop's Jacobian d(q', v')/d(q, v) at the target, at rest
    (central differences of the compiled right-hand side)."""
    args = loop_args(model, controller, trajectory)
    nq = model.nq
    x0 = np.zeros(2 * nq + 2)
    x0[: model.n_links] = trajectory.theta1
    A = np.zeros((2 * nq, 2 * nq))
    fp, fm = np.zeros_like(x0), np.zeros_like(x0)
    for i in range(2 * nq):
        h = 1e-7 * max(1.0, abs(x0[i]))
        xp, xm = x0.copy(), x0.copy()
        xp[i] += h
        xm[i] -= h
        arm_rhs(t, xp, args, fp)
        arm_rhs(t, xm, args, fm)
        A[:, i] = (fp[: 2 * nq] - fm[: 2 * nq]) / (2 * h)
    poles = np.linalg.eigvals(A)
    return poles[np.argsort(-np.abs(poles))]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    quick = "--quick" in argv
    model, trajectory, controller = setup()
    print(f"{model!r}\n10 s mu-tip run (mu = 0.96, task-space gains), Damaren section 5 manoeuvre")
    tolerances = (1e-9, 1e-6, 1e-4) if quick else (1e-9, 1e-7, 1e-6, 1e-5, 1e-4)
    cases = [(method, rtol) for method in ("dopri5", "radau") for rtol in tolerances]
    print(HEADER)
    first = print_rows(model, trajectory, controller, T_END, cases, 3 if quick else 5)
    print(f"first call (Numba cache load + run): {first:.3f} s")
    poles = closed_loop_poles(model, trajectory, controller)
    print("closed-loop poles at the target (rad/s), fastest first: "
          + ", ".join(f"{p.real:.1f}{p.imag:+.1f}j" for p in poles[:6]))
    real = poles[np.abs(poles.imag) < 1e-6 * np.abs(poles)]
    fastest_real = float(np.max(np.abs(real))) if real.size else 0.0
    fastest_osc = float(np.max(np.abs(poles[np.abs(poles.imag) >= 1e-6 * np.abs(poles)]), initial=0.0))
    h_real = DP5_REAL_STABILITY / fastest_real if fastest_real else np.inf
    h_osc = DP5_IMAG_STABILITY / fastest_osc if fastest_osc else np.inf
    h = min(h_real, h_osc)
    print(f"fastest real pole {fastest_real:.1f} rad/s -> DP5 step <= {h_real * 1e3:.2f} ms; fastest "
          f"oscillatory |lambda| {fastest_osc:.1f} rad/s -> <= {h_osc * 1e3:.2f} ms; floor ~{T_END / h:.0f} "
          f"steps for {T_END:g} s (the joint damping K_d acting on the small local inertia at each "
          "joint is the fast real pole)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
