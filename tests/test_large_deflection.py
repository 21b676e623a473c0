"""Links cut into welded segments (``segments = N``, docs/large-deflection.md) against references
that share nothing with the engine's segment expansion: the exact elastica (statics), the
finite-element frame (vibration), the rigid body of the whole link (a cut rigid link is the same
body), conservation of energy, and convergence as segments are added."""

import os
import sys
from dataclasses import replace

import numpy as np
import pytest

from flexarm import linear as fl
from flexarm.arm.examples import load_example
from flexarm.arm.spec import ArmSpec, Link, TipBody, dump_arm, loads_arm
from flexarm.engine.dynamics import gravity_forces, mass_matrix
from flexarm.engine.kinematics import (chain_polylines, point_position, point_velocity,
                                       tip_deflections, tip_positions)
from flexarm.engine.tips import link_tips
from flexarm.engine.model import build_model, make_data
from flexarm.errors import ArmFileError
from flexarm.link.statics import elastica_deflection, morris_arm_statics
from flexarm.sim.simulate import simulate
from flexarm.sim.trajectory import JointTrajectory

sys.path.insert(0, os.path.dirname(__file__))
from reference.fe_frame import arm_frequencies_hz  # noqa: E402
from test_linear import fe_links  # noqa: E402

G = 9.81


def cut(spec: ArmSpec, n: int) -> ArmSpec:
    """The arm with every link cut into n segments."""
    return replace(spec, links=tuple(replace(link, segments=n) for link in spec.links))


# --------------------------------------------------------------------------------------------
# statics against the exact elastica
# --------------------------------------------------------------------------------------------
# dimensionless loads P l^2 / EI = 1.2044 (tip) and q l^3 / EI = 3.1120 (own weight) bend a
# cantilever to a tip deflection of 35.0 % of its length (the elastica below confirms it)
TIP_LOAD, WEIGHT = 1.2044, 3.1120


def _cantilever(n: int, load: str) -> ArmSpec:
    """A horizontal 1 m cantilever (EI = 1 N m^2) under gravity: a tip mass with a nearly
    massless link, or the link's own weight; n segments of 3 modes."""
    if load == "tip":
        link = Link(length=1.0, EI=1.0, mass=1e-9, modes=3, tip=TipBody(TIP_LOAD / G), segments=n)
    else:
        link = Link(length=1.0, EI=1.0, mass=WEIGHT / G, modes=3, segments=n)
    return ArmSpec(links=(link,), gravity=(0.0, -G))


def _sag_error(n: int, load: str) -> float:
    model = build_model(_cantilever(n, load))
    tip = tip_positions(model, fl.static_equilibrium(model, [0.0]))[0]
    exact = elastica_deflection(1.0, 1.0, P=TIP_LOAD if load == "tip" else 0.0,
                                q=WEIGHT if load == "weight" else 0.0)
    assert exact.tip_deflection == pytest.approx(0.35, abs=5e-4)      # the 35 % case
    return abs(tip[1] / exact.tip[1] - 1.0)


@pytest.mark.parametrize("load", ["tip", "weight"])
def test_segmented_sag_meets_the_elastica_at_35_percent(load):
    # one floating frame over-predicts the sag by 13-17 % here (quadratic foreshortening);
    # each welded segment turns by 1/N of the tip angle, so its own geometric error, O(angle^2),
    # falls like N^-2 and the sum over N segments like N^-3 (measured: 8.2x per doubling).
    # 8 segments meet the 0.1 % (measured 3.0e-4 tip load, 7.0e-4 own weight)
    errors = [_sag_error(n, load) for n in (1, 4, 8)]
    assert errors[0] > 0.1
    assert errors[2] < 1e-3
    assert errors[1] / errors[2] > 6.0          # third order: 8 in the limit


def test_the_morris_arm_at_full_gravity_meets_its_elastica():
    # Morris & Madani's arm at the paper's gravity: link 1 sags to (0.8997, -0.3396) m, 35 % of
    # its 0.976 m (both links as elasticas: docs/statics.md, section 5). One frame is 10 % off
    # (tests/test_equilibrium.py); both links in 8 segments of 3 modes: 6.2e-4 (measured)
    spec = replace(load_example("morris_madani"), gravity=(0.0, -G))
    spec = cut(replace(spec, links=tuple(replace(link, modes=3) for link in spec.links)), 8)
    link = spec.links[0]
    exact = morris_arm_statics(link.length, link.EI, g=G, next_link="elastic").tip
    model = build_model(spec)
    tip = tip_positions(model, fl.static_equilibrium(model, [0.0, 0.0]))[0]
    assert tip[1] == pytest.approx(exact[1], rel=1e-3)
    assert tip[0] == pytest.approx(exact[0], rel=2e-4)


def test_a_segmented_link_reports_its_deflection_across_all_segments():
    # the link's deflection is its last segment's tip, normal to the root tangent: against the
    # elastica's tip deflection (0.35 m) to the same accuracy as the sag
    model = build_model(_cantilever(8, "tip"))
    q = fl.static_equilibrium(model, [0.0])
    assert tip_deflections(model, q)[0] == pytest.approx(-0.35, rel=1e-3)
    # the drawn shape runs through every segment, root to tip, as one polyline per link
    line, = chain_polylines(model, q, points=5)
    assert line.shape == (8 * 4 + 1, 2)
    np.testing.assert_allclose(line[-1], tip_positions(model, q)[0], atol=1e-14)
    exact = elastica_deflection(1.0, 1.0, P=TIP_LOAD, samples=9)
    stations = point_position(model, q, 0, np.linspace(0.0, 1.0, 9))
    np.testing.assert_allclose(stations[:, 1], exact.y, atol=3e-4)   # the whole curve, not the tip


# --------------------------------------------------------------------------------------------
# one segment is today's model; rigid segments are one rigid body
# --------------------------------------------------------------------------------------------
def test_cutting_a_rigid_link_changes_nothing():
    # N rigid pieces welded end to end are one rigid bar: same mass matrix and gravity torque
    # (an independent fact: m, s = m l/2, J = m l^2/3 of the pieces add up to the bar's)
    spec = replace(load_example("bascetta_prototype"), gravity=(0.0, -G))
    rigid = replace(spec, links=tuple(replace(link, modes=0) for link in spec.links))
    q = np.array([0.4, -1.1])
    one, five = build_model(rigid), build_model(cut(rigid, 5))
    np.testing.assert_allclose(mass_matrix(five, make_data(five), q),
                               mass_matrix(one, make_data(one), q), rtol=1e-12)
    np.testing.assert_allclose(gravity_forces(five, make_data(five), q),
                               gravity_forces(one, make_data(one), q), rtol=1e-12)


def test_the_arm_file_takes_segments_and_writes_them_back():
    spec = loads_arm("""
[[link]]
length = 0.5
EI = 1.0
mass = 0.1
modes = 2
segments = 4
""")
    assert spec.links[0].segments == 4 and spec.nq == 1 + 8
    assert loads_arm(dump_arm(spec)) == spec
    assert "segments" not in dump_arm(load_example("damaren1998"))   # 1 is not written
    model = build_model(spec)
    assert model.q_names[1:4] == ("q1s1.1", "q1s1.2", "q1s2.1") and model.n_modes == (8,)
    with pytest.raises(ArmFileError, match=r"link\[1\]\.segments = 4: expected 1 with mode_kind"):
        loads_arm('[[link]]\nlength = 1.0\nEI = 1.0\nmass = 1.0\nmode_kind = "pinned-free"\n'
                  'segments = 4\n')
    with pytest.raises(ArmFileError, match=r"link\[1\]\.segments = 0"):
        loads_arm("[[link]]\nlength = 1.0\nEI = 1.0\nmass = 1.0\nsegments = 0\n")


# --------------------------------------------------------------------------------------------
# vibration against the finite-element frame
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("joints", ["free", "locked"])
def test_segmented_frequencies_converge_to_finite_elements(joints):
    # Damaren's arm (clamped-free modes, heavy tips) at (90, 90) deg: one floating frame is
    # 6-30 % off; cut links carry clamped-tip modes for their outboard load and converge fast
    # (measured max error over the first four: 4e-4, 4e-5, 3e-6 for 2, 4, 8 segments; the FE
    # frame's own discretisation error with 48 elements is ~1e-7)
    spec = load_example("damaren1998")
    theta = (np.pi / 2, np.pi / 2)
    fe = arm_frequencies_hz(fe_links(spec), theta, joints, elements=48)[:4]
    errors = [np.abs(fl.modes(build_model(cut(spec, n)), theta, joints).frequencies_hz[:4] / fe - 1).max()
              for n in (1, 2, 4)]
    assert errors[0] > 0.04
    assert errors[1] < 1e-3 and errors[2] < 1e-4


def _elastica_tip_frequencies(force) -> np.ndarray:
    """Small vibrations of a point mass on a massless elastica cantilever (1 m, EI = 1) bent by
    a dead tip force: the tip's tangent compliance C = d(tip)/d(force) by central differences of
    the exact elastica, then omega^2 = eig(C^-1) / m (a dead load adds no load stiffness)."""
    def tip(f):
        size = np.hypot(*f)
        return elastica_deflection(1.0, 1.0, P=size, direction=f / size).tip

    h = 1e-4
    C = np.column_stack([(tip(force + h * e) - tip(force - h * e)) / (2 * h) for e in np.eye(2)])
    stiffness = np.linalg.inv(0.5 * (C + C.T))
    return np.sqrt(np.linalg.eigvalsh(stiffness) / (np.hypot(*force) / G)) / (2 * np.pi)


def test_modes_linearised_about_a_large_sag_meet_the_elastica():
    # the cantilever at 35 % sag under its tip mass, linearised about that deformed equilibrium
    # (locked joint): its two tip modes against the elastica's tangent stiffness. The link
    # weighs 1e-4 of the tip mass (the reference's massless beam shifts the frequencies by ~1e-5;
    # a lighter link leaves the mass matrix too ill-conditioned for the eigen-solver). One frame
    # is 19 % low; 8 segments meet the first frequency to 4e-4 (measured; 8x per doubling) and
    # the second to 1.5e-3. The undeformed linearisation (3 EI / l^3 / m) is 10 % off
    exact = _elastica_tip_frequencies(np.array([0.0, -TIP_LOAD]))
    spec = _cantilever(8, "tip")
    spec = replace(spec, links=(replace(spec.links[0], mass=1e-4 * TIP_LOAD / G),))
    f = fl.modes(build_model(spec), [0.0], "locked", equilibrium="gravity").frequencies_hz[:2]
    assert f[0] == pytest.approx(exact[0], rel=1e-3)
    assert f[1] == pytest.approx(exact[1], rel=3e-3)
    undeformed = fl.modes(build_model(spec), [0.0], "locked").frequencies_hz[0]
    assert abs(undeformed / exact[0] - 1) > 0.05


def test_j_alpha_of_cut_links_converges_and_both_paths_agree():
    # Damaren eq. 33 at (0, 90) deg: the exact end-effector Jacobians (endpoint_node_measure)
    # and the sweep's vectorised ones at q_e = 0 (jalpha_sweep, rebuilt per value) are two
    # codings of the same Jacobian through the segments: equal to round-off; the first two
    # modes' J_alpha settle to 1e-3 from 4 to 8 segments (measured 2e-4)
    spec = load_example("damaren1998")
    theta = (0.0, np.pi / 2)
    exact = {n: fl.endpoint_node_measure(build_model(cut(spec, n)), theta)[:4] for n in (4, 8)}
    swept = fl.jalpha_sweep(cut(spec, 4), "mass_ratio", [10.0], theta).j_alpha[0][:4]
    np.testing.assert_allclose(swept, exact[4], rtol=1e-9)
    np.testing.assert_allclose(exact[8][:2], exact[4][:2], rtol=1e-3)


def test_the_linear_tip_deflection_output_of_a_cut_link_is_its_derivative():
    # about the 35 % sag the deflection of a cut link is not linear in q_e: the output row is
    # its Jacobian (checked by central differences of tip_deflections, step 1e-6: truncation
    # ~1e-12) and y_bar its value at the operating point
    model = build_model(_cantilever(4, "tip"))
    lin = fl.linearize(model, [0.0], "gravity", outputs=("tip_deflection",))
    q = lin.q_bar
    h = 1e-6
    fd = np.array([(tip_deflections(model, q + h * e)[0] - tip_deflections(model, q - h * e)[0])
                   / (2 * h) for e in np.eye(model.nq)])
    np.testing.assert_allclose(lin.C_q[0, 1:], fd[1:], atol=1e-8)
    assert lin.y_bar[0] == pytest.approx(tip_deflections(model, q)[0], rel=1e-14)


def test_the_mass_matrix_of_cut_links_holds_their_kinetic_energy():
    # 1/2 v^T M v from the compiled recursive mass matrix against the kinetic energy summed over
    # the deflected links point by point: Gauss-Legendre (16 points per segment: the modes are
    # smooth there, quadrature error < 1e-13) of 1/2 rho |p_dot|^2 with p_dot from the Python
    # kinematics' Jacobian, plus the tip masses; a two-link arm, 3 segments per link, at a
    # deformed state (no rotors or tip inertias, which this sum leaves out)
    link = Link(length=0.7, EI=2.0, mass=0.3, modes=2, tip=TipBody(0.4), segments=3)
    model = build_model(ArmSpec(links=(link, link)))
    rng = np.random.default_rng(7)
    q, v = rng.normal(size=model.nq) * 0.05, rng.normal(size=model.nq)
    nodes, weights = np.polynomial.legendre.leggauss(16)
    h = 0.7 / 3
    stations = np.concatenate([k * h + 0.5 * h * (nodes + 1) for k in range(3)])
    w = np.tile(0.5 * h * weights, 3)
    kinetic = 0.0
    for i in range(2):
        velocity = point_velocity(model, q, v, i, stations)
        kinetic += 0.5 * (0.3 / 0.7) * np.sum(w * np.sum(velocity**2, axis=1))
        kinetic += 0.5 * 0.4 * np.sum(point_velocity(model, q, v, i, 0.7) ** 2)
    M = mass_matrix(model, make_data(model), q)
    assert 0.5 * v @ M @ v == pytest.approx(kinetic, rel=1e-12)


def test_the_compiled_tips_follow_the_kinematics_through_the_segments():
    # the closed loop's tip kernel (one pass over the packed bodies) against the Python
    # kinematics (frames and Jacobians) on arms with a flexible base and a prismatic joint
    for name in ("mast_arm", "gantry_beam", "bascetta_prototype"):
        model = build_model(cut(load_example(name), 3))
        rng = np.random.default_rng(3)
        q, v = rng.normal(size=model.nq) * 0.05, rng.normal(size=model.nq)
        out = np.zeros((model.n_links, 4))
        link_tips(model.ilink, model.flink, model.modal, q, v, True, out)
        lengths = [link.length for link in model.spec.links]
        velocity = [point_velocity(model, q, v, i, lengths[i]) for i in range(model.n_links)]
        np.testing.assert_allclose(out[:, :2], tip_positions(model, q), atol=1e-14)
        np.testing.assert_allclose(out[:, 2:], velocity, atol=1e-13)


# --------------------------------------------------------------------------------------------
# dynamics
# --------------------------------------------------------------------------------------------
def test_free_motion_at_large_deflection_conserves_energy():
    # Damaren's arm, each link in 2 segments, released from a 49 % / 11 % static sag (gravity
    # then switched off) with a hub rate: no torque, damping or gravity, so E(t) = E(0); the
    # issue asks 1e-9 over 10 s (measured 1.4e-10: benchmarks/large_deflection_energy.py); 1 s
    # here (52,000 steps) keeps the suite fast
    spec = replace(cut(load_example("damaren1998"), 2), gravity=(0.0, -2.5))
    q0 = fl.static_equilibrium(build_model(spec), [0.0, 0.0])
    free = build_model(replace(spec, gravity=(0.0, 0.0)))
    assert abs(tip_deflections(free, q0)[0]) > 0.2 * 0.5
    v0 = np.zeros(free.nq)
    v0[0] = 0.5
    run = simulate(free, t_end=1.0, dt_out=0.01, q0=q0, v0=v0, rtol=1e-12, atol=1e-14)
    energy = run.total_energy
    assert run.status == "ok"
    assert np.max(np.abs(energy - energy[0])) / energy[0] < 1e-9


def test_spin_up_beam_converges_as_segments_are_added():
    # Kane, Ryan & Banerjee's spin-up beam (REFERENCES.md), 4 s of the prescribed ramp: the tip
    # deflection (3.4 % of the length) from 1, 2 and 4 segments of 3 modes converges (measured
    # 0.342673, 0.342419, 0.342333 m; 8 segments 0.342321 m: the changes fall 3x, then 7x per
    # doubling), and at this small deflection one frame is already within 0.1 %
    spec = loads_arm('[[link]]\nlength = 10.0\nEI = 1.4e4\nmass = 12.0\nmodes = 3\n')
    spin = JointTrajectory("spinup", np.zeros(1), np.array([6.0]), 15.0)
    tips = [simulate(build_model(cut(spec, n)), spin, t_end=4.0, dt_out=0.5, prescribed=[0],
                     rtol=1e-10, atol=1e-12).tip_deflection[-1, 0] for n in (1, 2, 4)]
    assert abs(tips[1] - tips[2]) < 0.5 * abs(tips[0] - tips[1])
    assert abs(tips[2] / tips[0] - 1) < 1e-3


# --------------------------------------------------------------------------------------------
# the user's side: the warning names the option, plain PD from the command line
# --------------------------------------------------------------------------------------------
def test_the_small_deflection_warning_names_segments():
    from flexarm.sim.summary import deflection_warnings

    warning, = deflection_warnings([0.43, 0.1])
    assert warning.startswith("link 1's tip deflects up to 43 %") and "segments = 8" in warning
    # a link already cut in 4 is within range up to 4 x 20 %: each segment turns by a quarter
    assert deflection_warnings([0.43], [4]) == []
    assert "set segments = 8" in deflection_warnings([0.9], [4])[0]      # doubled


def test_plain_joint_pd_from_the_command_line(tmp_path):
    from test_cli import run_fail, run_ok
    import json

    argv = ["simulate", "damaren1998", "--to", "10,30deg", "--duration", "2", "--t-end", "0.05",
            "--controller", "joint-pd", "--kp", "1000", "--kd", "2", "--json"]
    plain = json.loads(run_ok(*argv, "--feedforward", "none"))
    rigid = json.loads(run_ok(*argv))
    assert (plain["feedforward"], rigid["feedforward"]) == ("none", "rigid-inverse-dynamics")
    # the reference starts at rest, so the torques differ by the rigid arm's inverse dynamics:
    # at t = 0.05 s the PD alone has hardly started the arm
    assert plain["final_joint_coordinates"][0] < rigid["final_joint_coordinates"][0]
    err = run_fail("simulate", "damaren1998", "--controller", "feedforward", "--feedforward", "none")
    assert "--feedforward" in err and "expected controller 'joint-pd' or 'mu-tip'" in err
    run_file = tmp_path / "run.toml"
    run_file.write_text('[controller]\nkind = "joint-pd"\nfeedforward = "plain"\n')
    err = run_fail("simulate", "damaren1998", "--run", str(run_file))
    assert "run.toml: controller.feedforward 'plain': expected one of rigid, none" in err


def test_a_cut_arm_run_is_saved_and_exported_with_its_segments(tmp_path):
    from flexarm.arm.spec import loads_arm as read_arm
    from flexarm.sim.results import export_csv, load_result, save_result

    model = build_model(cut(load_example("damaren1998"), 2))
    q0 = np.zeros(model.nq)
    q0[model.n_links:] = 1e-3
    run = simulate(model, t_end=0.02, dt_out=0.01, q0=q0)
    save_result(run, tmp_path / "run.h5")
    back = load_result(tmp_path / "run.h5")
    np.testing.assert_array_equal(back.q, run.q)
    assert read_arm(back.meta["arm_file"]).links[0].segments == 2
    export_csv(run, tmp_path / "run.csv")
    header = (tmp_path / "run.csv").read_text().splitlines()
    assert any("q1s2.1" in line for line in header[:3])
