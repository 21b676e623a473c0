"""Energy over 10 s of free motion of the bundled spatial arm ``spatial_waist`` (waist, shoulder
and elbow joints, two links bending in both planes and twisting, geared rotors with the complete
gyroscopic model, gravity on, no damping, no torque), released undeformed with its joints
turning: the total energy must stay constant (issue 12; docs/spatial.md section 8).
Dormand-Prince 5(4) in machine code over the spatial forward-dynamics kernel
(``tests/spatial_arms.py: free_motion``).

    .venv/bin/python benchmarks/spatial_energy.py [--t-end 10] [--rtol 1e-11] [--atol 1e-12]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from spatial_arms import free_energy_drift, released_start  # noqa: E402

from flexarm.arm.examples import load_example  # noqa: E402
from flexarm.engine.spatial_model import build_spatial_model  # noqa: E402


def energy_drift(t_end: float, rtol: float, atol: float) -> dict:
    model = build_spatial_model(load_example("spatial_waist"))
    q0, v0 = released_start(model)
    return free_energy_drift(model, q0, v0, t_end, rtol, atol)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=10.0)
    parser.add_argument("--rtol", type=float, default=1e-11)
    parser.add_argument("--atol", type=float, default=1e-12)
    args = parser.parse_args(argv)
    result = energy_drift(args.t_end, args.rtol, args.atol)
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
