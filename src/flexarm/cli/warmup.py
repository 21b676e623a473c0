"""``flexarm warmup``: compile every kernel ahead into the disk cache (for images and CI caches),
so that the first real run of a fresh install starts as fast as later ones."""

from __future__ import annotations

import sys
import time

from flexarm.cli.text import format_table, out

__all__ = ["register"]

WARMUP_EPILOG = """\
examples:
  flexarm warmup

Runs each compiled path once on the bundled Damaren 1998 arm: the dynamics kernels, the closed
loop under Dormand-Prince and under Radau (with every controller), the post-processing, the
linear analysis, and the modal batch of `flexarm sweep` (so that its workers load it too); and
the spatial closed loop on the bundled spatial arm (spatial_waist). Where the codegen extra
(SymEngine) and a C compiler are present it also builds the closed loop of `simulate --engine
generated` (the compiled loop serves every arm; each arm's C model is still generated on its
first run, in about a second); where they are not, it says which is missing and skips that
stage. Last it builds the native libraries of the entry kernels those runs called (a C compiler
needed), which later processes call without loading Numba at all.
"""


def register(add, arm_args) -> None:
    """Add ``warmup`` to the parser."""
    add("warmup", "compile every kernel ahead (for images and CI caches)", WARMUP_EPILOG,
        command_warmup, docs=("simulation", "codegen"))


def _stages():
    """(name, work) pairs; each work compiles (or loads) one group of kernels."""
    import numpy as np

    from flexarm.arm.examples import load_example
    from flexarm.control.plan import plan_run
    from flexarm.engine.dynamics import energy, forward_dynamics, mass_matrix, rnea
    from flexarm.engine.model import build_model, make_data
    from flexarm.linear import modes
    from flexarm.sim.simulate import simulate
    from flexarm.studies.sweep_modal import modal_batch

    model = build_model(load_example("damaren1998"))
    data = make_data(model)
    q = np.zeros(model.nq)

    def dynamics():
        rnea(model, data, q, q, q)
        mass_matrix(model, data, q)
        forward_dynamics(model, data, q, q, np.zeros(model.n_links))
        energy(model, data, q, q)

    def run(*methods, engine="engine"):
        def work():
            for method in methods:
                for kind in ("none", "feedforward", "joint-pd", "mu-tip"):
                    plan = plan_run(model, to=[0.1, 0.1], duration=0.01, t_end=0.01,
                                    controller=kind, method=method, rtol=1e-4)
                    simulate(model, plan.trajectory, plan.controller, engine=engine,
                             **plan.settings)
        return work

    def spatial():
        from flexarm.engine.spatial_model import build_spatial_model

        arm = build_spatial_model(load_example("spatial_waist"))
        for method in ("dopri5", "radau"):
            for kind in ("none", "joint-pd", "mu-tip"):
                plan = plan_run(arm, to=[0.1, 0.1, 0.1], duration=0.01, t_end=0.001,
                                controller=kind, method=method, rtol=1e-4)
                simulate(arm, plan.trajectory, plan.controller, **plan.settings)

    stages = [("dynamics kernels", dynamics), ("closed loop, dopri5", run("dopri5")),
              ("closed loop, radau", run("radau")),
              ("spatial closed loop, dopri5 and radau", spatial),
              ("linear analysis", lambda: modes(model, [0.0, 1.0])),
              ("modal sweep kernel", lambda: modal_batch(model, [[0.0, 1.0]]))]
    missing = _generated_engine_missing()
    generated = "closed loop, --engine generated"
    stages.append((generated, run("dopri5", "radau", engine="generated")) if missing is None
                  else (f"{generated}: skipped, {missing}", None))
    stages.append(_native_stage())
    return stages


def _native_stage():
    """The native libraries of the entry kernels the stages above ran (flexarm.native)."""
    from flexarm import native

    name = "native libraries of the entry kernels"
    if native.native_folder() is None:
        return f"{name}: skipped, FLEXARM_NATIVE=0 or no cache folder", None
    if native.c_compiler() is None:
        return f"{name}: skipped, needs a C compiler (set CC or install cc)", None
    return name, native.build_recorded


def _generated_engine_missing() -> str | None:
    """Why the generated engine cannot be built here (None: it can)."""
    from importlib.util import find_spec

    from flexarm.codegen.c_target import compiler
    from flexarm.errors import OptionError

    if find_spec("symengine") is None:
        return "needs the codegen extra (pip install 'flexarm[codegen]')"
    try:
        compiler()
    except OptionError:
        return "needs a C compiler (set CC or install cc)"
    return None


def command_warmup(args) -> int:
    rows = []
    started = time.perf_counter()
    for name, work in _stages():
        sys.stderr.write(f"flexarm warmup: {name}{' ...' if work else ''}\n")
        sys.stderr.flush()
        t0 = time.perf_counter()
        if work is not None:
            work()
        rows.append([name, time.perf_counter() - t0])
    rows.append(["total", time.perf_counter() - started])
    out(format_table(["stage", "seconds"], rows))
    return 0
