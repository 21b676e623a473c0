"""Benchmark of the generated C forward dynamics against the engine's kernel (not a test).

    .venv/bin/python benchmarks/bench_codegen.py [--quick]

The Damaren-like arm of bench_dynamics (two links x two modes, motors, stiffening, nq = 6) and
a three-link, three-mode version of it: per-call time of the generated ``fa_forward_dynamics``
(C, called from an @njit loop through ctypes) and of ``forward_dynamics_kernel`` (the engine,
same loop), median of the repeats (minimum in brackets); plus the generation time. Then
Damaren's section 5 run (Table 1 arm, cycloidal 0 -> (90, 90) deg in 5 s, mu-tip PD, 10 s,
rtol 1e-9) with ``engine='generated'`` against ``engine='engine'``: CPU time of ``simulate``,
the two engines alternating, median (minimum) of the repeats, compilation excluded.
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
from flexarm.sim.simulate import simulate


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


def main() -> None:
    quick = "--quick" in sys.argv
    calls, repeats = (20_000, 3) if quick else (200_000, 11)
    row("Damaren-like 2 links x 2", build_model(damaren_like()), calls, repeats)
    row("Damaren-like 3 links x 3", build_model(damaren_like(3, 3)), calls // 4, repeats)
    mu_tip_run(2 if quick else 5)


if __name__ == "__main__":
    main()
