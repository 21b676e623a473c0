"""Benchmark of flexarm.linear (prints timings; not a test).

    .venv/bin/python benchmarks/bench_linear.py [--quick]

1. Damaren Figs. 2-5 sweeps, 10,000 points each (J_alpha of the four unconstrained modes of the
   §5 arm, 2 clamped-free modes per link): mass ratio, theta2, tip inertia, rotor inertia
   (target: seconds; the parameter sweeps use M affine in the parameter, the theta2 sweep the
   compiled mass-matrix kernel per configuration, then one batched Cholesky + eigh).
2. The same theta2 sweep with 10 modes per link (Fig. 6 discretisation).
3. A 'clamped-tip' mass-ratio sweep (the basis depends on m_t: one model per value).
4. Single calls: linearize, modes, transfer_matrix + positive_real.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from flexarm import linear as fl
from flexarm.engine.model import build_model


def _best(fn, repeat=3):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main(argv=None) -> int:
    quick = "--quick" in (argv if argv is not None else sys.argv[1:])
    count = 1_000 if quick else 10_000
    arm = fl.damaren_arm(10.0)
    fl.jalpha_sweep(arm, "theta2", [1.0, 2.0])          # compile / warm up the kernels
    sweeps = [
        ("mass_ratio", np.geomspace(0.1, 1e3, count)),
        ("theta2", np.radians(np.linspace(1.0, 179.0, count))),
        ("tip_inertia_ratio", np.geomspace(1e-4, 1.0, count)),
        ("rotor_inertia_ratio", np.geomspace(1e-4, 1.0, count)),
    ]
    print(f"1. Damaren Figs. 2-5, {count} points each, 2 clamped-free modes per link")
    for name, values in sweeps:
        t, sw = _best(lambda: fl.jalpha_sweep(arm, name, values))
        print(f"   {name:20s} {t:7.3f} s  ({1e6 * t / count:6.1f} us/point, {sw.method}); "
              f"max J_alpha {np.round(sw.j_alpha.max(axis=0), 4).tolist()}")
    arm10 = fl.damaren_arm(10.0, modes=10)
    fl.jalpha_sweep(arm10, "theta2", [1.0])
    t, sw = _best(lambda: fl.jalpha_sweep(arm10, "theta2", sweeps[1][1]), repeat=1)
    print(f"2. theta2 sweep, 10 modes per link (nq = 22): {t:.3f} s for {count} configurations")
    tip_arm = fl.damaren_arm(10.0, mode_kind="clamped-tip")
    values = np.geomspace(0.1, 1e3, 200 if not quick else 50)
    t, sw = _best(lambda: fl.jalpha_sweep(tip_arm, "mass_ratio", values), repeat=1)
    print(f"3. clamped-tip mass-ratio sweep ({sw.method}): {1e3 * t / values.size:.2f} ms per value")
    m = build_model(fl.damaren_arm(10.0))
    th = (0.0, np.pi / 2)
    t, _ = _best(lambda: fl.linearize(m, th, outputs=("theta", "theta_dot", "ee", "mu_tip_rate")), 5)
    print(f"4. linearize {1e3 * t:.2f} ms", end="; ")
    t, _ = _best(lambda: fl.modes(m, th), 5)
    print(f"modes {1e3 * t:.2f} ms", end="; ")
    t, _ = _best(lambda: fl.positive_real(fl.transfer_matrix(m, th, 0.96)), 5)
    print(f"transfer_matrix + positive_real (2000-point sweep) {1e3 * t:.2f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
