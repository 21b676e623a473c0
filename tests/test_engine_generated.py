"""simulate(engine='generated'): the closed loop on the generated C forward dynamics.

The generated model is a second formulation of the arm's dynamics (Newton-Euler run over
symbols by SymEngine, simplified and compiled as C, flexarm.codegen), independent of the engine's
numeric recursive kernels; a run on it must retrace the engine's run."""

import shutil

import numpy as np
import pytest

from flexarm.arm.examples import load_example
from flexarm.cli.main import main
from flexarm.control.plan import plan_run
from flexarm.engine.model import build_model
from flexarm.errors import OptionError
from flexarm.sim.simulate import simulate

pytest.importorskip("symengine")
pytestmark = pytest.mark.skipif(not (shutil.which("cc") or shutil.which("gcc")),
                                reason="no C compiler")


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("FLEXARM_CACHE", str(tmp_path_factory.getbasetemp() / "codegen"))


def test_generated_engine_retraces_the_engine_on_damaren_mu_tip():
    # Damaren 1998 section 5: Table 1 arm, 0 -> (90, 90) deg, cycloidal T = 5 s, mu-tip PD;
    # the first 1.5 s (the fastest part of the move). At rtol 1e-10 both runs are converged far
    # below 1e-9 m; the two forward dynamics agree to ~1e-14 relative (test_codegen), so the
    # end effectors may differ by the integration error's sensitivity to that, not by 1e-9 m.
    model = build_model(load_example("damaren1998"))
    plan = plan_run(model, profile="cycloidal", to=np.radians([90.0, 90.0]), duration=5.0,
                    t_end=1.5, controller="mu-tip", rtol=1e-10, atol=1e-12)
    runs = {engine: simulate(model, plan.trajectory, plan.controller, engine=engine,
                             **plan.settings) for engine in ("engine", "generated")}
    engine, generated = runs["engine"], runs["generated"]
    assert engine.status == generated.status == "ok"
    assert generated.meta["engine"] == "generated"
    moved = np.linalg.norm(engine.tip_xy[-1, -1] - engine.tip_xy[0, -1])
    assert moved > 0.05     # the end effector has travelled: the comparison is not at rest
    assert np.abs(generated.tip_xy[-1, -1] - engine.tip_xy[-1, -1]).max() < 1e-9
    assert np.abs(generated.tau - engine.tau).max() < 1e-6


def test_unknown_engine_is_refused():
    model = build_model(load_example("damaren1998"))
    with pytest.raises(OptionError, match="^engine 'diesel'|^engine diesel: expected one of"):
        simulate(model, engine="diesel", t_end=0.01)


@pytest.mark.parametrize("example", ["gantry_beam", "mast_arm"])
def test_cli_refuses_generated_for_arms_codegen_refuses(example, capsys):
    # prismatic joint / root body / flexible base: the generator covers revolute chains only
    assert main(["simulate", "--example", example, "--engine", "generated", "--t-end", "0.01"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("flexarm: --engine generated: expected 'engine'")


def test_cli_runs_on_the_generated_engine(capsys):
    assert main(["simulate", "--example", "damaren1998", "--engine", "generated",
                 "--trajectory", "cycloidal", "--to", "90,90", "--duration", "5",
                 "--controller", "mu-tip", "--t-end", "0.2", "--json"]) == 0
    assert '"status": "ok"' in capsys.readouterr().out


def _random_rows(model, rng, rows):
    """Output rows x = (q, v, W, D): angles over the circle, deflections ~ 1 % of the length."""
    q = rng.uniform(-np.pi, np.pi, (rows, model.nq))
    for i in range(model.n_links):
        sl = model.elastic_slice(i)
        q[:, sl] = 0.01 * model.spec.links[i].length * rng.normal(size=(rows, sl.stop - sl.start))
    return np.hstack([q, rng.normal(size=(rows, model.nq)), np.zeros((rows, 2))])


@pytest.mark.parametrize("arm, kind, options", [
    ("damaren1998", "mu-tip", dict(mu=0.96)),
    ("morris_madani", "mu-tip", dict(mu=0.7)),                     # gravity, 2 links x 3 modes
    ("morris_madani", "joint-pd", dict(gravity_compensation=True)),
    ("morris_madani", "joint-pd", dict()),
    ("bascetta_prototype", "feedforward", dict()),
    ("morris_madani", "feedforward", dict()),        # + the flexible holding-torque table
])
def test_generated_control_law_equals_the_engines(arm, kind, options):
    # fa_control_law (generated: the controller's rigid model's inverse dynamics, the undeformed
    # arm's gravity torque and the mu-tip feedback derived over symbols in link frames) against
    # the engine's compiled law (numeric world-frame recursion and tip kinematics), both run by
    # the loop's own torques_along at random states and times of the move. Same sums in another
    # order: round-off of ~100 operations, 1e-15..1e-14 relative; 1e-12 is the brief's bound.
    from flexarm.sim.closed_loop import torques_along
    from flexarm.sim.simulate import generated_functions, generated_model, loop_args

    model = build_model(load_example(arm))
    plan = plan_run(model, to=[0.5, -0.4], duration=1.0, controller=kind, **options)
    generated = generated_model(model, plan.controller)
    on_engine = loop_args(model, plan.controller, plan.trajectory)
    on_generated = loop_args(model, plan.controller, plan.trajectory, None,
                             *generated_functions(generated))
    rng = np.random.default_rng(7)
    t, x = np.sort(rng.uniform(0.0, 1.2, 25)), _random_rows(model, rng, 25)
    tau_engine, tau_generated = np.empty((25, 2)), np.empty((25, 2))
    torques_along(t, x, on_engine, tau_engine)
    torques_along(t, x, on_generated, tau_generated)
    scale = np.abs(tau_engine).max()
    assert scale > 0.1          # the law acts (not a comparison of zeros)
    assert np.abs(tau_generated - tau_engine).max() < 1e-12 * scale, \
        np.abs(tau_generated - tau_engine).max() / scale


def test_generated_joint_pd_run_retraces_the_engine_under_gravity():
    # Morris & Madani's arm (vertical plane) from its static equilibrium, default joint PD with
    # the flexible holding-torque table and the rigid inverse dynamics: everything the
    # generated law and dynamics do under gravity; 0.5 s of a 1 s move at rtol 1e-10.
    model = build_model(load_example("morris_madani"))
    plan = plan_run(model, to=np.radians([30.0, -30.0]), duration=1.0, t_end=0.5,
                    controller="joint-pd", rtol=1e-10, atol=1e-12)
    runs = {engine: simulate(model, plan.trajectory, plan.controller, engine=engine,
                             **plan.settings) for engine in ("engine", "generated")}
    engine, generated = runs["engine"], runs["generated"]
    assert engine.status == generated.status == "ok"
    assert np.linalg.norm(engine.tip_xy[-1, -1] - engine.tip_xy[0, -1]) > 0.05
    assert np.abs(generated.tip_xy[-1, -1] - engine.tip_xy[-1, -1]).max() < 1e-9
    assert np.abs(generated.tau - engine.tau).max() < 1e-6


def test_run_file_names_the_engine(tmp_path, capsys):
    run = tmp_path / "run.toml"
    run.write_text('[integrator]\nengine = "generated"\nt_end = 0.05\n')
    assert main(["simulate", "--example", "damaren1998", "--run", str(run), "--json"]) == 0
    assert '"engine": "generated"' in capsys.readouterr().out
    run.write_text('[integrator]\nengine = "diesel"\n')
    assert main(["simulate", "--example", "damaren1998", "--run", str(run)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{run}: integrator.engine" in err[0] and "expected one of" in err[0]
    # a command-line --engine wins, and the file's value is still checked
    assert main(["simulate", "--example", "damaren1998", "--run", str(run), "--engine",
                 "engine"]) == 2
    assert "integrator.engine" in capsys.readouterr().err


@pytest.mark.parametrize("with_rigid", [True, False])
def test_generated_control_law_compiles_warning_free(tmp_path, with_rigid):
    # the C target with the law, with and without the controller's rigid model, is plain C99
    import subprocess

    from flexarm.codegen import generate
    from flexarm.control import rigid_model

    model = build_model(load_example("morris_madani"))
    generate(model, tmp_path, lagrange=False, control_law=True,
             rigid=rigid_model(model) if with_rigid else None)
    cc = shutil.which("cc") or shutil.which("gcc")
    res = subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-c",
                          str(tmp_path / "flexarm_model.c"), "-o", str(tmp_path / "m.o")],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    header = (tmp_path / "flexarm_model.h").read_text()
    assert "fa_control_law" in header and ("fa_rigid_inverse_dynamics" in header) == with_rigid


def test_a_c_call_with_arguments_other_than_the_prototypes_does_not_compile():
    # fa_forward_dynamics takes four arrays' addresses: a float where the last should be is a
    # typing error (the C function would read it as an address), not a silent call
    from numba import njit
    from numba.core.errors import TypingError
    from flexarm.sim.c_calls import call_forward_dynamics

    @njit
    def wrong(q):
        return call_forward_dynamics(0, q.ctypes.data, q.ctypes.data, q.ctypes.data, 1.0)

    with pytest.raises(TypingError, match="fa_forward_dynamics: expected an integer address"):
        wrong(np.zeros(2))

