"""CPU time per call of the spatial engine (docs/spatial.md): forward dynamics (O(n) articulated
bodies), inverse dynamics and the mass matrix of a 3-link spatial arm with 2 + 2 bending and 1
torsion mode per link and geared rotors (complete model), and the growth of forward dynamics over
2..32 links (log-log slope, target <= 1.2).

CPU seconds (time.process_time), the minimum of several repeats of a compiled loop, so the
figures hold on a shared machine. Run: ``python benchmarks/bench_spatial.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from spatial_arms import random_spatial_arm  # noqa: E402

from flexarm.engine.spatial_dynamics import make_spatial_data  # noqa: E402
from flexarm.engine.spatial_forward_dynamics import spatial_forward_dynamics_kernel  # noqa: E402
from flexarm.engine.spatial_model import build_spatial_model  # noqa: E402
from flexarm.engine.spatial_rnea import spatial_mass_matrix_kernel, spatial_rnea_kernel  # noqa: E402
from flexarm.jit import njit  # noqa: E402


@njit(cache=True)
def _fd_loop(m, w, q, v, tau, out, calls):
    for _ in range(calls):
        spatial_forward_dynamics_kernel(m, w, q, v, tau, out)


@njit(cache=True)
def _id_loop(m, w, q, v, a, out, calls):
    for _ in range(calls):
        spatial_rnea_kernel(m, w, q, v, a, True, out)


@njit(cache=True)
def _mass_loop(m, w, q, M, calls):
    for _ in range(calls):
        spatial_mass_matrix_kernel(m, w, q, M)


def _per_call(run, calls: int, repeats: int = 5) -> float:
    run(1)
    best = np.inf
    for _ in range(repeats):
        started = time.process_time()
        run(calls)
        best = min(best, (time.process_time() - started) / calls)
    return best


def _arm(n_links: int):
    model = build_spatial_model(random_spatial_arm(n_links, (2, 2, 1), seed=n_links))
    data = make_spatial_data(model)
    rng = np.random.default_rng(0)
    q, v = 0.1 * rng.normal(size=model.nq), rng.normal(size=model.nq)
    return model, data, q, v, rng.normal(size=n_links)


def _three_kernels(model, data, q, v, tau) -> tuple[float, float, float]:
    """CPU seconds per call of forward dynamics, inverse dynamics and the mass matrix."""
    args, w = model.arrays, data.work
    out, M = np.zeros(model.nq), np.zeros((model.nq, model.nq))
    fd = _per_call(lambda k: _fd_loop(args, w, q, v, tau, out, k), 2000)
    inv = _per_call(lambda k: _id_loop(args, w, q, v, out.copy(), out, k), 2000)
    mass = _per_call(lambda k: _mass_loop(args, w, q, M, k), 200)
    print(f"  forward dynamics {1e6 * fd:8.1f} us/call   inverse dynamics {1e6 * inv:8.1f} us/call   "
          f"mass matrix {1e6 * mass:8.1f} us/call")
    return fd, inv, mass


def main() -> dict:
    from flexarm.arm.examples import load_example

    waist = build_spatial_model(load_example("spatial_waist"))
    rng = np.random.default_rng(0)
    print(f"spatial_waist (bundled), nq = {waist.nq}:")
    _three_kernels(waist, make_spatial_data(waist), 0.1 * rng.normal(size=waist.nq),
                   rng.normal(size=waist.nq), np.ones(waist.n_links))
    model, data, q, v, tau = _arm(3)
    print(f"3 links x (2 + 2 bending + 1 torsion), rotors, nq = {model.nq}:")
    fd, inv, mass = _three_kernels(model, data, q, v, tau)
    links = np.array([2, 4, 8, 16, 32])
    times = []
    for n in links:
        model, data, q, v, tau = _arm(int(n))
        out = np.zeros(model.nq)
        times.append(_per_call(lambda k: _fd_loop(model.arrays, data.work, q, v, tau, out, k),
                               max(20, 4000 // int(n))))
        print(f"  {n:3d} links  nq {model.nq:4d}  forward dynamics {1e6 * times[-1]:9.1f} us/call")
    slope = float(np.polyfit(np.log(links), np.log(times), 1)[0])
    print(f"  log-log slope of forward dynamics over 2..32 links: {slope:.3f} (target <= 1.2)")
    return {"fd_s": fd, "id_s": inv, "mass_s": mass, "slope": slope}


if __name__ == "__main__":
    main()
