"""Fuzz the outputs, the extremes that validation accepts and the Python API (issue 15).

Beside tests/test_cli_fuzz.py (malformed arm files and options), this drives what lies around
the validation: the dynamics functions at any finite input, runs at extreme but accepted
options, and output paths of every kind. Each case must end in a result with no NaN anywhere
or in one flexarm error (one line, exit 2 from the command line); never a traceback, and never
past its budget. Hypothesis draws the cases; the whole file runs in well under a minute.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time

import numpy as np
import pytest
from test_cli import run as run_cli
from hypothesis import HealthCheck, given, settings, strategies as st

from flexarm.arm.examples import load_example
from flexarm.control.plan import plan_run
from flexarm.engine.dynamics import energy, forward_dynamics, mass_matrix, rnea
from flexarm.engine.model import build_model, make_data
from flexarm.errors import FlexarmError
from flexarm.files import TEMPORARY_PREFIX
from flexarm.sim.simulate import simulate
from flexarm.sim.summary import run_summary

def fuzz(examples: int):
    """Seeded (a failure reproduces), without a per-example deadline (the first run compiles)."""
    return settings(max_examples=examples, deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))

# any finite double, with the extremes weighted in
EXTREME = st.one_of(st.floats(allow_nan=False, allow_infinity=False),
                    st.sampled_from([0.0, 5e-324, -5e-324, 1e-300, 1e300, -1e300, 1.7e308, -1.7e308]))


@pytest.fixture(scope="module")
def damaren():
    return build_model(load_example("damaren1998"))


def all_finite(value) -> bool:
    """No NaN or infinity anywhere in a (nested) JSON-like value or array."""
    if isinstance(value, dict):
        return all(all_finite(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return all(all_finite(v) for v in value)
    if isinstance(value, (float, np.ndarray, np.floating)):
        return bool(np.all(np.isfinite(value)))
    return True


# ----------------------------------------------------------------------------- the Python API
@fuzz(150)
@given(data=st.data())
def test_dynamics_functions_return_finite_values_or_a_flexarm_error(damaren, data):
    nq, n = damaren.nq, damaren.n_links
    q, v, a = (np.array(data.draw(st.lists(EXTREME, min_size=nq, max_size=nq))) for _ in range(3))
    tau = np.array(data.draw(st.lists(EXTREME, min_size=n, max_size=n)))
    work = make_data(damaren)
    for call in (lambda: mass_matrix(damaren, work, q), lambda: rnea(damaren, work, q, v, a),
                 lambda: forward_dynamics(damaren, work, q, v, tau),
                 lambda: vars(energy(damaren, work, q, v))):
        try:
            value = call()
        except FlexarmError as error:
            assert "\n" not in str(error)
            continue
        assert all_finite(value if isinstance(value, np.ndarray) else list(value.values()))


# ----------------------------------------------------------------------------- extremes of a run
RUN_OPTIONS = st.fixed_dictionaries({
    "profile": st.sampled_from(["quintic", "step", "cycloidal"]),
    "to": st.lists(st.sampled_from([0.0, 1e-12, 1.0, -3.0, 1e3]), min_size=2, max_size=2),
    "duration": st.sampled_from([1e-6, 1e-3, 0.05, 1.0, 1e3]),
    "t_end": st.sampled_from([1e-6, 1e-3, 0.05, 0.2]),
    "controller": st.sampled_from(["none", "feedforward", "joint-pd", "mu-tip"]),
    "mu": st.sampled_from([0.0, 0.5, 1.0]),
    "bandwidth_hz": st.sampled_from([1e-3, 2.0, 1e4]),
    "rtol": st.sampled_from([1e-14, 1e-9, 1e-4, 0.1]),
    "method": st.sampled_from(["dopri5", "radau"]),
})


@fuzz(30)
@given(options=RUN_OPTIONS)
def test_runs_at_extreme_options_end_cleanly_within_their_budget(damaren, options):
    # the step budget bounds a segment, the wall-clock budget the run between segments: 2 s of
    # wall clock plus one segment of at most 20,000 steps (about 0.3 s here)
    started = time.perf_counter()
    try:
        plan = plan_run(damaren, **options)
        run = simulate(damaren, plan.trajectory, plan.controller, prescribed=plan.prescribed,
                       max_steps=20_000, max_wall_s=2.0, **plan.settings)
    except FlexarmError as error:
        assert "\n" not in str(error)
        return
    # compilation (a cold cache) is not the run's: jit_s is measured around it
    assert time.perf_counter() - started - run.meta["jit_s"] < 2.0 + 3.0
    for name in ("t", "q", "v", "tau", "work", "kinetic", "elastic", "tip_xy", "root_strain"):
        assert np.all(np.isfinite(getattr(run, name))), (name, run.status)
    summary = run_summary(damaren, run)
    json.dumps(summary, allow_nan=False)         # raises on a NaN or an infinity
    assert run.status == "ok" or run.status.startswith(("stopped at t = ", "diverged at t = "))


# ----------------------------------------------------------------------------- output paths
RIGID = "[[link]]\nlength = 0.5\nEI = 1.0\nmass = 0.2\nmodes = 0\n[link.tip]\nmass = 0.1\n"




NAMES = st.sampled_from(["run", "run file", "ré sultat", ".hidden", "a" * 200, "-dash",
                         "sub/run", "missing/run", "", "."])
SUFFIXES = st.sampled_from(["", ".h5", ".hdf5", ".csv", ".png", ".gif", ".txt", ".H5", "/"])


@fuzz(40)
@given(flag=st.sampled_from(["--out", "--csv"]), name=NAMES, suffix=SUFFIXES,
       existing=st.sampled_from([None, "file", "folder"]))
def test_any_output_path_is_written_or_refused_in_one_line(tmp_path_factory, flag, name, suffix,
                                                           existing):
    root = tmp_path_factory.mktemp("out")
    (root / "sub").mkdir()
    (root / "arm.toml").write_text(RIGID)
    target = str(root / f"{name}{suffix}")
    if existing == "file" and not os.path.exists(target) and os.path.isdir(os.path.dirname(target)):
        with contextlib.suppress(OSError):
            open(target, "w").close()
    elif existing == "folder":
        with contextlib.suppress(OSError):
            os.makedirs(target, exist_ok=True)
    rc, out, err = run_cli("simulate", str(root / "arm.toml"), "--controller", "none",
                           "--t-end", "0.01", "--json", flag, target)
    assert "Traceback" not in err
    if rc == 0:
        assert err == "" and os.path.isfile(target) and json.loads(out)["status"] == "ok"
        if flag == "--csv":
            table = np.loadtxt(target, delimiter=",", skiprows=2, ndmin=2)
            assert np.all(np.isfinite(table))
    else:
        assert rc == 2 and err.count("\n") == 1 and err.startswith(f"flexarm: {flag} "), err
    leftovers = [f for _, _, files in os.walk(root) for f in files if f.startswith(TEMPORARY_PREFIX)]
    assert leftovers == []


def test_summary_json_of_a_diverged_run_has_no_nan(tmp_path):
    # a stiff spin-up without geometric stiffening: the kept part is finite, and so is the JSON
    (tmp_path / "beam.toml").write_text("[[link]]\nlength = 10.0\nEI = 1.4e4\nmass = 12.0\nmodes = 3\n")
    rc, out, err = run_cli("simulate", str(tmp_path / "beam.toml"), "--trajectory", "spinup",
                           "--to", "6", "--duration", "15", "--t-end", "20", "--prescribe",
                           "--no-stiffening", "--dt", "0.05", "--json")
    assert rc == 2
    summary = json.loads(out)
    assert all_finite(summary) and not any(isinstance(v, float) and math.isnan(v)
                                           for v in summary.values())
