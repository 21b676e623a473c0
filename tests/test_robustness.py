"""Regression tests of issue 15: clean failures at the extremes, the energy figure, divergence,
budgets, the Python API's errors and the files users keep."""

from __future__ import annotations

import io
import json
from dataclasses import replace

import numpy as np
import pytest
from test_cli import run as run_cli

from flexarm.arm.examples import load_example
from flexarm.arm.spec import loads_arm
from flexarm.engine.dynamics import forward_dynamics
from flexarm.engine.model import build_model, make_data
from flexarm.errors import FlexarmError, ModelError, OptionError
from flexarm.sim.results import energy_audit
from flexarm.sim.simulate import simulate
from flexarm.sim.summary import deflection_ratios
from flexarm.sim.trajectory import JointTrajectory

# a vertical pendulum: one flexible link with a tip mass under gravity
PENDULUM = """
name = "pendulum"
gravity = [0.0, -9.81]
initial_theta = [0.0]
[[link]]
length = 0.5
EI = 2.0
mass = 0.2
modes = 1
[link.tip]
mass = 0.3
"""

# Kane, Ryan & Banerjee's spin-up beam (REFERENCES.md), diverging without geometric stiffening
SPIN_UP_BEAM = "[[link]]\nlength = 10.0\nEI = 1.4e4\nmass = 12.0\nmodes = 3\n"




# ----------------------------------------------------------------------------- 1. energy figure
def test_energy_audit_of_a_free_fall_is_scaled_by_the_energy_that_moves():
    # a point mass falling from rest: K = m g h, V_g = -m g h, no work; E(t) - E(0) is only the
    # round-off put in (1e-13 J), so the error is 1e-13 J against m g h_max, not 100 %
    m, g = 2.0, 9.81
    h = 0.5 * g * np.linspace(0.0, 1.0, 101) ** 2
    noise = 1e-13 * np.sin(np.arange(101.0))
    kinetic, gravitational = m * g * h, -m * g * h + noise
    audit = energy_audit(kinetic + gravitational, np.zeros(101), np.zeros(101),
                         (kinetic, np.zeros(101), gravitational))
    assert audit.peak_energy == pytest.approx(m * g * h[-1], rel=1e-12)
    expected_rms = 100 * np.sqrt(np.mean(noise ** 2)) / (m * g * h[-1])
    assert audit.rms_percent == pytest.approx(expected_rms, rel=1e-9)


def test_energy_audit_of_a_horizontal_manoeuvre_is_bascettas_definition():
    # Bascetta et al. normalise by E_peak, the largest energy reached: from rest in a horizontal
    # plane E = K + V_e >= 0 and the work equals it, so the scale is max E
    energy = np.array([0.0, 1.0, 3.0, 2.0])
    work = energy + np.array([0.0, 1e-6, -1e-6, 0.0])
    audit = energy_audit(energy, work, np.zeros(4), (energy, np.zeros(4), np.zeros(4)))
    assert audit.peak_energy == pytest.approx(3.0 + 1e-6)
    assert audit.max_percent == pytest.approx(100 * 1e-6 / (3.0 + 1e-6))


def test_a_pendulum_swinging_freely_balances_energy_to_round_off():
    # no torque, no damping: E(t) = E(0) (energy conservation, independent of the integrator's
    # equations); the scale is the kinetic energy it gains falling 90 degrees, which equals the
    # drop of potential energy to within the elastic energy (a few % at most here)
    model = build_model(loads_arm(PENDULUM))
    q0 = np.zeros(model.nq)
    q0[0] = 0.0   # horizontal, at rest: it falls
    run = simulate(model, t_end=0.5, dt_out=0.01, q0=q0, rtol=1e-11, atol=1e-13)
    audit = run.audit()
    assert run.status == "ok"
    assert audit.rms_percent < 1e-6
    assert audit.peak_energy == pytest.approx(np.max(run.kinetic), rel=0.05)


# ----------------------------------------------------------------------------- 2. divergence
def test_divergence_past_twice_a_links_length_stops_as_diverged_and_keeps_the_rows():
    # without geometric stiffening the spin-up beam's linear model grows past its own length
    # within 10 s (Kane, Ryan & Banerjee 1987): the run stops at the first row past 2 lengths
    model = build_model(loads_arm(SPIN_UP_BEAM), geometric_stiffening=False)
    trajectory = JointTrajectory("spinup", np.zeros(1), np.array([6.0]), 15.0)
    run = simulate(model, trajectory, t_end=20.0, dt_out=0.05, prescribed=[0])
    assert run.status.startswith("diverged at t = ") and "link 1" in run.status
    ratios = np.abs(deflection_ratios(model, run.q)[:, 0])
    assert ratios[-1] > 2.0 and np.all(ratios[:-1] <= 2.0)   # cut at the first row beyond
    assert 5.0 < run.t[-1] < 20.0 and np.all(np.isfinite(run.q))
    assert f"t = {run.t[-1]:.6g} s" in run.status
    # with stiffening the same spin-up stays far inside (0.58 m of 10 m)
    stiff = simulate(build_model(loads_arm(SPIN_UP_BEAM)), trajectory, t_end=20.0, dt_out=0.05,
                     prescribed=[0])
    assert stiff.status == "ok"


def test_a_diverged_run_exits_2_after_its_summary(tmp_path):
    arm = tmp_path / "beam.toml"
    arm.write_text(SPIN_UP_BEAM)
    rc, out, err = run_cli("simulate", str(arm), "--trajectory", "spinup", "--to", "6",
                           "--duration", "15", "--t-end", "20", "--prescribe", "--no-stiffening",
                           "--dt", "0.05", "--json", "--out", str(tmp_path / "run.h5"))
    assert rc == 2 and "Traceback" not in err
    assert json.loads(out)["status"].startswith("diverged at t = ")
    # one line for the failure (besides any progress line of a run that compiled past 5 s)
    said = [line for line in err.splitlines() if not line.startswith("flexarm: simulating: ")]
    assert len(said) == 1 and said[0].startswith("flexarm: simulate: diverged at t = ")
    assert "run.h5" in said[0]


@pytest.mark.parametrize("kwargs, option", [(dict(max_deflection=0.0), "max_deflection"),
                                            (dict(max_deflection=np.nan), "max_deflection"),
                                            (dict(max_wall_s=-1.0), "max_wall_s")])
def test_bad_budgets_are_option_errors(kwargs, option):
    model = build_model(loads_arm(PENDULUM))
    with pytest.raises(OptionError, match=f"^{option} "):
        simulate(model, t_end=0.1, **kwargs)


# ----------------------------------------------------------------------------- 3. conditioning
@pytest.fixture(scope="module")
def heavy_link_arm():
    # Damaren's arm with a 1e9 kg outer link: cond M = 7e13, past what double precision factors
    spec = load_example("damaren1998")
    links = (spec.links[0], replace(spec.links[1], mass=1e9))
    return build_model(replace(spec, links=links))


def test_an_ill_conditioned_arm_is_refused_with_its_condition_number(heavy_link_arm):
    with pytest.raises(ModelError, match=r"condition number is 7\.0e\+13|condition number is 6\.9e\+13"):
        simulate(heavy_link_arm, t_end=0.1)
    zeros = np.zeros(heavy_link_arm.nq)
    with pytest.raises(ModelError, match="too many orders of magnitude"):
        forward_dynamics(heavy_link_arm, make_data(heavy_link_arm), zeros, zeros, np.zeros(2))


# ----------------------------------------------------------------------------- 4. tiny values
def run_fails_in_one_line(*argv: str) -> str:
    """The command fails with exit 2, one line on stderr, no warning and no traceback."""
    import warnings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rc, out, err = run_cli(*argv)
    assert rc == 2 and err.count("\n") == 1 and err.startswith("flexarm: "), (rc, err)
    assert not [w for w in caught if not issubclass(w.category, (ResourceWarning, DeprecationWarning))]
    return err.strip()


@pytest.mark.parametrize("argv, expected", [
    (("--duration", "1e-170"), "--duration 1e-170: expected a finite duration >= 1e-06 s"),
    (("--duration", "1e-6", "--t-end", "1e-170"), "--t-end 1e-170: expected a finite end time >= 1e-06 s"),
])
def test_vanishing_times_are_refused_in_one_line(argv, expected):
    assert run_fails_in_one_line("simulate", "damaren1998", *argv) == f"flexarm: {expected}"


def test_a_vanishing_link_length_is_refused_by_the_arm_file(tmp_path):
    arm = tmp_path / "tiny.toml"
    arm.write_text("[[link]]\nlength = 1e-308\nEI = 1.0\nmass = 0.1\nmodes = 2\n")
    assert run_fails_in_one_line("beam", str(arm)).endswith(
        "link[1].length = 1e-308: expected a finite number > 1e-6 (m)")


@pytest.mark.parametrize("content", ["", "# a comment only\n"])
def test_an_empty_torque_table_is_one_line_without_a_numpy_warning(tmp_path, content):
    table = tmp_path / "tau.csv"
    table.write_text(content)
    error = run_fails_in_one_line("simulate", "damaren1998", "--controller", "torque-table",
                                  "--torque-table", str(table), "--duration", "0.1")
    assert error.endswith("expected rows t,tau1..tau2; the file has none")


# ----------------------------------------------------------------------------- 5. long runs
def test_progress_off_a_terminal_is_a_line_every_few_seconds():
    from flexarm.cli.simulate import progress_printer
    stream, now = io.StringIO(), [0.0]
    show = progress_printer(stream, clock=lambda: now[0], quiet_s=2.0, every_s=5.0)
    show(0.0)                 # simulate's call when the integration starts
    for k in range(1, 41):    # 40 segments of 0.5 s each: a 20 s run
        now[0] = 0.5 * k
        show(k / 40)
    lines = stream.getvalue().splitlines()
    # first at 2 s, then at 7, 12, 17 s, and the end at 20 s
    assert lines == [f"flexarm: simulating: {p} % after {s} s"
                     for p, s in ((10, 2), (35, 7), (60, 12), (85, 17), (100, 20))]
    quick, now[0] = io.StringIO(), 0.0
    show = progress_printer(quick, clock=lambda: now[0])
    show(0.0)
    now[0] = 1.0
    show(1.0)
    assert quick.getvalue() == ""   # a run shorter than quiet_s says nothing


def test_the_wall_clock_budget_stops_a_run_between_segments_and_keeps_its_rows():
    model = build_model(loads_arm(PENDULUM))
    run = simulate(model, t_end=1.0, dt_out=0.01, max_wall_s=1e-9)
    assert run.status.startswith("stopped at t = 0.025 s: wall-clock budget of 1e-09 s spent")
    # the first of 40 segments ends at 0.025 s; its last output row is at 0.02 s
    assert run.t[-1] == pytest.approx(0.02) and np.all(np.isfinite(run.q))


def test_max_wall_on_the_command_line():
    rc, out, err = run_cli("simulate", "damaren1998", "--duration", "0.2", "--max-wall", "1e-9")
    assert rc == 2 and "wall-clock budget of 1e-09 s spent" in err and "Traceback" not in err
    assert run_fails_in_one_line("simulate", "damaren1998", "--max-wall", "0") == \
        "flexarm: --max-wall 0: expected a number > 0"


# ----------------------------------------------------------------------------- 6. Python API
@pytest.fixture(scope="module")
def damaren():
    return build_model(load_example("damaren1998"))


def test_overflowing_inputs_raise_a_model_error_instead_of_returning_nan(damaren):
    from flexarm.engine.dynamics import mass_matrix
    data, zeros = make_data(damaren), np.zeros(damaren.nq)
    q = zeros.copy()
    q[damaren.n_links] = 1e200    # a modal coordinate of 1e200 m: finite, but q^2 overflows
    with pytest.raises(ModelError, match="^mass_matrix: the result is not finite"):
        mass_matrix(damaren, data, q)
    with pytest.raises(ModelError, match="^forward_dynamics: the result is not finite"):
        forward_dynamics(damaren, data, zeros, zeros, [1e308, 1e308])


def test_a_controller_built_for_one_arm_is_refused_on_another(damaren):
    from flexarm.control import make_controller
    reference = JointTrajectory("quintic", np.zeros(2), np.ones(2), 0.5)
    controller = make_controller(damaren, reference, "joint-pd")
    other = build_model(load_example("morris_madani"))     # also two links
    with pytest.raises(OptionError, match="^controller designed for Damaren 1998 Table 1"):
        simulate(other, reference, controller, t_end=0.1)
    # the same arm with more modes is the same rigid arm: a design on fewer modes may run it
    richer = build_model(replace(damaren.spec, links=tuple(replace(l, modes=3)
                                                           for l in damaren.spec.links)))
    assert simulate(richer, reference, controller, t_end=0.05).status == "ok"


def test_a_controller_name_instead_of_a_controller_says_to_use_make_controller(damaren):
    reference = JointTrajectory("quintic", np.zeros(2), np.ones(2), 0.5)
    with pytest.raises(OptionError, match="make_controller"):
        simulate(damaren, reference, "mu-tip")
    with pytest.raises(OptionError, match="^trajectory "):
        simulate(damaren, "quintic")


def test_load_arm_of_none_is_an_option_error():
    from flexarm.arm.spec import load_arm
    with pytest.raises(OptionError, match="^path None: expected the path of an arm file"):
        load_arm(None)


@pytest.mark.parametrize("damage", ["meta", "dataset", "text"])
def test_a_damaged_result_file_is_a_flexarm_error(tmp_path, damaren, damage):
    import h5py
    from flexarm.sim.results import load_result, save_result
    path = tmp_path / "run.h5"
    save_result(simulate(damaren, t_end=0.01, dt_out=0.01), str(path))
    if damage == "text":
        path.write_bytes(b"not a result at all")
    else:
        with h5py.File(path, "a") as f:
            if damage == "meta":
                f.attrs["meta"] = "{truncated"
            else:
                del f["tau"]
    with pytest.raises(FlexarmError, match=f"^{path}: "):
        load_result(str(path))


# ----------------------------------------------------------------------------- 7. kept files
def test_the_result_file_describes_itself_and_loads_it_all_back(tmp_path, damaren):
    import h5py
    import flexarm
    from flexarm.arm.spec import loads_arm as parse
    from flexarm.control import make_controller
    from flexarm.sim.results import DATASETS, load_result, save_result
    reference = JointTrajectory("quintic", np.zeros(2), np.array([0.3, -0.2]), 0.05)
    controller = make_controller(damaren, reference, "mu-tip", mu=0.9)
    run = simulate(damaren, reference, controller, t_end=0.05, dt_out=0.01, rtol=1e-8)
    path = tmp_path / "run.h5"
    save_result(run, str(path))
    with h5py.File(path) as f:
        for name, (units, description) in DATASETS.items():
            assert f[name].attrs["units"] == units and f[name].attrs["description"] == description
        assert json.loads(f["v"].attrs["columns"])[:2] == ["theta1_dot", "theta2_dot"]
        assert f.attrs["flexarm_version"] == flexarm.__version__
        assert parse(f.attrs["arm_file"]) == damaren.spec      # the whole arm, re-readable
    back = load_result(str(path))
    assert back.meta == run.meta
    options = back.meta["options"]
    assert options["trajectory"]["theta1"] == [0.3, -0.2] and options["controller"]["mu"] == 0.9
    assert options["controller"]["Kp"] == controller.Kp.tolist()
    assert options["integrator"]["rtol"] == 1e-8 and back.meta["date"].startswith("20")


def test_csv_has_units_and_the_state_space_names(tmp_path, damaren):
    from flexarm.linear.state_space import linearize
    from flexarm.sim.results import export_csv
    run = simulate(damaren, t_end=0.01, dt_out=0.01)
    export_csv(run, str(tmp_path / "run.csv"))
    units, names = (tmp_path / "run.csv").read_text().splitlines()[:2]
    columns = names.split(",")
    assert units.startswith("# units: t [s], theta1 [rad]") and "tau1 [N m]" in units
    assert "q1.1 [m]" in units and "theta1_dot [rad/s]" in units
    system = linearize(damaren, np.zeros(2), outputs=("theta_dot", "v"))
    for name in system.output_names:
        assert name in columns, name


# ----------------------------------------------------------------------------- 9. notebooks
def test_plots_return_their_figure_draw_where_asked_and_keep_the_backend(tmp_path, damaren):
    import subprocess
    import sys
    from matplotlib.figure import Figure
    from flexarm.cli.simulate import shape_of
    from flexarm.sim.plot import plot_run, plot_snapshots
    run = simulate(damaren, t_end=0.02, dt_out=0.01)
    mine = Figure()
    assert plot_run(run, fig=mine) is mine and len(mine.axes) == 6
    ax = Figure().subplots()
    assert plot_snapshots(run, shape_of(damaren), ax=ax, count=2) is ax.figure
    assert plot_run(run, str(tmp_path / "run.png")).axes and (tmp_path / "run.png").stat().st_size
    # a backend the user chose (a notebook's, here 'pdf') stays chosen
    code = ("import matplotlib; matplotlib.use('pdf'); import matplotlib.pyplot; "
            "from flexarm.sim.plot import _pyplot; _pyplot(); print(matplotlib.get_backend())")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.strip() == "pdf"


def test_results_have_one_line_reprs(damaren):
    from flexarm.linear import modes
    modal = modes(damaren, np.zeros(2))
    text = repr(modal)
    assert len(text) < 300 and "\n" not in text and "frequencies_hz=[8.87" in text
    run = simulate(damaren, t_end=0.02, dt_out=0.01)
    assert repr(run) == ("Result(arm='Damaren 1998 Table 1', status='ok', t = 0 .. 0.02 s, "
                         "3 rows, q: 6 coordinates)")


# ----------------------------------------------------------------------------- done on main
def test_a_fifo_as_arm_file_is_refused_instead_of_blocking(tmp_path):
    import os
    fifo = tmp_path / "arm.toml"
    os.mkfifo(fifo)
    assert run_fails_in_one_line("check", str(fifo)).endswith("expected a regular file (a FIFO or device never ends)")


def test_a_run_file_value_overridden_on_the_command_line_is_still_checked(tmp_path):
    run_file = tmp_path / "run.toml"
    run_file.write_text('[integrator]\nrtol = "abc"\n')
    assert run_fails_in_one_line("simulate", "damaren1998", "--run", str(run_file), "--rtol",
                                 "1e-6", "--duration", "0.05") == \
        f"flexarm: {run_file}: integrator.rtol abc: expected a number > 0 and <= 0.1"


def test_an_mp4_without_ffmpeg_is_refused_before_the_run(tmp_path, monkeypatch):
    import shutil
    monkeypatch.setattr(shutil, "which", lambda name: None)
    error = run_fails_in_one_line("simulate", "damaren1998", "--duration", "0.05", "--out",
                                  str(tmp_path / "run.h5"), "--animate", str(tmp_path / "run.mp4"))
    assert error.endswith("expected a .gif name: ffmpeg is not installed")
    assert list(tmp_path.iterdir()) == []     # nothing written: refused before the run


def test_sigterm_during_a_save_leaves_no_temporary(tmp_path):
    # a writer that blocks; SIGTERM arrives while the temporary exists: it must be removed
    import signal
    import subprocess
    import sys
    import time as clock
    code = ("import time; from flexarm.files import atomic_write\n"
            f"atomic_write({str(tmp_path / 'out.csv')!r}, lambda tmp: (open(tmp, 'w').write('x'), "
            "print('writing', flush=True), time.sleep(60)), 'path', ('.csv',))\n")
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "writing"
    child.send_signal(signal.SIGTERM)
    child.wait(timeout=30)
    clock.sleep(0.1)
    assert child.returncode == -signal.SIGTERM and list(tmp_path.iterdir()) == []


def test_torque_table_without_its_controller_and_mu_out_of_range_are_refused(tmp_path):
    table = tmp_path / "t.csv"
    table.write_text("0,1,1\n1,1,1\n")
    assert "expected controller 'torque-table'" in run_fails_in_one_line(
        "simulate", "damaren1998", "--torque-table", str(table), "--duration", "0.05")
    assert run_fails_in_one_line("simulate", "damaren1998", "--controller", "mu-tip", "--mu",
                                 "2") == "flexarm: --mu 2: expected a number >= 0 and <= 1"
