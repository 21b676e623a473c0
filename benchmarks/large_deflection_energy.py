"""Free motion at large deflection: Damaren's arm, each link cut into N segments, released from
its static sag under 2.5 m/s^2 (link 1 bends by ~50 % of its length; gravity then off) with a
0.5 rad/s hub rate; no torque, damping or gravity, so the energy must stay constant
(docs/large-deflection.md, section 5).

    .venv/bin/python benchmarks/large_deflection_energy.py [--segments 2,4] [--t-end 10]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from flexarm.arm.examples import load_example
from flexarm.engine.kinematics import tip_deflections
from flexarm.engine.model import build_model
from flexarm.linear import static_equilibrium
from flexarm.sim.simulate import simulate


def released_sag_run(n: int, t_end: float) -> dict:
    spec = load_example("damaren1998")
    spec = replace(spec, gravity=(0.0, -2.5),
                   links=tuple(replace(link, segments=n) for link in spec.links))
    q0 = static_equilibrium(build_model(spec), [0.0, 0.0])
    free = build_model(replace(spec, gravity=(0.0, 0.0)))
    v0 = np.zeros(free.nq)
    v0[0] = 0.5
    cpu = time.process_time()
    run = simulate(free, t_end=t_end, dt_out=0.01, q0=q0, v0=v0, rtol=1e-12, atol=1e-14)
    energy = run.total_energy
    return {"segments": n, "status": run.status, "t_end": t_end, "steps": run.meta["steps"],
            "initial_deflection_ratio": (np.abs(tip_deflections(free, q0)) / 0.5).tolist(),
            "max_relative_energy_error": float(np.max(np.abs(energy - energy[0])) / energy[0]),
            "cpu_s": time.process_time() - cpu}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", default="2,4")
    parser.add_argument("--t-end", type=float, default=10.0)
    args = parser.parse_args()
    for n in (int(s) for s in args.segments.split(",")):
        print(json.dumps(released_sag_run(n, args.t_end)), flush=True)


if __name__ == "__main__":
    main()
