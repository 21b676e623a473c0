"""Native kernel libraries (flexarm.native): the same results as Numba's dispatchers, bit for
bit; a warm `flexarm simulate` that loads neither Numba nor LLVM; a raising kernel that falls
back to Numba's exception; arguments the libraries do not take left to Numba.

The libraries are built into this source version's native folder (as a user's first run does);
the rest of the suite runs with them off (tests/conftest.py)."""

import contextlib
import io
import math

import numpy as np
import pytest

from flexarm import native
from flexarm.arm.examples import load_example
from flexarm.cli.main import main
from flexarm.control.plan import plan_run
from flexarm.engine.model import build_model
from flexarm.jit import njit
from flexarm.sim.simulate import simulate
from conftest import warm_run

pytestmark = pytest.mark.skipif(native.c_compiler() is None, reason="needs a C compiler")

CASE = ["simulate", "damaren1998", "--trajectory", "cycloidal", "--to", "90,90deg",
        "--duration", "5", "--t-end", "10", "--json"]



def _run(controller: str, method: str, engine: str = "engine"):
    model = build_model(load_example("damaren1998"))
    plan = plan_run(model, to=[math.pi / 2, math.pi / 2], duration=1.0, t_end=1.5,
                    controller=controller, method=method, rtol=1e-8)
    return simulate(model, plan.trajectory, plan.controller, engine=engine, **plan.settings)


@pytest.mark.parametrize("controller, method", [("joint-pd", "dopri5"), ("mu-tip", "radau"),
                                                ("feedforward", "auto")])
def test_a_native_run_equals_the_numba_run_bit_for_bit(natively, library_calls, controller,
                                                       method):
    with pytest.MonkeyPatch.context() as off:
        off.setenv("FLEXARM_NATIVE", "0")
        through_numba = _run(controller, method)
    _run(controller, method)                 # records what it ran without a library
    native.build_recorded()
    library_calls.clear()
    natively_run = _run(controller, method)
    assert library_calls and all(library_calls)
    # the same optimised code: every number identical, not merely close
    for name in ("t", "q", "v", "tau", "work", "dissipated", "kinetic", "elastic", "tip_xy",
                 "root_strain"):
        assert np.array_equal(getattr(natively_run, name), getattr(through_numba, name)), name


def test_a_warm_simulate_loads_neither_numba_nor_llvm(natively, tmp_path):
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(CASE) == 0
    native.build_recorded()
    status, loaded = warm_run(CASE, timeout=120)
    assert status == 0 and loaded == set()    # neither Numba, LLVM nor SciPy



def test_the_generated_engine_runs_natively_too(natively, library_calls):
    # the closed loop calls the arm's generated C functions by their addresses, integers of its
    # arguments: its native library gives the Numba dispatcher's numbers, and a warm process
    # on the generated engine loads neither Numba, LLVM nor SymEngine (only the C model's)
    pytest.importorskip("symengine")
    with pytest.MonkeyPatch.context() as off:
        off.setenv("FLEXARM_NATIVE", "0")
        through_numba = _run("mu-tip", "dopri5", "generated")
    _run("mu-tip", "dopri5", "generated")
    native.build_recorded()
    library_calls.clear()
    natively_run = _run("mu-tip", "dopri5", "generated")
    assert library_calls and all(library_calls)
    served = {key.split("'")[3] for key, library in native._LOADED.items() if library is not None}
    assert "integrate_arm" in served            # the closed loop itself, not only the rows
    for name in ("t", "q", "v", "tau", "work", "tip_xy"):
        assert np.array_equal(getattr(natively_run, name), getattr(through_numba, name)), name
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(CASE + ["--engine", "generated"]) == 0
    native.build_recorded()
    status, loaded = warm_run(CASE + ["--engine", "generated"], timeout=120)
    assert status == 0 and loaded == set()


@njit(native=True)
def _checked_root(x, out):
    out[-1] += 1.0                 # counts its calls, before it may raise
    if x < 0.0:
        raise ValueError("negative")
    out[0] = math.sqrt(x)
    return out[0]


def test_a_kernel_raising_in_its_library_raises_through_numba(natively, library_calls):
    out = np.zeros(2)
    _checked_root(4.0, out)                  # through Numba and recorded (unless built before)
    native.build_recorded()
    library_calls.clear()
    assert _checked_root(9.0, out) == 3.0 and out[0] == 3.0 and out[1] == 2.0
    with pytest.raises(ValueError, match="negative"):
        _checked_root(-1.0, out)
    assert library_calls == [True]     # the second call raised in the library, not in Numba:
    assert out[1] == 3.0               # counted once, as Numba alone does


def test_arguments_a_library_does_not_take_go_to_numba(natively, library_calls):
    fortran_ordered = np.asfortranarray(np.ones((3, 2)))
    assert native.describe(fortran_ordered) is None
    assert native.describe(np.ones(3, np.float32)) is None
    assert native.describe(("text",)) is None
    strided = np.zeros(4)[::2]
    assert native.describe(strided) is None
    assert _checked_root(4.0, strided) == 2.0 and strided[0] == 2.0   # Numba's answer
    assert strided[1] == 1.0
    assert library_calls == []


def test_switched_off_no_library_serves(monkeypatch, library_calls):
    monkeypatch.setenv("FLEXARM_NATIVE", "0")
    assert native.native_folder() is None
    assert native.call(_checked_root, (4.0, np.zeros(2))) is native.MISSING
    assert library_calls == []
