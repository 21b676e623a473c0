"""flexarm sweep: the parameter grammar, the arm-file addressing, sweep points against single
`flexarm modes` / `simulate` runs, the Latin hypercube, and the Dask execution (resume after an
interruption, a killed worker)."""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("pandas")
pytest.importorskip("pyarrow")

from flexarm.arm.examples import load_example  # noqa: E402
from flexarm.arm.spec import save_arm  # noqa: E402
from flexarm.cli.main import main  # noqa: E402
from flexarm.errors import ArmFileError, OptionError  # noqa: E402
from flexarm.studies.sweep import (Parameter, design_points, evaluate_points,  # noqa: E402
                                   make_sweep, parse_parameter, point_spec)

DAMAREN = load_example("damaren1998")
MODAL = ["frequencies", "j_alpha", "passivity_margin"]
SHORT_RUN = "--trajectory cycloidal --to 30,30deg --duration 0.4 --t-end 0.5 --controller mu-tip --dt 0.005"


def cli(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


# --------------------------------------------------------------------------------------------
# the grammar
# --------------------------------------------------------------------------------------------
def test_parameter_specs():
    p = parse_parameter("theta2=0:180deg:37")
    assert p.kind == "configuration" and len(p.values) == 37
    np.testing.assert_allclose(p.values[18], np.pi / 2, rtol=1e-15)       # 90 deg in the middle
    m = parse_parameter("link[2].tip.mass=0.1:10:log:50")
    assert m.kind == "arm" and m.log and len(m.values) == 50
    np.testing.assert_allclose(np.diff(np.log(m.values)), np.log(100) / 49, rtol=1e-12)
    assert parse_parameter("mu=0.5,0.96").values == (0.5, 0.96)
    assert parse_parameter("payload.mass=0.2").values == (0.2,)
    lhs = parse_parameter("link[*].motor.rotor_inertia=1e-6:1e-4:log")
    assert not lhs.values and (lhs.low, lhs.high, lhs.log) == (1e-6, 1e-4, True)


@pytest.mark.parametrize("text, fragment", [
    ("theta2", "expected NAME=SPEC"), ("link[0].tip.mass=1", "expected NAME as thetaK"),
    ("theta2=0:1:x", "COUNT"), ("link[1].mass=-1:2:log:3", "> 0 on a log scale"),
    ("theta2=a:b:3", "expected numbers")])
def test_bad_parameters_name_the_parameter_in_one_line(text, fragment):
    with pytest.raises(OptionError, match=fragment) as info:
        parse_parameter(text)
    assert info.value.option == "parameters" and "\n" not in str(info.value)


def test_arm_keys_reach_one_link_or_every_link_and_are_validated():
    sweep = make_sweep(DAMAREN, ["link[2].tip.mass=2.5", "theta2=90deg"], MODAL)
    spec = point_spec(sweep, {"link[2].tip.mass": 2.5})
    assert (spec.links[0].tip.mass, spec.links[1].tip.mass) == (1.0, 2.5)
    both = point_spec(sweep, {"link[*].motor.rotor_inertia": 0.01})
    assert [link.motor.rotor_inertia for link in both.links] == [0.01, 0.01]
    with pytest.raises(ArmFileError, match=r"link\[2\]\.tip\.mas .*unknown key"):
        make_sweep(DAMAREN, ["link[2].tip.mas=1"], MODAL)
    with pytest.raises(ArmFileError, match=r"link\[1\]\.mass"):      # the arm file's own rule
        make_sweep(DAMAREN, ["link[1].mass=-1"], MODAL)
    with pytest.raises(OptionError, match="this arm has 2"):
        make_sweep(DAMAREN, ["link[3].mass=1"], MODAL)
    with pytest.raises(OptionError, match="theta1..theta2"):
        make_sweep(DAMAREN, ["theta3=0:1:3"], MODAL)


def test_latin_hypercube_puts_one_point_in_each_stratum():
    sweep = make_sweep(DAMAREN, ["link[*].tip.mass=0.1:10:log", "theta2=0:180deg"], MODAL,
                       design="lhs", samples=40, seed=3)
    points = design_points(sweep)
    # McKay's design: the 40 points fall one per 1/40 stratum of each (log-)range
    u_mass = np.log(points["link[*].tip.mass"] / 0.1) / np.log(100)
    u_theta = points["theta2"] / np.pi
    for u in (u_mass, u_theta):
        assert sorted(np.floor(40 * u).astype(int)) == list(range(40))
    assert design_points(sweep).equals(points)                     # the seed fixes it


# --------------------------------------------------------------------------------------------
# a sweep point is the single analysis
# --------------------------------------------------------------------------------------------
def test_sweep_point_equals_flexarm_modes(tmp_path):
    sweep = make_sweep(DAMAREN, ["link[2].tip.mass=0.3,3.0", "theta2=40,120deg"], MODAL)
    table = evaluate_points(sweep, design_points(sweep))
    arm = tmp_path / "heavy.toml"
    links = (DAMAREN.links[0], replace(DAMAREN.links[1], tip=replace(DAMAREN.links[1].tip, mass=3.0)))
    save_arm(replace(DAMAREN, links=links), arm)
    rc, out, err = cli("modes", str(arm), "--theta", "0,120deg", "--json")
    assert rc == 0, err
    single = json.loads(out)
    row = table[(table["link[2].tip.mass"] == 3.0)
                & np.isclose(table["theta2"], np.radians(120))].iloc[0]
    # the compiled batch (Cholesky + eigh) against scipy.linalg.eigh in modes: round-off
    np.testing.assert_allclose([row[f"f{a}_hz"] for a in range(1, 5)], single["frequencies_hz"], rtol=1e-11)
    np.testing.assert_allclose([row[f"j_alpha{a}"] for a in range(1, 5)], single["j_alpha"], rtol=1e-8)


def test_damaren_figure_2_from_a_sweep_equals_the_affine_jalpha_sweep():
    from flexarm import linear as fl

    arm = fl.damaren_arm(10.0)
    ratios = np.geomspace(0.1, 1000.0, 9)
    masses = tuple(float(r) * arm.links[0].mass for r in ratios)
    sweep = make_sweep(arm, [Parameter("link[*].tip.mass", values=masses)], ["j_alpha", "frequencies"])
    table = evaluate_points(sweep, design_points(sweep))
    # a model built per point (sweep) against M(p) = M(0) + p (M(1) - M(0)) (jalpha_sweep); rho_a
    # is a difference of O(1) terms, so J_alpha agrees to ~1e-10 absolute
    reference = fl.jalpha_sweep(arm, "mass_ratio", ratios)
    assert reference.method == "affine"
    np.testing.assert_allclose(table.filter(like="j_alpha").to_numpy(), reference.j_alpha, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(table.filter(like="_hz").to_numpy(), reference.frequencies_hz, rtol=1e-9)


def test_passivity_margin_is_the_coefficient_condition_of_positive_real():
    from flexarm import linear as fl
    from flexarm.engine.model import build_model

    sweep = make_sweep(DAMAREN, ["theta2=30,90,150deg"], ["passivity_margin"], mu=0.5)
    table = evaluate_points(sweep, design_points(sweep))
    model = build_model(DAMAREN)
    for theta2, margin in zip(table["theta2"], table["passivity_margin"]):
        pr = fl.positive_real(fl.transfer_matrix(model, (0.0, theta2), 0.5))
        # eq. 11 per mode, computed by linear.transfer from its own eigenvectors
        assert margin == pytest.approx(pr.coefficient_margin.min(), rel=1e-7, abs=1e-12)


def test_gravity_arm_takes_the_per_point_path_and_matches_modes():
    from flexarm import linear as fl
    from flexarm.engine.model import build_model

    arm = load_example("morris_madani")
    sweep = make_sweep(arm, ["theta2=-45,45deg"], ["frequencies"])
    table = evaluate_points(sweep, design_points(sweep))
    single = fl.modes(build_model(arm), (arm.initial_theta[0], np.radians(45)))
    np.testing.assert_allclose(table.filter(like="_hz").iloc[1], single.frequencies_hz, rtol=1e-12)


def test_sweep_run_metrics_equal_flexarm_simulate():
    rc, out, err = cli("simulate", "damaren1998", *SHORT_RUN.split(), "--mu", "0.5", "--json")
    assert rc == 0, err
    single = json.loads(out)
    rc, out, err = cli("sweep", "damaren1998", "--param", "mu=0.5", "--metric",
                       "peak_tip_deflection,energy_error,final_error,settling_time",
                       "--simulate", SHORT_RUN, "--workers", "1", "--json")
    assert rc == 0, err
    row = json.loads(out)["rows"][0]
    # the same plan and integration: identical to the last bit
    assert row["peak_tip_deflection_m"] == single["max_tip_deflection_m"]
    assert row["energy_error_rms_percent"] == single["energy_error_rms_percent"]
    # final error against the rigid arm at the target, from simulate's own end point
    target = 0.5 * np.array([np.cos(np.radians(30)) + np.cos(np.radians(60)),
                             np.sin(np.radians(30)) + np.sin(np.radians(60))])
    assert row["final_error_m"] == pytest.approx(np.linalg.norm(np.subtract(single["final_tip_xy_m"], target)),
                                                 rel=1e-9)


def test_cli_errors_are_one_line():
    for argv, fragment in ((["--param", "theta2=0:1", "--metric", "j_alpha"], "--param"),
                           (["--param", "theta2=0:1:3", "--metric", "speed"], "--metric speed"),
                           (["--param", "theta2=0:1:3", "--metric", "final_error"], "--simulate"),
                           (["--param", "theta2=0:1:3", "--metric", "final_error", "--simulate", "--to 1,2,3"], "--to")):
        rc, out, err = cli("sweep", "damaren1998", *argv)
        assert rc == 2 and err.count("\n") == 1 and fragment in err, err


def test_to_dataset_puts_each_point_at_its_coordinates():
    pytest.importorskip("xarray")
    from flexarm import linear as fl
    from flexarm.engine.model import build_model
    from flexarm.studies.sweep_run import to_dataset

    sweep = make_sweep(DAMAREN, ["theta1=0,30deg", "theta2=20:160deg:3", "mu=0.5"], MODAL)
    table = evaluate_points(sweep, design_points(sweep)).iloc[::-1]     # any row order
    dataset = to_dataset(sweep, table)
    assert dict(dataset.sizes) == {"theta1": 2, "theta2": 3}          # the fixed mu is no dimension
    np.testing.assert_allclose(dataset["theta2"], np.radians([20, 90, 160]))
    assert (dataset["status"] == "ok").all() and float(dataset["mu"].min()) == 0.5
    model = build_model(DAMAREN)
    for theta1 in np.radians([0, 30]):
        for theta2 in np.radians([20, 90, 160]):
            # each cell against its own modal analysis (scipy's eigh in flexarm.linear.modes, not
            # the sweep's Cholesky batch): round-off, as in test_sweep_point_equals_flexarm_modes
            single = fl.modes(model, (theta1, theta2))
            cell = dataset.sel(theta1=theta1, theta2=theta2)
            np.testing.assert_allclose([float(cell[f"f{a}_hz"]) for a in range(1, 5)],
                                       single.frequencies_hz, rtol=1e-11)
            np.testing.assert_allclose([float(cell[f"j_alpha{a}"]) for a in range(1, 5)],
                                       single.j_alpha, rtol=1e-8)
    lhs = make_sweep(DAMAREN, ["theta2=0:180deg"], ["frequencies"], design="lhs", samples=4)
    with pytest.raises(OptionError, match="grid design"):
        to_dataset(lhs, evaluate_points(lhs, design_points(lhs)))


# --------------------------------------------------------------------------------------------
# Dask: interruption and resumption, a killed worker
# --------------------------------------------------------------------------------------------
def _parts(store):
    return sorted(name for name in os.listdir(store) if name.startswith("part-"))


def test_interrupted_sweep_resumes_with_the_remaining_points_only(tmp_path):
    """A store that holds only some of the points (as an interrupted run leaves it: whole parts,
    each written atomically) is completed by the same command: exactly the missing points run,
    every point is there once. The store is cut by removing parts, not by racing an interrupt
    against the run: the points now finish faster than a signal can be aimed between them."""
    pytest.importorskip("distributed")
    import pandas as pd

    points = 24
    store = tmp_path / "run.parquet"
    argv = [sys.executable, "-m", "flexarm.cli.main", "sweep", "damaren1998", "--param",
            f"mu=0.1:0.9:{points}", "--metric", "peak_tip_deflection", "--simulate", SHORT_RUN,
            "--workers", "1", "--out", str(store)]
    first = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    parts = _parts(store)
    for name in parts[len(parts) // 3:]:       # an interruption after the first third
        os.remove(store / name)
    done_first = pd.read_parquet(store)
    assert 3 <= len(done_first) < points
    second = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    table = pd.read_parquet(store)
    assert sorted(table["point"]) == list(range(points))              # every point exactly once
    kept = set(parts[: len(parts) // 3])
    later = pd.concat([pd.read_parquet(store / name) for name in _parts(store) if name not in kept])
    assert sorted(later["point"]) == sorted(set(range(points)) - set(done_first["point"]))
    np.testing.assert_allclose(table.sort_values("point")["mu"], np.linspace(0.1, 0.9, points))


def test_a_killed_worker_loses_no_point_and_repeats_none(tmp_path):
    distributed = pytest.importorskip("distributed")
    from flexarm.studies.sweep_run import run_sweep

    sweep = make_sweep(DAMAREN, ["mu=0.1:0.9:16"], ["peak_tip_deflection"],
                       run=dict(profile="cycloidal", to=np.radians([30, 30]), duration=0.4, t_end=0.5,
                                controller="mu-tip", dt_out=0.005))
    store = tmp_path / "kill.parquet"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0", silence_logs=40) as cluster:
        # the workers' pids from a client closed before run_sweep opens its own: two clients
        # alive in one process can bind an asyncio event to the wrong loop (a flaky failure)
        with distributed.Client(cluster) as client:
            pids = list(client.run(os.getpid).values())
        finished_at_kill = []

        def kill_one_worker_after_the_first_parts():
            while not store.exists() or len(_parts(store)) < 2:
                time.sleep(0.05)
            os.kill(pids[0], signal.SIGKILL)
            finished_at_kill.append(len(_parts(store)))

        killer = threading.Thread(target=kill_one_worker_after_the_first_parts, daemon=True)
        killer.start()
        table = run_sweep(sweep, out=str(store), scheduler=cluster.scheduler_address)
        killer.join(timeout=5)
    assert not killer.is_alive() and finished_at_kill[0] < 16      # killed mid-sweep
    assert sorted(table.index) == list(range(16)) and table.index.is_unique
    assert (table["status"] == "ok").all()
    reference = evaluate_points(sweep, design_points(sweep))
    np.testing.assert_array_equal(table["peak_tip_deflection_m"], reference["peak_tip_deflection_m"])
