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


from importlib import import_module

# name -> module; resolved on first use (PEP 562) so that ``import flexarm`` stays light
_ENTRY_POINTS = {
    "ArmSpec": "flexarm.arm.spec", "load_arm": "flexarm.arm.spec", "loads_arm": "flexarm.arm.spec",
    "dump_arm": "flexarm.arm.spec", "load_example": "flexarm.arm.examples",
    "list_examples": "flexarm.arm.examples", "build_model": "flexarm.engine.model",
    "make_data": "flexarm.engine.model", "rnea": "flexarm.engine.dynamics",
    "mass_matrix": "flexarm.engine.dynamics", "bias_forces": "flexarm.engine.dynamics",
    "gravity_forces": "flexarm.engine.dynamics", "forward_dynamics": "flexarm.engine.dynamics",
    "energy": "flexarm.engine.dynamics", "linearize": "flexarm.linear", "modes": "flexarm.linear",
    "JointTrajectory": "flexarm.sim.trajectory", "Controller": "flexarm.sim.simulate",
    "simulate": "flexarm.sim.simulate", "save_result": "flexarm.sim.results",
    "load_result": "flexarm.sim.results", "make_controller": "flexarm.control",
    "FlexarmError": "flexarm.errors", "ArmFileError": "flexarm.errors",
    "OptionError": "flexarm.errors", "ModelError": "flexarm.errors",
}

__all__ = list(_ENTRY_POINTS)


def __getattr__(name: str):
    if name in _ENTRY_POINTS:
        value = getattr(import_module(_ENTRY_POINTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'flexarm' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
