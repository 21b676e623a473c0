"""CPU time per call of the compiled kernels and of the closed loop, and of a 10 s run's
integration against its post-processing (prints figures; not a test).

    .venv/bin/python benchmarks/bench_cpu_time.py

Wall-clock medians scatter 2-3x on a shared machine; ``time.process_time`` counts only the time
this process ran, so the minimum of 7 repetitions of 20,000 calls is repeatable to a few percent
under load (the median is printed beside it). Run it beside another checkout
(``PYTHONPATH=other/src``), alternating the two, to compare versions.
Damaren 1998 Table 1 arm (2 modes per link, motors, stiffening); the closed loop is the mu-tip
case of Damaren section 5 (cycloidal to the L shape in 5 s), the joint-PD one on the same move,
and the arm with no controller (the loop's own cost around forward dynamics).
"""

from __future__ import annotations

import time

import numpy as np

from flexarm import (Controller, JointTrajectory, build_model, load_example, make_controller,
                     make_data, simulate)
from flexarm.engine.base_motion import pack_base_motion
from flexarm.engine.layout import BASE_STATE_SIZE
from flexarm.engine.forward_dynamics import forward_dynamics_kernel
from flexarm.engine.mass_matrix import mass_matrix_kernel
from flexarm.engine.rnea import rnea_kernel
from flexarm.jit import njit
from flexarm.sim.closed_loop import along_the_run, arm_rhs, torques_along
from flexarm.sim.results import Result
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


def per_call_us(call, n: int = 20000, repeats: int = 7) -> tuple[float, float]:
    """Minimum and median CPU time per call (us) over ``repeats`` runs of ``n`` calls."""
    call(10)
    times = []
    for _ in range(repeats):
        started = time.process_time()
        call(n)
        times.append((time.process_time() - started) / n * 1e6)
    return min(times), float(np.median(times))


def _cpu_ms(call, repeats: int = 3) -> float:
    """Minimum CPU time of ``call()`` (ms) over ``repeats`` runs."""
    best = np.inf
    for _ in range(repeats):
        started = time.process_time()
        call()
        best = min(best, time.process_time() - started)
    return 1e3 * best


def _post_processing(model, move, controller, label: str) -> None:
    """A 10 s run at the default settings (10,001 output rows): the solver's CPU time against
    the two compiled post-processing passes over its rows (controller torques; energies and
    tips) and the whole ``simulate``."""
    simulate(model, move, controller, t_end=0.01)
    whole = _cpu_ms(lambda: simulate(model, move, controller, t_end=10.0))
    run: Result = simulate(model, move, controller, t_end=10.0)
    args = loop_args(model, controller, move)
    x = np.column_stack([run.q, run.v, run.work, run.dissipated])
    n, nt = model.n_links, run.t.size
    torques = np.zeros((nt, n))
    energies, tips, rigid = np.zeros((nt, 3)), np.zeros((nt, n, 4)), np.zeros((nt, n, 4))
    base = pack_base_motion(None)    # a fixed base, as simulate packs it
    torque_ms = _cpu_ms(lambda: torques_along(run.t, x, args, torques))
    along_ms = _cpu_ms(lambda: along_the_run(*model.kernel_args, base, run.t, x, energies, tips,
                                             rigid, np.zeros(BASE_STATE_SIZE)))
    solver_ms = 1e3 * run.meta["cpu_s"]
    print(f"  {label:9} solver {solver_ms:6.1f} ms ({run.meta['steps']} steps), "
          f"torques_along {torque_ms:5.1f} ms, along_the_run {along_ms:5.1f} ms "
          f"(post-processing / solver {(torque_ms + along_ms) / solver_ms:.2f}), "
          f"whole simulate {whole:6.1f} ms")


def main() -> None:
    model = build_model(load_example("damaren1998"))
    data, a = make_data(model), model.kernel_args
    q, v = np.full(model.nq, 0.01), np.full(model.nq, 0.1)
    tau, out, M = np.ones(model.n_links), np.zeros(model.nq), np.zeros((model.nq, model.nq))
    move = JointTrajectory("cycloidal", np.zeros(2), np.radians([90, 90]), 5.0)
    controllers = {"mu-tip": make_controller(model, move, "mu-tip", mu=0.96),
                   "joint-pd": make_controller(model, move, "joint-pd"), "none": Controller()}
    x = np.concatenate([q, v, [0.0, 0.0]])
    xdot = np.zeros(x.size)

    def show(label, figures):
        print(f"  {label:24} {figures[0]:7.3f} us (median {figures[1]:7.3f})")

    print("CPU time per call, min of 7 x 20,000 (Damaren Table 1 arm, nq = 6)")
    show("forward dynamics", per_call_us(lambda n: _fd(a, data.work, q, v, tau, out, n)))
    show("mass matrix", per_call_us(lambda n: _mm(a, data.work, q, M, n)))
    show("inverse dynamics", per_call_us(lambda n: _id(a, data.work, q, v, out, n)))
    for kind, controller in controllers.items():
        args = loop_args(model, controller, move)
        show(f"closed loop rhs {kind}", per_call_us(lambda n: _rhs(args, x, xdot, n)))
    print("10 s runs, default settings, 10,001 rows: CPU, min of 3")
    for kind in ("mu-tip", "joint-pd"):
        _post_processing(model, move, controllers[kind], kind)


if __name__ == "__main__":
    main()
