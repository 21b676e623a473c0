"""The timing loop the simulation benchmarks share (imported by the bench_*.py scripts).

Each row: one integrator at one tolerance (atol = 1e-3 rtol), the median of ``repeats`` runs
after one warm-up run (which loads the Numba cache; its seconds are reported apart), the wall
time of ``simulate`` and of the integration alone (``meta['wall_s']``), times faster than real
time, and the largest end-effector error against a tight DP5 reference (rtol 1e-11).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from flexarm.sim.simulate import simulate

HEADER = (f"{'method':>7} {'rtol':>7} {'steps':>7} {'simulate ms':>12} {'x real':>7} "
          f"{'integrate ms':>13} {'x real':>7} {'us/step':>8} {'tip err m':>10}")


def reference_run(model, trajectory, controller, t_end: float):
    return simulate(model, trajectory, controller, t_end=t_end, dt_out=0.01, rtol=1e-11,
                    atol=1e-14)


def print_rows(model, trajectory, controller, t_end: float, cases, repeats: int = 5,
               reference=None) -> float:
    """Print one row per (method, rtol) in ``cases``; returns the first call's seconds."""
    reference = reference or reference_run(model, trajectory, controller, t_end)
    started = time.perf_counter()
    simulate(model, trajectory, controller, t_end=t_end, dt_out=0.01, method=cases[0][0])
    first_call = time.perf_counter() - started
    for method, rtol in cases:
        walls, integration = [], []
        for _ in range(repeats):
            started = time.perf_counter()
            run = simulate(model, trajectory, controller, t_end=t_end, dt_out=0.01, rtol=rtol,
                           atol=rtol * 1e-3, method=method)
            walls.append(time.perf_counter() - started)
            integration.append(run.meta["wall_s"])
        wall, integ = statistics.median(walls), statistics.median(integration)
        error = np.abs(run.tip_xy[:, -1] - reference.tip_xy[:, -1]).max()
        steps = run.meta["steps"]
        print(f"{method:>7} {rtol:7.0e} {steps:7d} {1e3 * wall:12.1f} {t_end / wall:7.0f} "
              f"{1e3 * integ:13.1f} {t_end / integ:7.0f} {1e6 * integ / steps:8.1f} {error:10.1e}")
    return first_call
