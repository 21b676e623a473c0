"""Benchmark of the compiled dynamics kernels (prints medians; not a test).

    .venv/bin/python benchmarks/bench_dynamics.py [--quick]

1. Damaren-like two-link arm (Table 1, 2 clamped-free modes per link, motors, complete motor
   model, geometric stiffening): forward dynamics, inverse dynamics and the mass matrix, each
   called from an @njit loop (no Python call overhead) and through the Python wrappers.
   Targets: forward dynamics <= 2 us, inverse dynamics <= 1 us per call (kernel).
2. rnea cost against the number of links (2, 4, ..., 64 links, 2 modes each) and the log-log
   slope (target <= 1.2: the recursion is O(n)).
"""

from __future__ import annotations

import sys
import time

import numpy as np
from numba import njit

from flexarm.engine.dynamics import forward_dynamics, mass_matrix, rnea
from flexarm.engine.model import build_model, make_data
from flexarm.engine.forward_dynamics import forward_dynamics_kernel
from flexarm.engine.mass_matrix import mass_matrix_kernel
from flexarm.engine.rnea import rnea_kernel
from flexarm.arm.spec import ArmSpec, Link, Motor, TipBody


@njit(cache=True)
def _loop_fd(args, work, q, v, tau, out, n):
    acc = 0.0
    for k in range(n):
        q[0] = 0.3 + 1e-9 * k
        forward_dynamics_kernel(*args, work, q, v, tau, out)
        acc += out[0]
    return acc


@njit(cache=True)
def _loop_id(args, work, q, v, a, out, n):
    acc = 0.0
    for k in range(n):
        q[0] = 0.3 + 1e-9 * k
        rnea_kernel(*args, work, q, v, a, True, out)
        acc += out[0]
    return acc


@njit(cache=True)
def _loop_mass(args, work, q, M, n):
    acc = 0.0
    for k in range(n):
        q[0] = 0.3 + 1e-9 * k
        mass_matrix_kernel(*args, work, q, M)
        acc += M[0, 0]
    return acc


def damaren_like(n_links: int = 2, modes: int = 2) -> ArmSpec:
    link = Link(length=0.5, EI=1.0, mass=0.1, modes=modes, mode_kind="clamped-free",
                tip=TipBody(1.0, 0.001), motor=Motor(rotor_inertia=0.001, gear_ratio=1.0))
    return ArmSpec(links=(link,) * n_links, gravity=(0.0, -9.81), name="Damaren-like")


def state(model, seed=0):
    rng = np.random.default_rng(seed)
    q = np.concatenate([rng.uniform(-1, 1, model.n_links), 0.01 * rng.normal(size=model.nq - model.n_links)])
    v = rng.normal(size=model.nq)
    a = rng.normal(size=model.nq)
    tau = rng.normal(size=model.n_links)
    return q, v, a, tau


BEST: dict[int, float] = {}


def median_us(fn, calls: int, repeats: int) -> float:
    """Median over repeats of the time per call (us) of fn(calls); the minimum (the estimate
    least disturbed by other processes on a shared machine) goes to BEST[id(fn)]."""
    fn(max(1, calls // 100))                         # warm up / compile
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(calls)
        times.append((time.perf_counter() - t0) / calls * 1e6)
    BEST[id(fn)] = float(np.min(times))
    return float(np.median(times))


def _timed(fn, calls: int, repeats: int) -> tuple[float, float]:
    med = median_us(fn, calls, repeats)
    return med, BEST[id(fn)]


def main(quick: bool = False) -> dict:
    reps = 5 if quick else 11
    scale = 0.2 if quick else 1.0
    results = {}

    model = build_model(damaren_like())
    data = make_data(model)
    q, v, a, tau = state(model)
    out = np.zeros(model.nq)
    M = np.zeros((model.nq, model.nq))
    args = model.kernel_args
    n = int(200_000 * scale)
    results["fd_kernel"], results["fd_kernel_min"] = _timed(
        lambda c: _loop_fd(args, data.work, q, v, tau, out, c), n, reps)
    results["id_kernel"], results["id_kernel_min"] = _timed(
        lambda c: _loop_id(args, data.work, q, v, a, out, c), n, reps)
    results["M_kernel"], results["M_kernel_min"] = _timed(
        lambda c: _loop_mass(args, data.work, q, M, c), n, reps)

    def py_loop(f):
        def run(c):
            for _ in range(c):
                f()
        return run

    n_py = int(50_000 * scale)
    results["fd_python"] = median_us(py_loop(lambda: forward_dynamics(model, data, q, v, tau)), n_py, reps)
    results["id_python"] = median_us(py_loop(lambda: rnea(model, data, q, v, a)), n_py, reps)
    results["M_python"] = median_us(py_loop(lambda: mass_matrix(model, data, q)), n_py, reps)

    print(f"Damaren-like 2-link arm, 2 modes/link, motors (nq = {model.nq}); median (min) of {reps}:")
    for key, label, target in (("fd", "forward dynamics", "   (target <= 2 us kernel)"),
                               ("id", "inverse dynamics", "   (target <= 1 us kernel)"),
                               ("M", "mass matrix     ", "")):
        print(f"  {label}  kernel {results[key + '_kernel']:7.3f} us ({results[key + '_kernel_min']:.3f})"
              f"   Python wrapper {results[key + '_python']:6.2f} us{target}")

    links = [2, 4, 8, 16, 32, 64]
    t_links, t_min = [], []
    for nl in links:
        m = build_model(damaren_like(nl))
        d = make_data(m)
        qq, vv, aa, _ = state(m, nl)
        o = np.zeros(m.nq)
        calls = max(2000, int(400_000 * scale / nl))
        med, best = _timed(lambda c: _loop_id(m.kernel_args, d.work, qq, vv, aa, o, c), calls, reps)
        t_links.append(med)
        t_min.append(best)

    def slope(ts, sl=slice(None)):
        return float(np.polyfit(np.log(links[sl]), np.log(ts[sl]), 1)[0])

    results["rnea_vs_links"] = dict(zip(links, t_links))
    results["slope"], results["slope_min"] = slope(t_links), slope(t_min)
    tail = slice(-3, None)
    results["slope_tail"], results["slope_tail_min"] = slope(t_links, tail), slope(t_min, tail)
    print("rnea kernel vs number of links (2 modes each), median (min):")
    for nl, t, tm in zip(links, t_links, t_min):
        print(f"  {nl:3d} links  nq = {nl * 3:4d}  {t:9.3f} us ({tm:8.3f})   {t / nl * 1e3:7.1f} ns/link")
    print(f"  log-log slope {results['slope']:.3f} ({results['slope_min']:.3f}) over 2..64 links, "
          f"{results['slope_tail']:.3f} ({results['slope_tail_min']:.3f}) over 16..64 (target <= 1.2)")
    return results


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
