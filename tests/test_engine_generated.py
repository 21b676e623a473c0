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
