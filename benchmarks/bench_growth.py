"""How the cost of forward dynamics grows with links and with modes per link, by both routes
(the articulated-body recursion and the mass matrix + Cholesky reference), as CPU time per call
(prints figures and log-log slopes; not a test).

    .venv/bin/python benchmarks/bench_growth.py [--quick]

Arms: a chain of identical revolute links (0.5 m, 1 kg, EI 20 N m^2, clamped-free modes), each
with a geared motor and a tip body, stiffening on, the complete motor model. Each figure is the
minimum over 7 runs of ``process_time`` (insensitive to waiting for a busy core). The slope is
the least-squares slope of log(time) against log(size) over the sizes shown.
"""

from __future__ import annotations

import sys

import numpy as np

from bench_cpu_time import per_call_us
from flexarm.arm.spec import ArmSpec, Link, Motor, TipBody
from flexarm.engine.forward_dynamics import (ARTICULATED_FROM_NQ, articulated_route,
                                             forward_dynamics_kernel, mass_matrix_route)
from flexarm.engine.model import build_model, make_data
from flexarm.engine.rnea import rnea_kernel
from flexarm.jit import njit


@njit
def _loop(route, a, w, q, v, tau, out, n):
    for k in range(n):
        q[0] = 0.3 + 1e-9 * k
        route(a[0], a[1], a[2], a[3], w, q, v, tau, out)


@njit
def _loop_id(a, w, q, v, out, n):
    for k in range(n):
        q[0] = 0.3 + 1e-9 * k
        rnea_kernel(a[0], a[1], a[2], a[3], w, q, v, v, True, out)


def chain(n_links: int, modes: int):
    link = Link(0.5, 1.0, 20.0, modes=modes, tip=TipBody(0.1, 1e-4),
                motor=Motor(1e-4, 10.0, 0.2, 1e-4))
    return build_model(ArmSpec(links=(link,) * n_links, gravity=(0.0, -9.81)))


def us_per_call(model, route=None) -> float:
    """Minimum CPU time per call (us) of forward dynamics by ``route`` (None: inverse dynamics)."""
    data, a = make_data(model), model.kernel_args
    rng = np.random.default_rng(0)
    q, v = 0.1 * rng.normal(size=model.nq), rng.normal(size=model.nq)
    tau, out = np.ones(model.n_links), np.zeros(model.nq)
    calls = max(200, int(2e5 / model.nq ** 1.2))
    if route is None:
        return per_call_us(lambda n: _loop_id(a, data.work, q, v, out, n), calls)[0]
    return per_call_us(lambda n: _loop(route, a, data.work, q, v, tau, out, n), calls)[0]


def slope(sizes, times) -> float:
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def table(label, sizes, models):
    routes = (("articulated", articulated_route), ("mass matrix", mass_matrix_route),
              ("inverse dyn", None))
    print(f"{label:>6} {'nq':>5} " + " ".join(f"{name:>12}" for name, _ in routes) + "   (us)")
    times = {name: [] for name, _ in routes}
    for size, model in zip(sizes, models):
        row = [us_per_call(model, route) for _, route in routes]
        for (name, _), t in zip(routes, row):
            times[name].append(t)
        print(f"{size:>6} {model.nq:>5} " + " ".join(f"{t:12.3f}" for t in row))
    print(f"{'slope':>12} " + " ".join(f"{slope(sizes, times[name]):12.2f}" for name, _ in routes))


def main() -> None:
    quick = "--quick" in sys.argv
    links = [2, 4, 8, 16] if quick else [2, 4, 8, 16, 32, 64]
    modes = [2, 4, 8] if quick else [2, 4, 8, 12, 16]
    print(f"forward dynamics per call, CPU time, min of 7 (articulated from nq >= "
          f"{ARTICULATED_FROM_NQ})")
    print("links (2 modes each):")
    table("links", links, [chain(n, 2) for n in links])
    print("modes per link (2 links):")
    table("modes", modes, [chain(2, m) for m in modes])
    print("crossover (1..4 links x 0..3 modes): articulated / mass matrix")
    for n in (1, 2, 3, 4):
        ratios = [us_per_call(chain(n, m), articulated_route) / us_per_call(chain(n, m), mass_matrix_route)
                  for m in (0, 1, 2, 3)]
        print(f"  {n} links: " + "  ".join(f"m{m} nq {n * (m + 1):>2} {r:5.2f}" for m, r in zip((0, 1, 2, 3), ratios)))
    damaren = chain(2, 2)
    print(f"dispatching kernel, 2 links x 2 modes: {us_per_call(damaren, forward_dynamics_kernel):.3f} us")


if __name__ == "__main__":
    main()
