"""The one table from library parameters to command-line flags.

The library names its Python parameters in its errors (``t_end -1.0: expected ...``); the
command line shows the flag the user typed (``--t-end -1.0: expected ...``). A parameter with no
flag (``q0``, an API-only argument) keeps its name.
"""

from __future__ import annotations

from flexarm.errors import OptionError

__all__ = ["FLAGS", "flag_for", "as_flag"]

FLAGS = {
    # simulate: the reference
    "profile": "--trajectory", "start": "--from", "to": "--to", "theta1": "--to", "to_xy": "--to-xy",
    "to_xyz": "--to-xyz",
    "duration": "--duration",
    # simulate: the controller
    "controller": "--controller", "kind": "--controller", "feedback": "--controller",
    "kp": "--kp", "Kp": "--kp", "kd": "--kd", "Kd": "--kd", "mu": "--mu",
    "bandwidth_hz": "--bandwidth", "zeta": "--damping", "shaper": "--shaper",
    "torque_table": "--torque-table", "feedforward": "--torque-table",
    "rigid_feedforward": "--feedforward", "prescribe": "--prescribe",
    # simulate: the integrator
    "start_state": "--start", "t_end": "--t-end", "dt_out": "--dt", "rtol": "--rtol", "atol": "--atol", "method": "--method",
    "engine": "--engine",
    "max_wall_s": "--max-wall",
    # model and analyses
    "modes_per_link": "--modes-per-link", "motor_model": "--motor-model", "theta": "--theta",
    "joints": "--joints", "task": "--task", "sections": "--sections", "gravity": "--gravity", "link": "--link",
    # sweep
    "parameters": "--param", "metrics": "--metric", "run": "--simulate", "design": "--design",
    "samples": "--samples", "seed": "--seed", "scheduler": "--scheduler", "workers": "--workers",
    "out": "--out", "x": "--plot", "y": "--plot", "plot": "--plot",
}


def flag_for(parameter: str) -> str:
    """The flag of a library parameter (any other name, a flag or a file key, is kept)."""
    return FLAGS.get(parameter, parameter)


def as_flag(error: OptionError) -> OptionError:
    """The error under its flag's name (unchanged if it already names a flag or a file key)."""
    flag = flag_for(error.option)
    return error if flag == error.option else error.renamed(flag)
