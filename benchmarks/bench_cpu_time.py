"""CPU time per call of the compiled kernels and of the closed loop (prints figures; not a test).

    .venv/bin/python benchmarks/bench_cpu_time.py

Wall-clock medians scatter 2-3x on a shared machine; ``time.process_time`` counts only the time
this process ran, so the minimum of 7 repetitions of 20,000 calls is repeatable to a few percent
under load. Run it beside another checkout (``PYTHONPATH=other/src``) to compare two versions.
Damaren 1998 Table 1 arm (2 modes per link, motors, stiffening); the closed loop is the mu-tip
case of Damaren section 5 (cycloidal to the L shape in 5 s).
"""

from __future__ import annotations

import time

import numpy as np

from flexarm import JointTrajectory, build_model, load_example, make_controller, make_data, simulate
from flexarm.engine.forward_dynamics import forward_dynamics_kernel
from flexarm.engine.mass_matrix import mass_matrix_kernel
from flexarm.engine.rnea import rnea_kernel
from flexarm.jit import njit
from flexarm.sim.closed_loop import arm_rhs
from flexarm.sim.simulate import loop_args


@njit
def _fd(a, w, q, v, tau, out, n):
    for k in range(n):
        q[0] = 0.3 + 1e-9 * k
        forward_dynamics_kernel(a[0], a[1], a[2], a[3], w, q, v, tau, out)


@njit
def _mm(a, w, q, M, n):
    for k in range(n):
        q[0] = 0.3 + 1e-9 * k
        mass_matrix_kernel(a[0], a[1], a[2], a[3], w, q, M)


@njit
def _id(a, w, q, v, out, n):
    for k in range(n):
        q[0] = 0.3 + 1e-9 * k
        rnea_kernel(a[0], a[1], a[2], a[3], w, q, v, v, True, out)


@njit
def _rhs(args, x, out, n):
    for k in range(n):
        arm_rhs(1.0 + 1e-9 * k, x, args, out)


def per_call_us(call, n: int = 20000, repeats: int = 7) -> float:
    """Minimum CPU time per call (us) over ``repeats`` runs of ``n`` calls."""
    call(10)
    best = np.inf
    for _ in range(repeats):
        started = time.process_time()
        call(n)
        best = min(best, (time.process_time() - started) / n)
    return best * 1e6


def main() -> None:
    model = build_model(load_example("damaren1998"))
    data, a = make_data(model), model.kernel_args
    q, v = np.full(model.nq, 0.01), np.full(model.nq, 0.1)
    tau, out, M = np.ones(model.n_links), np.zeros(model.nq), np.zeros((model.nq, model.nq))
    move = JointTrajectory("cycloidal", np.zeros(2), np.radians([90, 90]), 5.0)
    controller = make_controller(model, move, "mu-tip", mu=0.96)
    args = loop_args(model, controller, move)
    x = np.concatenate([q, v, [0.0, 0.0]])
    xdot = np.zeros(x.size)
    print("CPU time per call, min of 7 x 20,000 (Damaren Table 1 arm, nq = 6)")
    print(f"  forward dynamics   {per_call_us(lambda n: _fd(a, data.work, q, v, tau, out, n)):7.3f} us")
    print(f"  mass matrix        {per_call_us(lambda n: _mm(a, data.work, q, M, n)):7.3f} us")
    print(f"  inverse dynamics   {per_call_us(lambda n: _id(a, data.work, q, v, out, n)):7.3f} us")
    print(f"  closed loop rhs    {per_call_us(lambda n: _rhs(args, x, xdot, n)):7.3f} us (mu-tip)")
    simulate(model, move, controller, t_end=0.01, rtol=1e-6)
    runs = []
    for _ in range(3):
        started = time.process_time()
        run = simulate(model, move, controller, t_end=10.0, rtol=1e-6)
        runs.append(time.process_time() - started)
    print(f"  10 s mu-tip run    {1e3 * min(runs):7.1f} ms CPU (rtol 1e-6, {run.meta['steps']} steps)")


if __name__ == "__main__":
    main()
