"""Native kernel libraries (flexarm.native) on a spatial arm: every kernel a default spatial
`flexarm simulate` calls from Python builds, so that a warm spatial run loads neither Numba nor
LLVM; the native run equals the Numba run bit for bit; the post-processing rewritten with explicit
loops (so that it calls no BLAS) gives the energies and tips of the matrix formulas before it.

The libraries are built into this source version's native folder, as in tests/test_native.py;
the fixtures are tests/conftest.py's."""

import contextlib
import io
import math

import numpy as np
import pytest

from flexarm import native
from flexarm.arm.examples import load_example
from flexarm.cli.main import main
from flexarm.control.plan import plan_run
from flexarm.engine import spatial_layout as L
from flexarm.engine.spatial_model import build_spatial_model
from flexarm.engine.spatial_passes import joint_rate, position_pass, velocity_pass
from flexarm.sim.simulate import simulate
from flexarm.sim.spatial_simulate import spatial_rows
from conftest import warm_run

pytestmark = pytest.mark.skipif(native.c_compiler() is None, reason="needs a C compiler")

CASE = ["simulate", "spatial_waist", "--to", "30,20,10deg", "--duration", "1", "--t-end", "2",
        "--json"]


def _run():
    model = build_spatial_model(load_example("spatial_waist"))
    plan = plan_run(model, to=np.radians([30.0, 20.0, 10.0]), duration=1.0, t_end=1.2)
    return simulate(model, plan.trajectory, plan.controller, **plan.settings)


def test_a_native_spatial_run_equals_the_numba_run_bit_for_bit(natively, library_calls):
    with pytest.MonkeyPatch.context() as off:
        off.setenv("FLEXARM_NATIVE", "0")
        through_numba = _run()
    _run()                                   # records what it ran without a library
    native.build_recorded()
    unbuildable = [key for key, (file, _, _) in native.entries().items()
                   if file == "-" and "spatial" in key]
    assert unbuildable == []
    library_calls.clear()
    natively_run = _run()
    assert library_calls and all(library_calls)
    # the same optimised code (planning, integration, post-processing): identical numbers
    for name in ("t", "q", "v", "tau", "work", "dissipated", "kinetic", "elastic",
                 "gravitational", "tip_xy", "tip_rigid_xy", "root_strain"):
        assert np.array_equal(getattr(natively_run, name), getattr(through_numba, name)), name


def test_a_warm_spatial_simulate_loads_neither_numba_nor_llvm(natively):
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(CASE) == 0
    native.build_recorded()
    status, loaded = warm_run(CASE, timeout=300)
    assert status == 0 and not loaded & {"numba", "llvmlite"}


def _matrix_formulas(model, work, q, v):
    """Energies (T, V_e, V_g) and the link tips (n, 3) by the matrix products of the energy's
    definition (docs/spatial.md section 7, the kernels' code before their loops were written
    out), from the compiled passes' frames and velocities."""
    m = model.arrays
    position_pass(m, work, q)
    velocity_pass(m, work, q, v)
    g = m.glob[[L.GRAVITY_X, L.GRAVITY_Y, L.GRAVITY_Z]]
    complete = m.glob[L.COMPLETE_MOTOR] > 0.5
    T = Ve = Vg = 0.0
    for i in range(m.ints.shape[0]):
        ne, q0 = m.ints[i, L.NE], m.ints[i, L.Q0]
        x = np.concatenate([work.w[i], work.v[i], v[q0:q0 + ne]])
        T += 0.5 * x @ work.body[i, :6 + ne, :6 + ne] @ x
        T += 0.5 * m.tip_mass[i] * work.v_tip[i] @ work.v_tip[i]
        T += 0.5 * work.w_tip[i] @ work.tip_I[i] @ work.w_tip[i]
        rotor = work.psi_dot[i] if complete else m.gear_ratio[i] * joint_rate(m, i, v)
        T += 0.5 * m.rotor_inertia[i] * rotor ** 2
        Ve += 0.5 * q[q0:q0 + ne] @ m.K[i, :ne, :ne] @ q[q0:q0 + ne]
        tip = work.p[i] + work.R[i] @ work.d[i]
        Vg -= g @ (work.link_mass[i] * work.p[i] + work.R[i] @ work.first_moment[i])
        Vg -= m.tip_mass[i] * g @ tip
    n = model.n_links
    tips = work.p[:n] + np.einsum("ijk,ik->ij", work.R[:n], work.d[:n])
    return np.array([T, Ve, Vg]), tips


def test_the_loops_give_the_matrix_formulas_energies_and_tips():
    model = build_spatial_model(load_example("spatial_waist"))
    n, nq = model.n_links, model.nq
    rng = np.random.default_rng(14)
    x = np.zeros((6, 2 * nq + 2))
    x[:, :n] = rng.uniform(-math.pi, math.pi, (6, n))
    x[:, n:nq] = 0.02 * rng.standard_normal((6, nq - n))        # a few cm of tip deflection
    x[:, nq: 2 * nq] = rng.standard_normal((6, nq))
    energies, tips, rigid = spatial_rows(model, x)
    work = L.make_work(n, max(model.max_elastic, 1))
    for k in range(x.shape[0]):
        q, v = x[k, :nq].copy(), x[k, nq: 2 * nq].copy()
        expected, expected_tips = _matrix_formulas(model, work, q, v)
        # the same products summed in another order: round-off only (a few ulps of the
        # largest term; 1e-12 of the energy scale leaves a thousand ulps to spare)
        scale = np.abs(expected).max()
        assert np.allclose(energies[k], expected, rtol=0.0, atol=1e-12 * scale)
        assert np.allclose(tips[k], expected_tips, rtol=0.0, atol=1e-12 * model.arrays.length.sum())
        q[n:] = 0.0
        _, rigid_tips = _matrix_formulas(model, work, q, v)
        assert np.allclose(rigid[k], rigid_tips, rtol=0.0, atol=1e-12 * model.arrays.length.sum())
