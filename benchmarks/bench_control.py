"""Benchmark of a closed-loop run (prints medians; not a test).

    .venv/bin/python benchmarks/bench_control.py [--quick]

A 10 s run of the Damaren (1998) Table 1 arm (two links, two clamped-free modes each, motors,
complete motor model, geometric stiffening) under rigid inverse dynamics + mu-tip PD (eq. 39,
mu = 0.96, Damaren's gains in the task-space reading) along the section 5 manoeuvre (0 -> 90, 90
deg in 5 s, cycloidal). Reported per tolerance: wall time of ``simulate`` (median of 5; the
first call, which loads or compiles the Numba code, is timed separately), the integration alone
(``result.meta['wall_s']``), times faster than real time, and accepted + rejected steps. Then
the closed loop's linearised poles at the target: the fastest one bounds the explicit
Dormand-Prince step (stability interval about 3.3 / |lambda| on the negative real axis), i.e. a
floor on the step count whatever the tolerance. Target of issue #6: 1000 x real time.
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

from flexarm.control import make_controller
from flexarm.examples import load_example
from flexarm.model import build_model
from flexarm.simulate import _rhs_args, arm_rhs, simulate
from flexarm.trajectory import JointTrajectory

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
    args = _rhs_args(model, controller, trajectory, None)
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
    repeats = 3 if quick else 5
    model, trajectory, controller = setup()
    print(f"{model!r}\n10 s mu-tip run (mu = 0.96, task-space gains), Damaren section 5 manoeuvre")
    started = time.perf_counter()
    first = simulate(model, trajectory, controller, t_end=T_END, dt_out=0.01)
    first_wall = time.perf_counter() - started
    print(f"first call (Numba load/compile + run): {first_wall:.3f} s   [{first.status}]")
    tolerances = (1e-9, 1e-6) if quick else (1e-9, 1e-7, 1e-6, 1e-5, 1e-4)
    print(f"{'rtol':>7} {'atol':>7} {'steps':>7} {'simulate s':>11} {'x real':>8} {'integrate s':>12} "
          f"{'x real':>8} {'us/step':>8}")
    for rtol in tolerances:
        atol = rtol * 1e-3
        walls, integ, steps = [], [], 0
        for _ in range(repeats):
            t0 = time.perf_counter()
            r = simulate(model, trajectory, controller, t_end=T_END, dt_out=0.01, rtol=rtol, atol=atol)
            walls.append(time.perf_counter() - t0)
            integ.append(r.meta["wall_s"])
            steps = r.meta["steps"]
        w, wi = statistics.median(walls), statistics.median(integ)
        print(f"{rtol:7.0e} {atol:7.0e} {steps:7d} {w:11.4f} {T_END / w:8.0f} {wi:12.4f} {T_END / wi:8.0f} "
              f"{1e6 * wi / steps:8.2f}")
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
