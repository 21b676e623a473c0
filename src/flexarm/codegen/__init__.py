"""Generated models (FLEXROB style, Bascetta et al.): the arm's dynamics derived over symbols by
the recursive Newton-Euler formulation, simplified, counted and emitted as C, an FMI 2.0 FMU or a
Simulink C MEX S-function (docs/codegen.md).

Deriving needs the optional extra ``flexarm[codegen]`` (SymEngine); :func:`load` of a generated
C directory needs only a C compiler.

    from flexarm.codegen import generate, load
    summary = generate(model, "out/", target="c")      # files, operation counts, timings
    cm = load("out/")                                   # compiled, ctypes-backed
    cm.forward_dynamics(q, v, tau)
"""

from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

from flexarm.errors import OptionError

__all__ = ["generate", "load", "derive", "compiled_model", "TARGETS", "LAGRANGE_MAX_NQ"]

TARGETS = ("c", "fmu", "sfunction")

LAGRANGE_MAX_NQ = 12
"""The plain Euler-Lagrange expansion (for its operation count) grows like nq^4 sin/cos products:
~15 s at nq = 12 (3 links x 3 modes); larger arms report it as skipped."""


def derive(model, functions=None, control_law: bool = False, rigid=None):
    """The straight-line code of every function of ``model`` (:class:`symbolic.Derivation`),
    and with ``control_law`` the pieces of the controller law (``rigid``: the controller's
    rigid model, for its inverse dynamics; see :func:`generate`)."""
    try:
        from . import symbolic as _d
    except ImportError as exc:
        if "symengine" not in str(exc):
            raise
        raise OptionError("symengine", "not installed",
                          "deriving a model needs it: pip install 'flexarm[codegen]'") from None
    functions = tuple(functions or _d.FUNCTIONS)
    if control_law:
        functions += tuple(f for f in _d.CONTROL_FUNCTIONS
                           if f != "rigid_inverse_dynamics" or rigid is not None)
    return _d.derive(model, functions, rigid=rigid)


def load(directory, cflags=None):
    """Build (where needed) and load a generated C directory: :class:`c_target.CompiledModel`
    (``cflags``: compiler flags, default ``c_target.default_flags`` of the source's size)."""
    from flexarm.codegen.c_target import load as _load
    return _load(directory, cflags)


def generate(model, out_dir, target: str = "c", lagrange: bool = True,
             control_law: bool = False, rigid=None) -> dict:
    """Derive ``model``'s functions and write ``target`` into ``out_dir``.

    Parameters
    ----------
    model : flexarm.model.Model
    out_dir : path
    target : {'c', 'fmu', 'sfunction'}
        'c' always; 'fmu' also builds ``<name>.fmu`` (FMI 2.0 model exchange and co-simulation);
        'sfunction' also writes the C MEX S-function source.
    lagrange : bool
        Also count the plain Euler-Lagrange expansion (arms with nq <= LAGRANGE_MAX_NQ).
    control_law : bool
        Also generate the controller law of a closed loop (``fa_control_law``: joint PD with
        the undeformed arm's gravity torque, Damaren's mu-tip feedback; docs/codegen.md
        section 9).
    rigid : flexarm.model.Model or None
        With ``control_law``: the controller's rigid model (``flexarm.control.rigid_model``),
        whose inverse dynamics along the reference the law adds (None: a law without it).

    Returns
    -------
    dict
        ``files``, ``ops`` (per function), ``plain_lagrange`` (inverse dynamics ops or None),
        ``flexrob`` (:func:`flexrob.flexrob_comparison`: the published figures beside ours for
        the paper's model), ``derive_s``, ``total_s``.
    """
    if target not in TARGETS:
        raise OptionError("target", target, f"expected one of {', '.join(TARGETS)}")
    if Path(out_dir).exists() and not Path(out_dir).is_dir():
        raise OptionError("out_dir", str(out_dir), "expected a folder (it is a file)")
    from flexarm.codegen.c_target import write_c
    from flexarm.codegen.flexrob import flexrob_comparison

    t0 = time.perf_counter()
    d = derive(model, control_law=control_law, rigid=rigid)
    derive_s = time.perf_counter() - t0
    options = {"geometric_stiffening": model.geometric_stiffening, "motor_model": model.motor_model}
    files = write_c(d, out_dir, options)
    if target == "fmu":
        from flexarm.codegen.fmu import write_fmu
        files.append(write_fmu(d, out_dir))
    elif target == "sfunction":
        from flexarm.codegen.sfunction import write_sfunction
        files.append(write_sfunction(d, out_dir))
    el = None
    if lagrange and model.nq <= LAGRANGE_MAX_NQ:
        from flexarm.codegen.lagrange_count import lagrange_ops
        el = {"inverse_dynamics": lagrange_ops(model).as_dict()}
    return {"arm": model.spec.name, "target": target, "nq": model.nq, "n_links": model.n_links,
            "options": options, "files": [str(f) for f in files],
            "ops": {k: c.ops.as_dict() for k, c in d.codes.items()},
            "plain_lagrange": el,
            "flexrob": flexrob_comparison(),
            "derive_s": derive_s, "derive_s_per_function": dict(d.seconds),
            "total_s": time.perf_counter() - t0}


def _cache_key(model, rigid) -> str:
    """Hash of everything the generated code depends on: the arm, the options, the controller's
    rigid model, the version and the generator's source."""
    from .. import __version__
    from flexarm.arm.spec import dump_arm
    here = Path(__file__).parent
    parts = [dump_arm(model.spec), str(model.geometric_stiffening), model.motor_model,
             __version__] + [(here / f).read_text() for f in ("symbolic.py", "c_target.py")]
    if rigid is not None:
        parts += [dump_arm(rigid.spec), rigid.motor_model]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:20]


def compiled_model(model, cache_dir=None, rigid=None):
    """The C target of ``model`` with its controller law (``rigid``: the controller's rigid
    model, or None), generated and compiled once per arm and options, then taken from the
    cache (``cache_dir``, default $FLEXARM_CACHE or ~/.cache/flexarm/codegen).

    Returns
    -------
    CompiledModel
        Its ``address(name)`` gives the compiled functions to the closed loop
        (:func:`flexarm.sim.simulate.generated_functions`); ``forward_dynamics_cfunc()`` and
        ``control_law_cfunc()`` give them as ctypes functions, for a user's own @njit loops.
    """
    root = Path(cache_dir or os.environ.get("FLEXARM_CACHE")
                or Path.home() / ".cache" / "flexarm" / "codegen")
    folder = root / _cache_key(model, rigid)
    if not (folder / "model.json").is_file():
        generate(model, folder, target="c", lagrange=False, control_law=True, rigid=rigid)
    return load(folder)
