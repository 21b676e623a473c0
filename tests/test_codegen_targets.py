"""The FMU (simulated by FMPy) and the Simulink S-function (compiled against a stub) targets."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("symengine")

from flexarm.engine import dynamics as dyn  # noqa: E402
from flexarm.codegen import generate  # noqa: E402
from flexarm.arm.examples import load_example  # noqa: E402
from flexarm.engine.kinematics import end_effector  # noqa: E402
from flexarm.engine.model import build_model, make_data  # noqa: E402

CC = shutil.which("cc") or shutil.which("gcc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler")
STUB = Path(__file__).parent / "data" / "sfunction_stub"


@pytest.fixture(scope="module")
def gravity_arm():
    """Morris & Madani: vertical plane (gravity), 2 links x 3 modes, a motor and a payload."""
    return build_model(load_example("morris_madani"))


@needs_cc
def test_fmu_falls_like_flexarm_simulate(gravity_arm, tmp_path):
    """Zero torque, from rest, undeformed, under gravity for 0.5 s: the FMU integrated by FMPy
    (model exchange with CVODE; co-simulation with its own RK4 substeps of 1e-4 s) must end
    where flexarm's own simulate (dopri5, rtol 1e-9) ends. Both integrators are far tighter
    than the 1e-6 m asked (measured: 1e-11 m ME, 5e-11 m CS)."""
    fmpy = pytest.importorskip("fmpy")
    from flexarm.sim.simulate import simulate
    fmu = generate(gravity_arm, tmp_path, target="fmu", lagrange=False)["files"][-1]
    ref = simulate(gravity_arm, t_end=0.5).tip_xy[-1, -1]
    me = fmpy.simulate_fmu(fmu, stop_time=0.5, relative_tolerance=1e-10, output_interval=0.01,
                           fmi_type="ModelExchange", output=["ee.x", "ee.y"])
    cs = fmpy.simulate_fmu(fmu, stop_time=0.5, output_interval=0.01, fmi_type="CoSimulation",
                           output=["ee.x", "ee.y"])
    for res in (me, cs):
        assert res["time"][-1] == pytest.approx(0.5)
        assert np.hypot(res["ee.x"][-1] - ref[0], res["ee.y"][-1] - ref[1]) < 1e-6
    # it has fallen: the tip moved by centimetres, so the comparison is not of two rest states
    start = end_effector(gravity_arm, np.concatenate([gravity_arm.spec.initial_theta or [0, 0],
                                                      np.zeros(gravity_arm.nq - 2)]))
    assert np.hypot(*(ref - start)) > 0.01


@needs_cc
def test_fmu_description_is_valid_and_lists_the_outputs(gravity_arm, tmp_path):
    fmpy = pytest.importorskip("fmpy")
    fmu = generate(gravity_arm, tmp_path, target="fmu", lagrange=False)["files"][-1]
    md = fmpy.read_model_description(fmu, validate=True)
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert {"theta1", "theta2", "q1.1", "rate.theta1", "rate.q2.3", "ee.x", "ee.y"} <= outputs
    assert [v.name for v in md.modelVariables if v.causality == "input"] == ["tau1", "tau2"]
    assert len(md.derivatives) == 2 * gravity_arm.nq
    res = subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-c",
                          "fmu_glue.c", "-o", "glue.o"], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_generate_rejects_an_unknown_target(gravity_arm, tmp_path):
    from flexarm.errors import OptionError
    with pytest.raises(OptionError, match="target vhdl: expected one of c, fmu, sfunction"):
        generate(gravity_arm, tmp_path, target="vhdl")


DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "flexarm_sfun.c"
int main(int argc, char **argv)
{
    SimStruct s = {0};
    double x[NX], dx[NX], tau[FA_N_LINKS], q[FA_NQ], v[FA_NQ], ee[2], x0[NX];
    mxArray empty = {0, NULL}, given = {NX, x0};
    int i;
    if (argc != 1 + NX + FA_N_LINKS) return 3;
    for (i = 0; i < NX; i++) x0[i] = atof(argv[1 + i]);
    for (i = 0; i < FA_N_LINKS; i++) { tau[i] = atof(argv[1 + NX + i]); s.in_ptrs[i] = &tau[i]; }
    s.n_params_given = 1; s.params[0] = &empty; s.x = x; s.dx = dx;
    s.out[0] = q; s.out[1] = v; s.out[2] = ee;
    mdlInitializeSizes(&s);
    mdlInitializeSampleTimes(&s);
    printf("%d %d %d %d %d\n", s.n_cont, s.in_width[0], s.out_width[0], s.out_width[2], s.feedthrough[0]);
    mdlInitializeConditions(&s);
    for (i = 0; i < NX; i++) printf("%.17g ", x[i]);
    printf("\n");
    s.params[0] = &given;
    mdlInitializeConditions(&s);
    mdlDerivatives(&s);
    mdlOutputs(&s, 0);
    mdlTerminate(&s);
    for (i = 0; i < NX; i++) printf("%.17g ", dx[i]);
    printf("\n%.17g %.17g\n%s\n", ee[0], ee[1], s.error ? s.error : "ok");
    return 0;
}
"""


@needs_cc
def test_sfunction_compiles_against_the_stub_and_runs(gravity_arm, tmp_path):
    generate(gravity_arm, tmp_path, target="sfunction", lagrange=False)
    (tmp_path / "driver.c").write_text(DRIVER)
    res = subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-I", str(STUB),
                          "driver.c", "-o", "driver", "-lm"], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    model, nq = gravity_arm, gravity_arm.nq
    rng = np.random.default_rng(5)
    q = np.concatenate([rng.uniform(-2, 2, 2), 0.005 * rng.normal(size=nq - 2)])
    v, tau = rng.normal(size=nq), rng.normal(size=2)
    args = [repr(float(x)) for x in np.concatenate([q, v, tau])]
    lines = subprocess.run([str(tmp_path / "driver"), *args], capture_output=True, text=True,
                           check=True).stdout.splitlines()
    assert lines[0].split() == [str(2 * nq), "2", str(nq), "2", "0"]
    start = np.array(lines[1].split(), float)
    assert np.array_equal(start, np.concatenate([model.spec.initial_theta, np.zeros(2 * nq - 2)]))
    dx = np.array(lines[2].split(), float)
    acc = dyn.forward_dynamics(model, make_data(model), q, v, tau)
    assert np.array_equal(dx[:nq], v)
    # forward dynamics: round-off ~ eps kappa(M) on both sides (see test_codegen)
    assert np.max(np.abs(dx[nq:] - acc)) < 1e-10 * np.max(np.abs(acc))
    assert np.max(np.abs(np.array(lines[3].split(), float) - end_effector(model, q))) < 1e-14
    assert lines[4] == "ok"
