"""flexarm: statics, vibration, nonlinear dynamics and control of robot arms with flexible links.

The main entry points (each documented in its module)::

    spec = load_arm("arm.toml")                 # or load_example("damaren1998")
    model = build_model(spec)                   # packed arrays for the compiled kernels
    data = make_data(model)                     # workspace
    M = mass_matrix(model, data, q); a = forward_dynamics(model, data, q, v, tau)
    result = modes(model, theta)                # flexarm.linear
    run = simulate(model, trajectory, controller, t_end=10.0)
"""

__version__ = "0.1.0"


def _key_numba_cache_to_the_source() -> None:
    """Point Numba's disk cache at a folder named by a hash of the whole package's source.

    Numba stamps a cached function with its own file only, but it compiles the functions it
    calls (in other files) into it: after an edit to ``radau.py`` alone, ``simulate.py``'s
    cached loop would still run the old Radau code. One folder per source version makes any
    edit recompile everything once; older folders are removed. A user's own NUMBA_CACHE_DIR
    wins."""
    import hashlib
    import os
    import shutil
    from pathlib import Path

    import numba

    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    root = Path(__file__).resolve().parent
    digest = hashlib.sha1()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode() + path.read_bytes())
    caches = root / "__pycache__"
    current = caches / f"numba-{digest.hexdigest()[:16]}"
    try:
        current.mkdir(parents=True, exist_ok=True)
    except OSError:
        return  # a read-only install: Numba's own fallback locations apply
    numba.config.CACHE_DIR = str(current)
    for old in caches.glob("numba-*"):
        if old != current:
            shutil.rmtree(old, ignore_errors=True)


_key_numba_cache_to_the_source()

from .control import make_controller
from .dynamics import bias_forces, energy, forward_dynamics, gravity_forces, mass_matrix, rnea
from .errors import ArmFileError, FlexarmError, ModelError, OptionError
from .examples import list_examples, load_example
from .linear import linearize, modes
from .model import build_model, make_data
from .results import load_result, save_result
from .simulate import Controller, simulate
from .spec import ArmSpec, dump_arm, load_arm, loads_arm
from .trajectory import JointTrajectory

__all__ = [
    "ArmSpec", "load_arm", "loads_arm", "dump_arm", "load_example", "list_examples",
    "build_model", "make_data", "rnea", "mass_matrix", "bias_forces", "gravity_forces",
    "forward_dynamics", "energy", "linearize", "modes", "JointTrajectory", "Controller",
    "make_controller", "simulate", "save_result", "load_result",
    "FlexarmError", "ArmFileError", "OptionError", "ModelError",
]
