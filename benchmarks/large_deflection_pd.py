"""Damaren's joint-PD manoeuvre (kp = 1000 N m/rad, kd = 2 N m s/rad, cycloid to (90, 90) deg in
5 s, plain PD: no rigid feedforward) with every link cut into 1, 2, 4, 8 welded segments: the end
effector at 10 s, the largest link deflection and the wall / CPU time of each run
(docs/large-deflection.md, section 5).

    .venv/bin/python benchmarks/large_deflection_pd.py [--segments 1,2,4,8] [--rtol 1e-8] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from flexarm.arm.examples import load_example
from flexarm.control.plan import plan_run
from flexarm.engine.model import build_model
from flexarm.files import atomic_write
from flexarm.sim.simulate import simulate
from flexarm.sim.summary import link_deflection_ratios


def segmented(spec, n: int):
    """The arm with every link cut into n welded segments (modes per segment unchanged)."""
    return replace(spec, links=tuple(replace(link, segments=n) for link in spec.links))


def damaren_pd_run(n: int, rtol: float, t_end: float = 10.0, arm: str = "damaren1998") -> dict:
    model = build_model(segmented(load_example(arm), n))
    plan = plan_run(model, profile="cycloidal", to=np.radians([90.0, 90.0]), duration=5.0,
                    t_end=t_end, controller="joint-pd", kp=[1000.0, 1000.0], kd=[2.0, 2.0],
                    rigid_feedforward=False, method="radau", rtol=rtol, atol=1e-3 * rtol,
                    dt_out=0.01)
    simulate(model, plan.trajectory, plan.controller, prescribed=plan.prescribed,
             **{**plan.settings, "t_end": 0.01})            # compile outside the timing
    wall, cpu = time.perf_counter(), time.process_time()
    run = simulate(model, plan.trajectory, plan.controller, prescribed=plan.prescribed,
                   **plan.settings)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return {"segments": n, "nq": model.nq, "status": run.status,
            "end_effector_10s_m": run.end_effector_xy[-1].tolist(),
            "max_link_deflection_ratio": link_deflection_ratios(model, run),
            "steps": run.meta["steps"], "wall_s": wall, "cpu_s": cpu,
            "energy_audit_rms_percent": run.audit().rms_percent}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", default="1,2,4,8")
    parser.add_argument("--rtol", type=float, default=1e-8)
    parser.add_argument("--t-end", type=float, default=10.0)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    rows = []
    for n in (int(s) for s in args.segments.split(",")):
        rows.append(damaren_pd_run(n, args.rtol, args.t_end))
        print(json.dumps(rows[-1]), flush=True)
    if args.json:
        atomic_write(args.json, lambda tmp: open(tmp, "w", encoding="utf-8").write(json.dumps(rows, indent=1)))


if __name__ == "__main__":
    main()
