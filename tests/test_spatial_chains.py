"""Spatial chains with prismatic joints and a flexible base (issue 12's engine line; docs/spatial.md
section 13): the engine against the independent Lagrangian reference, planar chains written as
spatial arms against the planar engine, conservation of energy, the base's beam frequencies,
and the commands on a test arm file."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize

from flexarm.arm.examples import load_example
from flexarm.arm.spec import ArmSpec, Link, SpatialLink, load_arm
from flexarm.engine import dynamics as planar
from flexarm.engine.model import build_model, make_data
from flexarm.engine.spatial_dynamics import (make_spatial_data, spatial_bias_forces, spatial_energy,
                                             spatial_forward_dynamics, spatial_mass_matrix,
                                             spatial_rnea, spatial_tip_jacobian, spatial_tip_pose)
from flexarm.engine.spatial_model import build_spatial_model
from flexarm.link.beam import clamped_free_roots
from reference.spatial_lagrange import SpatialLagrangianArm
from spatial_arms import free_energy_drift, random_spatial_arm, random_state, released_start
from test_chains import make_config

ARM_FILE = Path(__file__).parent / "data" / "spatial_slider_mast.toml"

# Both sides evaluate converged integrals (the engine's Gauss rule of 24 + 1.5 beta l points,
# the reference's 48 stations: ~1e-14 relative); observed differences are 1e-14 (M, h) and 1e-12
# (forward dynamics, through a solve with the stiff modes), so 1e-10
# (relative to the largest entry) leaves room for round-off in ill-scaled arms while a wrong
# term (>= 1e-6 relative at these random states) fails.
TOL = 1e-10


def _relative(x, ref):
    return float(np.max(np.abs(np.asarray(x) - ref)) / np.max(np.abs(ref)))


# (links, modes (in-plane, out-of-plane, torsion) per link, prismatic links, base modes or None)
CASES = [(1, (2, 2, 1), (0,), None), (1, (1, 1, 1), (), (2, 2, 1)), (2, (2, 1, 0), (1,), (1, 1, 1)),
         (2, (0, 2, 1), (0,), None), (3, (1, 2, 1), (0, 2), (2, 1, 1)),
         (3, ((0, 0, 0), (2, 1, 1), (1, 1, 0)), (1,), (0, 0, 0)), (4, (1, 0, 1), (1, 3), (1, 2, 0)),
         (4, (2, 2, 1), (0, 1, 2, 3), (0, 1, 0))]


@pytest.mark.parametrize("motor_model", ["complete", "approximate"])
@pytest.mark.parametrize("n_links, modes, prismatic, base", CASES)
def test_engine_matches_the_reference_with_prismatic_joints_and_a_flexible_base(
        n_links, modes, prismatic, base, motor_model):
    """M, bias and forward dynamics at a random state (joint travel ~0.3 m), 1-4 links mixing
    revolute and prismatic joints (random slide axes and mounts), 0-2 modes per bending plane,
    0-1 torsion modes, geared rotors, 3x3 tip/root/payload inertias, 3-D gravity, modal damping,
    with and without a flexible base (itself 0-2 modes per plane, 0-1 torsion, randomly mounted)."""
    spec = random_spatial_arm(n_links, modes, seed=3 * n_links + len(prismatic), damping=0.02,
                              prismatic=prismatic, base=base)
    model = build_spatial_model(spec, motor_model=motor_model)
    data = make_spatial_data(model)
    ref = SpatialLagrangianArm(spec, motor_model=motor_model)
    assert model.nq == ref.nq == spec.nq
    q, v, _ = random_state(model.nq, n_links + (motor_model == "complete"))
    tau = np.random.default_rng(n_links).normal(size=n_links)
    assert _relative(spatial_mass_matrix(model, data, q), ref.mass_matrix(q)) < TOL
    assert _relative(spatial_bias_forces(model, data, q, v), ref.bias_forces(q, v)) < TOL
    assert _relative(spatial_forward_dynamics(model, data, q, v, tau), ref.forward_dynamics(q, v, tau)) < TOL


def test_energy_kinematics_and_inverse_dynamics_match_the_reference_on_a_slide_on_a_mast():
    """Energy (each part), end-effector pose and Jacobian against the reference, and forward
    dynamics inverting the inverse dynamics under a full generalised force."""
    spec = random_spatial_arm(3, (1, 1, 1), seed=17, prismatic=(1,), base=(2, 1, 1))
    model, ref = build_spatial_model(spec), SpatialLagrangianArm(spec)
    data = make_spatial_data(model)
    q, v, a = random_state(model.nq, 8)
    mine, theirs = spatial_energy(model, data, q, v), ref.energy(q, v)
    for part in ("kinetic", "elastic", "gravitational"):
        assert abs(getattr(mine, part) - getattr(theirs, part)) < 1e-11 * abs(theirs.kinetic)
    position, rotation = spatial_tip_pose(model, data, q)
    ref_position, ref_rotation = ref.end_effector(q)
    assert np.max(np.abs(position - ref_position)) < 1e-13
    assert np.max(np.abs(rotation - ref_rotation)) < 1e-13
    assert _relative(spatial_tip_jacobian(model, data, q), ref.end_effector_jacobian(q)) < 1e-12
    f = spatial_rnea(model, data, q, v, a)
    assert _relative(spatial_forward_dynamics(model, data, q, v, f), a) < TOL


# --------------------------------------------------------------------------------------------
# Planar chains read as spatial arms
# --------------------------------------------------------------------------------------------
PLANAR = ["gantry_beam", "mast_arm", 0, 1, 2, 5, 8]
"""Bundled planar chains (a gantry: prismatic + hanging beam; a flexible mast) and random ones
of tests/test_chains.py (seed 0: a lone prismatic link; 1: prismatic + revolute; 2:
prismatic-prismatic on a flexible base; 5, 8: mixed chains of 1-4 links on a base), joint
angles on the slides included."""


def _planar_spec(case):
    if isinstance(case, str):
        return replace(load_example(case), gravity=(0.4, -9.81)), True, "complete"
    return make_config(case)


@pytest.mark.parametrize("case", PLANAR)
def test_a_planar_chain_read_as_spatial_gives_the_planar_engines_answers(case):
    """The planar engine (modal integrals, planar recursion) and the spatial one (stations, 6-D
    recursion): M, bias and forward dynamics to 1e-10 at random states, and the frequencies
    (free and locked joints, no gravity: M and K only, so no finite differences): omega^2 to
    1e-10 of the largest."""
    from flexarm.linear import modes
    from flexarm.linear.spatial_modes import spatial_modes

    spec, stiffening, motor_model = _planar_spec(case)
    p_model = build_model(spec, geometric_stiffening=stiffening, motor_model=motor_model)
    s_model = build_spatial_model(spec, geometric_stiffening=stiffening, motor_model=motor_model)
    p_data, s_data = make_data(p_model), make_spatial_data(s_model)
    assert s_model.nq == p_model.nq and s_model.q_names[:spec.n_links] == tuple(p_model.q_names[:spec.n_links])
    rng = np.random.default_rng(42)
    for _ in range(2):
        n, nq = spec.n_links, p_model.nq
        q = np.concatenate([rng.uniform(-1.0, 1.0, n), 0.05 * rng.normal(size=nq - n)])
        v = np.concatenate([rng.normal(size=n), 0.5 * rng.normal(size=nq - n)])
        tau = rng.normal(size=n)
        assert _relative(spatial_mass_matrix(s_model, s_data, q), planar.mass_matrix(p_model, p_data, q)) < TOL
        assert _relative(spatial_bias_forces(s_model, s_data, q, v), planar.bias_forces(p_model, p_data, q, v)) < TOL
        assert _relative(spatial_forward_dynamics(s_model, s_data, q, v, tau),
                         planar.forward_dynamics(p_model, p_data, q, v, tau)) < TOL
    if p_model.nq == spec.n_links:
        return
    still = replace(spec, gravity=(0.0, 0.0))
    theta = rng.uniform(-1.0, 1.0, spec.n_links)
    for joints in ("free", "locked"):
        planar_hz = np.asarray(modes(build_model(still, motor_model=motor_model), theta, joints=joints).frequencies_hz)
        spatial_hz = spatial_modes(build_spatial_model(still, motor_model=motor_model), theta, joints=joints)
        assert planar_hz.size == spatial_hz.size
        # the eigenvalues omega^2 of two equal (M, K) within round-off: their error is bounded by
        # eps x the largest (Weyl), so a low mode of a stiff chain (0.6 Hz beside 3.6 kHz: a
        # condition of 3e7) moves by ~1e-9 of itself while the eigenvalues agree to 1e-16 of
        # the largest; 1e-10 of the largest, and 1e-7 of each frequency
        assert np.max(np.abs(spatial_hz**2 - planar_hz**2)) < TOL * planar_hz[-1] ** 2
        assert np.max(np.abs(spatial_hz / planar_hz - 1)) < 1e-7


def test_a_planar_slide_on_a_mast_written_as_a_spatial_file_gives_the_planar_answers():
    """A planar file (flexible base, a slide with a joint angle, a revolute wrist) rewritten with
    ``space = "spatial"``, a 3-D gravity and the slide's axis ``[cos b, -sin b, 0]`` (the planar
    slide runs along its mounting frame's x axis, the spatial one along its axis in the link
    frame turned by joint_angle b): the same M and bias to 1e-10."""
    from flexarm.arm.spec import loads_arm

    links = """
[[link]]
length = 0.6
EI = 40.0
mass = 0.7
modes = 2
joint = "prismatic"
joint_angle = -0.4
{axis}
[link.motor]
rotor_inertia = 1e-5
gear_ratio = 200.0
stator_mass = 0.3
stator_inertia = 1e-4
[[link]]
length = 0.5
EI = 20.0
mass = 0.4
modes = 1
[link.motor]
rotor_inertia = 2e-5
gear_ratio = 30.0
stator_mass = 0.2
stator_inertia = 1e-4
[base]
length = 0.8
EI = 500.0
mass = 1.5
modes = 2
joint_angle = 1.2
[base.tip]
mass = 0.4
inertia = 0.003
"""
    b = -0.4
    planar_spec = loads_arm("gravity = [0.3, -9.81]\n" + links.format(axis=""))
    spatial_spec = loads_arm('space = "spatial"\ngravity = [0.3, -9.81, 0.0]\n'
                             + links.format(axis=f"axis = [{float(np.cos(b))!r}, {float(-np.sin(b))!r}, 0.0]"))
    p_model, s_model = build_model(planar_spec), build_spatial_model(spatial_spec)
    p_data, s_data = make_data(p_model), make_spatial_data(s_model)
    q, v, _ = random_state(p_model.nq, 4)
    assert _relative(spatial_mass_matrix(s_model, s_data, q), planar.mass_matrix(p_model, p_data, q)) < TOL
    assert _relative(spatial_bias_forces(s_model, s_data, q, v), planar.bias_forces(p_model, p_data, q, v)) < TOL


# --------------------------------------------------------------------------------------------
# Conservation of energy; the base's beam frequencies
# --------------------------------------------------------------------------------------------
def test_energy_is_conserved_in_free_motion_of_a_slide_on_a_flexible_mast():
    """Three joints (revolute, prismatic, revolute; random axes and slide), two bending planes
    and torsion per link and on the flexible base, geared rotors (complete model), 3-D gravity,
    no damping, no force, 3 s (the slide runs down under gravity: the kinetic energy grows from
    ~17 J to ~3 kJ): the total energy stays within 1e-9 of the peak kinetic energy and of the
    initial total (Dormand-Prince 5(4) in machine code at rtol 1e-12: observed 5e-13 and 9e-11,
    3470 steps; a wrong term of M, h or the energy is >= 1e-6). Soft links keep the run to about
    a second of CPU."""
    model = build_spatial_model(random_spatial_arm(3, (1, 1, 1), seed=23, stiffness=0.02,
                                                   prismatic=(1,), base=(1, 1, 1)))
    q0, v0 = released_start(model)
    result = free_energy_drift(model, q0, v0, 3.0, 1e-12, 1e-14, outputs=301)
    assert result["status"] == 0
    assert result["drift_over_peak_kinetic"] < 1e-9
    assert result["drift_over_initial_total"] < 1e-9


def _clamped_tip_mass_roots(mu: float, count: int) -> np.ndarray:
    """Roots b = beta l of the cantilever with a tip mass (mu = tip / beam mass, no tip inertia):
    ``1 + cos b cosh b + mu b (cos b sinh b - sin b cosh b) = 0`` (docs/REFERENCES), scaled by
    cosh b and bracketed on a fine grid."""
    def f(b):
        return 1 / np.cosh(b) + np.cos(b) + mu * b * (np.cos(b) * np.tanh(b) - np.sin(b))

    grid = np.linspace(0.5, 4 * count + 2, 20000)
    values = f(grid)
    brackets = np.nonzero(np.sign(values[:-1]) != np.sign(values[1:]))[0][:count]
    return np.array([scipy.optimize.brentq(f, grid[k], grid[k + 1], xtol=1e-15) for k in brackets])


@pytest.mark.parametrize("mu", [0.0, 0.5])
def test_a_locked_light_arm_on_a_flexible_base_has_the_bases_beam_and_shaft_frequencies(mu):
    """A rigid link of 1e-12 of the base's mass on a flexible base (3 + 3 bending and 2 torsion
    modes, tilted by a random mount), joint locked, no gravity: the elastic modes are the base's
    cantilever modes in both planes, ``(beta l)^2 sqrt(EI / (rho A l^4))``, with beta l the
    clamped-free roots (mu = 0) or those of the frequency equation with a tip mass of mu times the
    base's mass (a point mass, the base's [base.tip]; mu = 0.5: 1.41996, 4.11113, 7.19034 in
    docs/REFERENCES), and the clamped-free shaft's ``(2k - 1) pi / (2 l) sqrt(GJ / rho I_p)``
    (a point mass adds no polar inertia). The bases (clamped-free, clamped-tip with that tip mass)
    hold the exact mode shapes, so only the quadrature's ~1e-14 and the arm's mass (a relative
    shift ~1e-12) remain: 1e-9. Revolute and prismatic joint alike."""
    from flexarm.arm.spec import TipBody
    from flexarm.linear.spatial_modes import spatial_modes

    l, rho_a, EI, EI_y, GJ, polar = 0.9, 2.4, 800.0, 300.0, 150.0, 0.004
    base = Link(length=l, EI=EI, mass=rho_a * l, modes=3, mode_kind="clamped-tip" if mu else "clamped-free",
                joint_angle=0.7, tip=TipBody(mass=mu * rho_a * l) if mu else None,
                spatial=SpatialLink(mount_rpy=(0.3, -0.5, 0.2), EI_y=EI_y, GJ=GJ,
                                    polar_mass=polar, modes_out_of_plane=3, torsion_modes=2))
    arm = Link(length=0.5, EI=1.0, mass=1e-12 * rho_a * l, modes=0, spatial=SpatialLink(axis=(0.2, 0.5, 0.8)))
    bl = _clamped_tip_mass_roots(mu, 3) if mu else clamped_free_roots(3)
    if mu == 0.5:
        assert np.max(np.abs(bl - [1.41996, 4.11113, 7.19034])) < 1e-5
    exact = np.sort(np.concatenate([bl**2 * np.sqrt(EI / (rho_a * l**4)), bl**2 * np.sqrt(EI_y / (rho_a * l**4)),
                                    (2 * np.arange(1, 3) - 1) * np.pi / (2 * l) * np.sqrt(GJ / polar)]))
    for joint in ("revolute", "prismatic"):
        spec = ArmSpec(links=(replace(arm, joint=joint),), base=base, space="spatial")
        hz = spatial_modes(build_spatial_model(spec), np.array([0.4]), joints="locked")
        assert hz.size == 8
        assert np.max(np.abs(2 * np.pi * hz / exact - 1)) < 1e-9


def test_a_rigid_base_is_a_column_carrying_joint_one_at_its_tip():
    """With the base rigid (no modes) the arm's M and bias are those of the same arm on the
    ground, its first joint mounted at the column's tip (the column's mounting times the joint's
    own, one roll-pitch-yaw), and its end effector moved by the column: the base row of the
    chain carries joint 1 (and its stator, then fixed) exactly as the ground does."""
    from flexarm.engine.spatial_model import mounting_rotation

    spec = random_spatial_arm(2, (1, 1, 1), seed=31, prismatic=(1,), base=(0, 0, 0))
    column = build_spatial_model(spec)
    q, v, _ = random_state(column.nq, 2)
    rotation = mounting_rotation(spec.base)
    first = spec.links[0]
    mount = rotation @ mounting_rotation(first)                    # = Rz(yaw) Ry(pitch) Rx(roll)
    rpy = (np.arctan2(mount[2, 1], mount[2, 2]), -np.arcsin(mount[2, 0]), np.arctan2(mount[1, 0], mount[0, 0]))
    moved = replace(first, joint_angle=0.0, spatial=replace(first.spatial, mount_rpy=rpy))
    ground = build_spatial_model(replace(spec, base=None, links=(moved,) + spec.links[1:]))
    data, ground_data = make_spatial_data(column), make_spatial_data(ground)
    assert _relative(spatial_mass_matrix(column, data, q), spatial_mass_matrix(ground, ground_data, q)) < TOL
    assert _relative(spatial_bias_forces(column, data, q, v), spatial_bias_forces(ground, ground_data, q, v)) < TOL
    shift = rotation @ np.array([spec.base.length, 0.0, 0.0])
    assert np.max(np.abs(spatial_tip_pose(column, data, q)[0] - shift
                         - spatial_tip_pose(ground, ground_data, q)[0])) < 1e-13


# --------------------------------------------------------------------------------------------
# Arm files and commands
# --------------------------------------------------------------------------------------------
def test_the_test_arm_file_loads_round_trips_and_packs_its_base_after_the_joints():
    from flexarm.arm.spec import dump_arm, loads_arm

    spec = load_arm(ARM_FILE)
    assert loads_arm(dump_arm(spec)) == spec
    assert spec.links[1].spatial.axis == (1.0, 0.0, 0.0)          # a slide's default axis
    assert spec.links[0].spatial.axis == (0.0, 0.0, 1.0)
    model = build_spatial_model(spec)
    assert model.nq == spec.nq == 10
    assert model.q_names[:5] == ("theta1", "theta2", "qb.y1", "qb.z1", "qb.t1")
    assert model.base_modes == (1, 1, 1) and model.q_offsets == (5, 8)


def test_flexarm_check_and_modes_run_on_a_slide_on_a_flexible_mast():
    """``flexarm check`` and ``flexarm modes --joints locked --json`` on the test arm file: the
    library's frequencies (8 elastic coordinates: the mast's 3, the arm's 3, the slide's 2)."""
    from flexarm.linear.spatial_modes import spatial_modes

    code = ("from flexarm.cli import main; import sys; main(['check', sys.argv[1]]); "
            "main(['modes', sys.argv[1], '--joints', 'locked', '--json'])")
    run = subprocess.run([sys.executable, "-c", code, str(ARM_FILE)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "prismatic" in run.stdout and "flexible base" in run.stdout
    hz = np.array(json.loads(run.stdout[run.stdout.index("{"):])["frequencies_hz"])
    expected = spatial_modes(build_spatial_model(load_arm(ARM_FILE)), joints="locked")
    assert hz.size == 8 and np.all(hz > 1.0)
    assert np.max(np.abs(hz / expected - 1)) < 1e-12


def test_joint_pd_drives_the_slide_on_the_mast_and_the_energy_audit_closes():
    """``simulate`` with the default joint PD and rigid feedforward on the test arm file (a waist
    on a flexible mast, a slide; gravity; 1 % modal damping), 0.5 s quintic to (20 deg, 0.2 m),
    0.6 s run: ``E(t) - E(0) = W - D`` with W and D integrated with the state, so the audit error
    is an integration error, of the order of rtol (1e-6 per step) times the energy exchanged:
    asserted below rtol of the peak (measured 1.1e-7; a missing or wrong power term, the slide's
    force times its rate say, is of the order of the energy exchanged); and both joints go most
    of the way (the feedforward carries the move)."""
    from flexarm.control.plan import plan_run
    from flexarm.sim.simulate import simulate

    model = build_spatial_model(load_arm(ARM_FILE))
    target = np.array([np.radians(20.0), 0.2])
    plan = plan_run(model, to=target, duration=0.5, t_end=0.6, controller="joint-pd")
    result = simulate(model, plan.trajectory, plan.controller, **plan.settings)
    assert result.status == "ok"
    assert result.audit().max_percent / 100 < 1e-6
    assert result.dissipated[-1] > 0.0
    moved = result.theta[-1] - result.theta[0]
    assert np.all(np.abs(moved - (target - result.theta[0])) < 0.2 * np.abs(target - result.theta[0]))
