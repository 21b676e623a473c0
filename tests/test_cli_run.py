"""flexarm simulate, modes and demo: numbers against closed forms, files, and clean failures."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from test_cli import run, run_fail, run_ok

from flexarm.sim.results import load_result

# one rigid link with a tip body on a free joint: theta'' = tau / J, J = m l^2/3 + m_t l^2 + J_t
RIGID_LINK = """
name = "rigid pendulum in a horizontal plane"
[[link]]
length = 0.8
EI = 5.0
mass = 0.3
modes = 0
[link.tip]
mass = 0.5
inertia = 0.002
"""
CANTILEVER = """
[[link]]
length = 0.6
EI = 2.0
mass = 0.24
modes = 4
"""


@pytest.fixture
def arm_files(tmp_path):
    (tmp_path / "rigid.toml").write_text(RIGID_LINK)
    (tmp_path / "cantilever.toml").write_text(CANTILEVER)
    (tmp_path / "torque.csv").write_text("# t, tau1\n0.0, 0.2\n10.0, 0.2\n")
    return tmp_path


def test_simulate_constant_torque_on_a_rigid_link_matches_newton(arm_files):
    out = run_ok("simulate", str(arm_files / "rigid.toml"), "--controller", "torque-table",
                 "--torque-table", str(arm_files / "torque.csv"), "--t-end", "1.5", "--json",
                 "--out", str(arm_files / "run.h5"), "--csv", str(arm_files / "run.csv"))
    summary = json.loads(out)
    inertia = 0.3 * 0.8 ** 2 / 3 + 0.5 * 0.8 ** 2 + 0.002
    theta = 0.2 * 1.5 ** 2 / (2 * inertia)
    assert summary["final_joint_coordinates"][0] == pytest.approx(theta, rel=1e-9)
    assert summary["joint_units"] == ["rad"] and summary["joint_effort_units"] == ["N m"]
    assert summary["peak_joint_effort"] == pytest.approx([0.2], rel=1e-12)   # the table's torque
    assert summary["final_tip_xy_m"] == pytest.approx([0.8 * math.cos(theta), 0.8 * math.sin(theta)],
                                                      rel=1e-9)
    assert summary["work_J"] == pytest.approx(0.2 * theta, rel=1e-9)  # W = tau theta
    for key in ("t_end", "steps", "wall_s", "energy_error_rms_percent", "max_tip_deflection_m"):
        assert key in summary
    assert summary["t_end"] == 1.5 and summary["max_tip_deflection_m"] == 0.0
    run_file = load_result(str(arm_files / "run.h5"))
    assert run_file.theta[-1, 0] == pytest.approx(theta, rel=1e-9)
    assert (arm_files / "run.csv").read_text().splitlines()[1].startswith("t,theta1,")


def test_simulate_with_the_compiled_radau_matches_dopri5():
    """--method radau on Damaren's stiff joint-PD L shape: same end point as DP5 (1e-8 m at
    rtol 1e-7), in far fewer steps (the PD's -6900 /s pole caps DP5's step, not Radau's)."""
    argv = ["simulate", "damaren1998", "--controller", "joint-pd", "--to", "90,90deg",
            "--duration", "5", "--t-end", "6", "--rtol", "1e-7", "--json", "--bandwidth", "2",
            "--damping", "0.7"]
    implicit = json.loads(run_ok(*argv, "--method", "radau"))
    explicit = json.loads(run_ok(*argv, "--method", "dopri5"))
    assert implicit["final_tip_xy_m"] == pytest.approx(explicit["final_tip_xy_m"], abs=1e-8)
    assert 3 * implicit["steps"] < explicit["steps"]


def test_simulate_warns_when_links_bend_beyond_small_deflections(tmp_path):
    """Damaren's arm moved through 90 deg in 1 s: link 1's tip deflects ~115 % of its length
    (|w(l)| / l from the modal coordinates); the run still completes, with a warning line."""
    argv = ["simulate", "damaren1998", "--controller", "joint-pd", "--to", "90,90deg",
            "--duration", "1", "--t-end", "1.5", "--bandwidth", "2"]
    summary = json.loads(run_ok(*argv, "--json"))
    ratios = summary["max_link_deflection_ratio"]
    assert ratios[0] > 1.0 and len(summary["warnings"]) == 2
    assert "link 1's tip deflects up to" in summary["warnings"][0]
    code, _, err = run(*argv)
    assert code == 0 and err.count("flexarm: warning: link") == 2


def test_simulate_table_output_and_figures(arm_files):
    out = run_ok("simulate", str(arm_files / "cantilever.toml"), "--controller", "none",
                 "--t-end", "0.2", "--plot", str(arm_files / "run.png"), "--snapshots",
                 str(arm_files / "snap.png"), "--animate", str(arm_files / "run.gif"))
    assert "energy_error_rms_percent" in out and "status" in out
    for name in ("run.png", "snap.png", "run.gif"):
        assert (arm_files / name).stat().st_size > 1000


def test_modes_of_a_locked_cantilever_are_the_beam_frequencies(arm_files):
    data = json.loads(run_ok("modes", str(arm_files / "cantilever.toml"), "--theta", "0",
                             "--joints", "locked", "--json"))
    rho, EI, l = 0.24 / 0.6, 2.0, 0.6
    expected = [b ** 2 / (2 * math.pi * l ** 2) * math.sqrt(EI / rho)
                for b in (1.87510407, 4.69409113, 7.85475744, 10.99554073)]
    assert data["frequencies_hz"] == pytest.approx(expected, rel=1e-7)
    assert data["theta_rad"] == [0.0]


def test_modes_free_joints_of_the_damaren_arm(arm_files):
    data = json.loads(run_ok("modes", "damaren1998", "--theta", "0,90deg", "--json",
                             "--modes-per-link", "4", "--plot", str(arm_files / "modes.png")))
    f = data["frequencies_hz"]
    assert f == sorted(f) and len(f) == 8 and f[0] > 1.0
    assert data["theta_rad"] == pytest.approx([0.0, math.pi / 2])
    assert (arm_files / "modes.png").exists()
    table = run_ok("modes", "damaren1998", "--theta", "0,90deg")
    assert "J_alpha" in table and "frequency [Hz]" in table


@pytest.mark.parametrize("argv", [
    ["simulate", "damaren1998", "--to", "1,2,3"],
    ["simulate", "damaren1998", "--to", "90deg,abc"],
    ["simulate", "damaren1998", "--duration", "-1"],
    ["simulate", "damaren1998", "--t-end", "0"],
    ["simulate", "damaren1998", "--t-end", "nan"],
    ["simulate", "damaren1998", "--rtol", "5"],
    ["simulate", "damaren1998", "--controller", "torque-table"],
    ["simulate", "damaren1998", "--controller", "torque-table", "--torque-table", "/no/such.csv"],
    ["simulate", "damaren1998", "--out", "/no/such/folder/run.h5"],
    ["simulate", "damaren1998", "--controller", "wiggle"],
    ["simulate", "damaren1998", "--run", "/no/such/run.toml"],
    ["simulate", "damaren1998", "--modes-per-link", "99"],
    ["modes", "damaren1998", "--theta", "0"],
    ["modes", "damaren1998", "--joints", "loose"],
    ["modes", "damaren1998", "--plot", "/no/such/folder/m.png"],
    ["demo", "--out", "/proc/forbidden"],
])
def test_bad_requests_exit_2_with_one_line(argv):
    run_fail(*argv)


def test_bad_run_file_names_file_and_key(tmp_path):
    (tmp_path / "run.toml").write_text("[controller]\nkind = 'mu-tip'\ngain = 3\n")
    err = run_fail("simulate", "damaren1998", "--run", str(tmp_path / "run.toml"))
    assert "run.toml" in err and "controller.gain" in err
    (tmp_path / "bad.toml").write_text("[trajectory\n")
    assert "TOML" in run_fail("simulate", "damaren1998", "--run", str(tmp_path / "bad.toml"))


def test_torque_table_with_wrong_columns(tmp_path):
    (tmp_path / "t.csv").write_text("0,1\n1,1\n")
    err = run_fail("simulate", "damaren1998", "--controller", "torque-table", "--torque-table",
                   str(tmp_path / "t.csv"))
    assert "expected 3 columns" in err


@pytest.mark.parametrize("argv", [["simulate", "--help"], ["modes", "--help"], ["demo", "--help"]])
def test_help_teaches_with_examples(argv):
    out = run_ok(*argv)
    assert "examples:" in out and "flexarm " + argv[0] in out


def test_simulate_straight_end_effector_line_reaches_the_goal():
    # rigid inverse kinematics plus mu-tip PD: the flexible end effector ends on the goal
    summary = json.loads(run_ok("simulate", "damaren1998", "--from", "0,90deg", "--to-xy",
                                "0.2,0.7", "--duration", "3", "--t-end", "5", "--controller",
                                "mu-tip", "--json"))
    assert summary["status"] == "ok"
    assert summary["final_tip_xy_m"] == pytest.approx([0.2, 0.7], abs=1e-4)
    # the start (theta = 0, 90 deg) is the rigid point (0.5, 0.5): the line starts there
    assert "out of reach" in run_fail("simulate", "damaren1998", "--from", "0,90deg",
                                      "--to-xy", "3,0.7")
    assert "not both" in run_fail("simulate", "damaren1998", "--to", "0,0", "--to-xy", "0.2,0.7")


def test_modes_export_state_space(tmp_path):
    import scipy.io

    run_ok("modes", "damaren1998", "--theta", "0,90deg", "--export", str(tmp_path / "arm.mat"))
    data = scipy.io.loadmat(str(tmp_path / "arm.mat"))
    assert data["A"].shape == (12, 12) and data["B"].shape == (12, 2)
    # the linear model's oscillatory poles are the unconstrained frequencies of `flexarm modes`
    frequencies = json.loads(run_ok("modes", "damaren1998", "--theta", "0,90deg", "--json"))
    poles = np.linalg.eigvals(data["A"])
    measured = np.sort(np.abs(poles.imag[poles.imag > 1e-6])) / (2 * np.pi)
    assert measured == pytest.approx(frequencies["frequencies_hz"], rel=1e-8)
    assert "npz or .mat" in run_fail("modes", "damaren1998", "--export", str(tmp_path / "a.txt"))


def test_shaper_option_cuts_the_residual_vibration():
    # feedforward-only rest-to-rest move of the Damaren arm: shaping the reference with the
    # arm's first unconstrained mode at the target leaves far less vibration after the move
    base = ["simulate", "damaren1998", "--to", "20,0deg", "--duration", "2", "--t-end", "6",
            "--controller", "feedforward", "--json"]
    plain = json.loads(run_ok(*base))["residual_tip_deflection_m"]
    zv = json.loads(run_ok(*base, "--shaper", "zv"))["residual_tip_deflection_m"]
    zvd = json.loads(run_ok(*base, "--shaper", "zvd"))["residual_tip_deflection_m"]
    assert plain > 0.01
    assert zv < 0.1 * plain and zvd < 0.1 * plain


def test_link_deflection_ratio_is_the_link_tip_offset_in_its_own_frame():
    """|w_1(l)| / l from the modal coordinates against the kinematics' distance between the
    deflected and the rigid link-1 tip (Damaren's 5 s mu-tip run, 7.5 cm at a 0.5 m link):
    equal up to the foreshortening, 0.4 %."""
    from flexarm.sim.summary import link_deflection_ratios
    from flexarm.control import make_controller
    from flexarm.arm.examples import load_example
    from flexarm.engine.model import build_model
    from flexarm.sim.simulate import simulate
    from flexarm.sim.trajectory import JointTrajectory

    model = build_model(load_example("damaren1998"))
    move = JointTrajectory("cycloidal", np.zeros(2), np.radians([90.0, 90.0]), 5.0)
    result = simulate(model, move, make_controller(model, move, "mu-tip"), t_end=6.0, dt_out=0.01)
    ratio = link_deflection_ratios(model, result)[0]
    assert ratio * 0.5 == pytest.approx(result.tip_deflection[:, 0].max(), rel=1e-2)
    assert 0.1 < ratio < 0.2


def test_an_arm_at_rest_in_its_static_equilibrium_stays_at_rest():
    # Morris & Madani's arm sags under gravity (Fig. 9); started from its static equilibrium with
    # the flexible holding torques in the feedforward, nothing may move: the end effector stays
    # within 1 um (Radau at rtol 1e-6 keeps the test cheap; dopri5 holds it to 1e-16 m too)

    from flexarm.arm.examples import load_example
    from flexarm.engine.kinematics import end_effector
    from flexarm.engine.model import build_model
    from flexarm.linear import static_equilibrium

    rest = json.loads(run_ok("simulate", "morris_madani", "--controller", "joint-pd", "--to", "0,0",
                             "--t-end", "5", "--method", "radau", "--rtol", "1e-6", "--json"))
    assert math.dist(rest["initial_tip_xy_m"], rest["final_tip_xy_m"]) < 1e-6
    model = build_model(load_example("morris_madani"))
    sag = end_effector(model, static_equilibrium(model, [0.0, 0.0]))
    assert rest["initial_tip_xy_m"] == pytest.approx(list(sag), abs=1e-12)
    assert sag[1] < -0.5                                  # a large sag: the test is not trivial
    # from straight links the same arm falls into its sag: far from where it started
    fall = json.loads(run_ok("simulate", "morris_madani", "--controller", "joint-pd", "--to", "0,0",
                             "--t-end", "5", "--method", "radau", "--rtol", "1e-6", "--json",
                             "--start", "undeformed"))
    assert math.dist(fall["initial_tip_xy_m"], fall["final_tip_xy_m"]) > 0.1


def test_flexible_holding_torques_balance_the_sagged_arm():
    # the joint torques the plan adds hold the flexible equilibrium: with them as the only torque
    # (controller none + the same table) the rates stay ~0 over a second
    from flexarm.arm.examples import load_example
    from flexarm.control.plan import holding_torques, plan_run
    from flexarm.engine.model import build_model
    from flexarm.sim.simulate import simulate

    model = build_model(load_example("morris_madani"))
    flexible, rigid = holding_torques(model, np.zeros(2))
    assert abs(flexible[0] - rigid[0]) > 0.05 * abs(rigid[0])   # the sag moves the weight inward
    plan = plan_run(model, controller="feedforward", to=[0.0, 0.0], duration=1.0, t_end=1.0,
                    method="radau", rtol=1e-8)
    run = simulate(model, plan.trajectory, plan.controller, **plan.settings)
    np.testing.assert_allclose(run.tau[-1], flexible, rtol=1e-9)
    assert np.max(np.abs(run.v)) < 1e-6


def test_warmup_compiles_every_stage_and_later_runs_find_the_cache(tmp_path, monkeypatch):
    from flexarm.cli.warmup import _generated_engine_missing
    from flexarm.jit import is_compiled

    monkeypatch.setenv("FLEXARM_CACHE", str(tmp_path))     # the generated C models land here
    rc, table, progress = run("warmup")
    assert rc == 0 and progress.count("flexarm warmup:") == 8      # one progress line per stage
    for stage in ("dynamics kernels", "closed loop, dopri5", "closed loop, radau",
                  "spatial closed loop, dopri5 and radau", "linear analysis", "modal sweep kernel",
                  "closed loop, --engine generated", "native libraries of the entry kernels",
                  "total"):
        assert stage in table
    # the suite runs with native libraries off (tests/conftest.py; tests/test_native.py builds)
    assert "native libraries of the entry kernels: skipped, FLEXARM_NATIVE=0" in progress
    missing = _generated_engine_missing()     # built where it can be, else skipped with the reason
    assert (missing is None) == ("--engine generated: skipped" not in progress)
    if missing is None:
        assert any(tmp_path.glob("*/libflexarm_model.so"))
    else:
        assert f"skipped, {missing}" in progress
    assert is_compiled("closed_loop", "integrate_arm") and is_compiled("closed_loop", "integrate_arm_radau")
    assert is_compiled("spatial_loop", "integrate_spatial")
    assert is_compiled("spatial_loop", "integrate_spatial_radau")
    assert is_compiled("sweep_modal", "_modal_kernel")            # a sweep's workers load it
    assert not is_compiled("closed_loop", "no_such_function")


@pytest.mark.parametrize("kind, feedback, feedforward", [
    ("none", "none", "none"), ("feedforward", "none", "rigid-inverse-dynamics"),
    ("joint-pd", "joint-pd", "rigid-inverse-dynamics"),
    ("mu-tip", "mu-tip", "rigid-inverse-dynamics")])
def test_json_names_the_controller_its_feedback_and_its_feedforward(kind, feedback, feedforward):
    """A script reading the JSON can tell an open-loop feedforward run from no control (issue
    18: 'feedforward' was reported as 'none'), and sees the gains and why they were chosen."""
    # a gentle move (2 s), of which 0.1 s is run: a 0.1 s move would bend the light links past
    # twice their length open loop, which the divergence check stops
    summary = json.loads(run_ok("simulate", "damaren1998", "--to", "10,30deg", "--duration",
                                "2", "--t-end", "0.1", "--controller", kind, "--json"))
    assert (summary["controller"], summary["feedback"], summary["feedforward"]) == \
        (kind, feedback, feedforward)
    gains = summary["gains"]
    if feedback == "none":
        assert gains is None
    elif kind == "joint-pd":
        # Damaren's arm, first joints-locked mode at (10, 30) deg: the bandwidth is half of it
        assert 0.1 < gains["bandwidth_hz"] < 0.25 and gains["zeta"] == 0.7
        assert "joints-locked mode" in gains["rule"]
        # Kp = w^2 M, Kd = 2 zeta w M with the same M: Kd / Kp = 2 zeta / w entry by entry
        w = 2 * math.pi * gains["bandwidth_hz"]
        assert np.asarray(gains["Kd"]) == pytest.approx(np.asarray(gains["Kp"]) * 1.4 / w,
                                                        rel=1e-12)
    else:
        assert "Damaren section 5" in gains["rule"] and gains["bandwidth_hz"] is None


def test_json_reports_given_joint_pd_gains_as_given():
    base = ["simulate", "damaren1998", "--to", "10,0deg", "--duration", "0.1", "--t-end", "0.1",
            "--json"]
    given = json.loads(run_ok(*base, "--kp", "3,2", "--kd", "1,0.5"))["gains"]
    assert given["Kp"] == [[3.0, 0.0], [0.0, 2.0]] and given["rule"] == "Kp and Kd given"
    chosen = json.loads(run_ok(*base, "--bandwidth", "0.3", "--damping", "1"))["gains"]
    assert (chosen["bandwidth_hz"], chosen["zeta"]) == (0.3, 1.0)


def test_prismatic_joint_coordinates_are_in_metres():
    """A slide's coordinate is read, printed and reported in m, and its effort in N."""
    at_03 = json.loads(run_ok("modes", "gantry_beam", "--theta", "0.3m", "--json"))
    at_0 = json.loads(run_ok("modes", "gantry_beam", "--theta", "0", "--json"))
    assert at_03["theta_rad"] == [0.3] and at_03["joint_units"] == ["m"]
    # a carriage on a straight rail: the modes do not depend on where it stands (translation
    # invariance), to rounding of the eigenvalue solver (1e-9 relative)
    assert at_03["frequencies_hz"] == pytest.approx(at_0["frequencies_hz"], rel=1e-9)
    table = run_ok("modes", "gantry_beam", "--theta", "0.3")
    assert "theta = (0.3 m)" in table and "deg" not in table
    assert "prismatic joint's displacement" in run_fail("modes", "gantry_beam", "--theta", "30deg")
    assert "expected 1 joint coordinate (m)" in run_fail("simulate", "gantry_beam", "--to", "0.1,0.2")
    run_data = json.loads(run_ok("simulate", "gantry_beam", "--to", "0.2m", "--json"))
    assert run_data["joint_units"] == ["m"] and run_data["joint_effort_units"] == ["N"]
    # joint PD on a hanging beam that still sways (~6 cm at the tip) at t_end: the carriage is
    # within a few mm of its target
    assert run_data["final_joint_coordinates"][0] == pytest.approx(0.2, abs=0.01)


def test_modes_per_link_also_sets_the_flexible_base():
    """--modes-per-link 2 on the mast-mounted arm: two modes in the base too (3 bodies x 2 modes
    = 6 frequencies), each at or below its one-mode value (Rayleigh-Ritz: the one-mode bases are
    contained in the two-mode ones, so every eigenvalue can only fall)."""
    one = json.loads(run_ok("modes", "mast_arm", "--json", "--modes-per-link", "1"))["frequencies_hz"]
    two = json.loads(run_ok("modes", "mast_arm", "--json", "--modes-per-link", "2"))["frequencies_hz"]
    assert len(one) == 3 and len(two) == 6
    assert all(f2 <= f1 * (1 + 1e-12) for f1, f2 in zip(one, two))


def test_mu_tip_on_the_mast_arm_runs_with_its_default_mu():
    """`simulate mast_arm --controller mu-tip`: Damaren's mu = 0.96 diverges there (tests/
    test_control.py), the default mu keeps the loop stable under gravity. A P law on the mu-tip
    point droops under gravity: the links sag 2-4 cm at the target (max_tip_deflection), which
    over the 0.9 m reach is about 0.05 rad; the joints must end within that of the target."""
    data = json.loads(run_ok("simulate", "mast_arm", "--controller", "mu-tip", "--to", "30,30deg",
                             "--t-end", "4", "--json"))
    assert data["status"] == "ok" and 0.0 <= data["gains"]["mu"] < 0.96
    assert "fastest-decaying" in data["gains"]["mu_rule"]
    assert data["final_joint_coordinates"] == pytest.approx([math.radians(30)] * 2, abs=0.05)
