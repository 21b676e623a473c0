"""Benchmark of the generated C forward dynamics against the engine's kernel (not a test).

    .venv/bin/python benchmarks/bench_codegen.py [--quick]

The Damaren-like arm of bench_dynamics (two links x two modes, motors, stiffening, nq = 6) and
a three-link, three-mode version of it: per-call time of the generated ``fa_forward_dynamics``
(C, called from an @njit loop through ctypes) and of ``forward_dynamics_kernel`` (the engine,
same loop), median of the repeats (minimum in brackets); plus the generation time. Then
Damaren's section 5 run (Table 1 arm, cycloidal 0 -> (90, 90) deg in 5 s, mu-tip PD, 10 s,
rtol 1e-9) with ``engine='generated'`` against ``engine='engine'``: the closed loop's right-hand
side per call (mu-tip law and forward dynamics) and the CPU time of ``simulate``, the two
engines alternating, median (minimum) of the repeats, compilation excluded.
"""

from __future__ import annotations

import sys
import tempfile
import time

import numpy as np
from numba import njit

from bench_dynamics import BEST, _loop_fd, damaren_like, median_us, state
from flexarm.arm.examples import load_example
from flexarm.codegen import generate, load
from flexarm.control.plan import plan_run
from flexarm.engine.model import build_model, make_data
from flexarm.sim.closed_loop import arm_rhs
from flexarm.sim.simulate import generated_functions, generated_model, loop_args, simulate


def generated_loop(cfunc):
    @njit
    def loop(q, v, tau, out, n):
        acc = 0.0
        for k in range(n):
            q[0] = 0.3 + 1e-9 * k
            cfunc(q.ctypes.data, v.ctypes.data, tau.ctypes.data, out.ctypes.data)
            acc += out[0]
        return acc
    return loop


def row(label: str, model, calls: int, repeats: int) -> None:
    with tempfile.TemporaryDirectory() as folder:
        started = time.perf_counter()
        summary = generate(model, folder, lagrange=False)
        gen_s = time.perf_counter() - started
        cm = load(folder)
        q, v, _, tau = state(model)
        out = np.empty(model.nq)
        loop = generated_loop(cm.forward_dynamics_cfunc())
        data = make_data(model)
        gen = lambda n: loop(q, v, tau, out, n)                                  # noqa: E731
        eng = lambda n: _loop_fd(model.kernel_args, data.work, q, v, tau, out, n)  # noqa: E731
        t_gen, t_eng = median_us(gen, calls, repeats), median_us(eng, calls, repeats)
        ops = summary["ops"]["forward_dynamics"]
        print(f"{label:28} nq={model.nq:2}  generated {t_gen:6.3f} us ({BEST[id(gen)]:.3f})  "
              f"engine {t_eng:6.3f} us ({BEST[id(eng)]:.3f})  x{t_eng / t_gen:4.1f}  "
              f"ops {ops['add']} add {ops['mul']} mul {ops['div']} div  generated in {gen_s:.2f} s")


def mu_tip_run(repeats: int) -> None:
    model = build_model(load_example("damaren1998"))
    plan = plan_run(model, profile="cycloidal", to=np.radians([90.0, 90.0]), duration=5.0,
                    t_end=10.0, controller="mu-tip")
    cpu = {"engine": [], "generated": []}
    for rep in range(repeats + 1):          # the first round compiles (or loads the caches)
        for engine in cpu:
            started = time.process_time()
            result = simulate(model, plan.trajectory, plan.controller, engine=engine,
                              **plan.settings)
            if rep:
                cpu[engine].append(time.process_time() - started)
    for engine, times in cpu.items():
        print(f"Damaren section 5 mu-tip, 10 s, --engine {engine:9}  CPU {np.median(times):.3f} s "
              f"({min(times):.3f})  steps {result.meta['steps']}")


@njit
def _rhs_loop(args, x, xdot, calls):
    acc = 0.0
    for k in range(calls):
        x[0] = 0.3 + 1e-9 * k
        arm_rhs(0.5 + 1e-9 * k, x, args, xdot)
        acc += xdot[6]
    return acc


def rhs_per_call(repeats: int, calls: int = 200_000) -> None:
    """CPU time of one closed-loop right-hand side (mu-tip law + forward dynamics), Damaren
    section 5 arm and move, in the middle of the move: engine against generated."""
    model = build_model(load_example("damaren1998"))
    plan = plan_run(model, profile="cycloidal", to=np.radians([90.0, 90.0]), duration=5.0,
                    t_end=10.0, controller="mu-tip")
    cm = generated_model(model, plan.controller)
    args = {"engine": loop_args(model, plan.controller, plan.trajectory),
            "generated": loop_args(model, plan.controller, plan.trajectory, None,
                                   *generated_functions(cm))}
    x = np.concatenate([plan.settings["q0"], 0.1 * np.ones(model.nq), [0.0, 0.0]])
    xdot = np.empty_like(x)
    best = {}
    for engine, a in args.items():
        _rhs_loop(a, x.copy(), xdot, 10)          # compile
    for _ in range(repeats):
        for engine, a in args.items():
            started = time.process_time()
            _rhs_loop(a, x.copy(), xdot, calls)
            best[engine] = min(best.get(engine, np.inf), (time.process_time() - started) / calls)
    for engine, t in best.items():
        print(f"arm_rhs, Damaren mu-tip, --engine {engine:9}  {1e6 * t:.3f} us per call (min of {repeats})")


def main() -> None:
    quick = "--quick" in sys.argv
    calls, repeats = (20_000, 3) if quick else (200_000, 11)
    row("Damaren-like 2 links x 2", build_model(damaren_like()), calls, repeats)
    row("Damaren-like 3 links x 3", build_model(damaren_like(3, 3)), calls // 4, repeats)
    rhs_per_call(3 if quick else 7)
    mu_tip_run(2 if quick else 5)


if __name__ == "__main__":
    main()
