"""The spatial engine (issue 12, docs/spatial.md) against the independent spatial Lagrangian
reference (reference.spatial_lagrange), the planar engine, beam and shaft theory and the
conservation of energy."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from flexarm.arm.examples import load_example
from flexarm.arm.spec import ArmSpec, Link, SpatialLink, load_arm
from flexarm.engine import dynamics as planar
from flexarm.engine.model import build_model, make_data
from flexarm.engine.spatial_dynamics import (make_spatial_data, spatial_bias_forces, spatial_energy,
                                             spatial_forward_dynamics, spatial_mass_matrix,
                                             spatial_rnea, spatial_tip_jacobian, spatial_tip_pose)
from flexarm.engine.spatial_model import build_spatial_model
from flexarm.link.beam import clamped_free_roots
from reference.lagrange import seed_jet
from reference.spatial_lagrange import SpatialLagrangianArm
from spatial_arms import free_energy_drift, random_spatial_arm, random_state, released_start

# Both sides evaluate converged integrals (Gauss rules of 24 + 1.5 beta l and 48 stations: about
# 1e-14 relative); the differences observed are 1e-15..5e-14, so 1e-10 leaves a wide margin for
# round-off in ill-scaled arms while any wrong term (>= 1e-6 relative) fails.
TOL = 1e-10


def _scaled_mass_error(M, M_ref):
    """max |dM_ij| / sqrt(M_ii M_jj) (an SPD matrix has |M_ij| <= sqrt(M_ii M_jj))."""
    d = np.sqrt(np.diag(M_ref))
    return np.max(np.abs(M - M_ref) / np.outer(d, d))


def _relative(x, ref):
    return np.max(np.abs(x - ref)) / np.max(np.abs(ref))


CASES = [(1, (2, 2, 1)), (1, (4, 0, 2)), (2, (0, 3, 0)), (2, (2, 2, 1)), (3, (1, 4, 2)),
         (3, ((0, 0, 0), (3, 1, 2), (2, 2, 0))), (4, (2, 2, 1)), (4, ((4, 4, 2), (0, 0, 0), (1, 0, 1), (2, 3, 0)))]


@pytest.mark.parametrize("motor_model", ["complete", "approximate"])
@pytest.mark.parametrize("n_links, modes", CASES)
def test_engine_matches_the_spatial_reference(n_links, modes, motor_model):
    """M, bias and forward dynamics at random states, 1-4 links, 0-4 modes per bending plane,
    0-2 torsion modes, geared rotors, 3x3 tip/root/payload inertias, random axes and mounts."""
    spec = random_spatial_arm(n_links, modes, seed=n_links * 7 + len(str(modes)), damping=0.02)
    model = build_spatial_model(spec, motor_model=motor_model)
    data = make_spatial_data(model)
    ref = SpatialLagrangianArm(spec, motor_model=motor_model)
    assert model.nq == ref.nq
    for seed in range(2):
        q, v, _ = random_state(model.nq, seed)
        tau = np.random.default_rng(seed).normal(size=n_links)
        assert _scaled_mass_error(spatial_mass_matrix(model, data, q), ref.mass_matrix(q)) < TOL
        assert _relative(spatial_bias_forces(model, data, q, v), ref.bias_forces(q, v)) < TOL
        assert _relative(spatial_forward_dynamics(model, data, q, v, tau),
                         ref.forward_dynamics(q, v, tau)) < TOL


def test_inverse_and_forward_dynamics_are_inverse_and_energy_matches_the_reference():
    spec = random_spatial_arm(3, (2, 2, 1), seed=5)
    model, ref = build_spatial_model(spec), SpatialLagrangianArm(spec)
    data = make_spatial_data(model)
    q, v, a = random_state(model.nq, 3)
    f = spatial_rnea(model, data, q, v, a)
    assert _relative(spatial_forward_dynamics(model, data, q, v, f), a) < TOL
    mine, theirs = spatial_energy(model, data, q, v), ref.energy(q, v)
    for part in ("kinetic", "elastic", "gravitational"):
        assert abs(getattr(mine, part) - getattr(theirs, part)) < 1e-11 * abs(theirs.total) + 1e-14


def test_end_effector_pose_and_jacobian_match_the_reference():
    spec = random_spatial_arm(3, (2, 1, 1), seed=9)
    model, ref = build_spatial_model(spec), SpatialLagrangianArm(spec)
    data = make_spatial_data(model)
    q, _, _ = random_state(model.nq, 4)
    position, rotation = spatial_tip_pose(model, data, q)
    ref_position, ref_rotation = ref.end_effector(q)
    assert np.max(np.abs(position - ref_position)) < 1e-13
    assert np.max(np.abs(rotation - ref_rotation)) < 1e-13
    assert _relative(spatial_tip_jacobian(model, data, q), ref.end_effector_jacobian(q)) < 1e-12


@pytest.mark.parametrize("name", ["damaren1998", "bascetta_prototype", "morris_madani"])
@pytest.mark.parametrize("motor_model", ["complete", "approximate"])
def test_a_planar_arm_read_as_spatial_gives_the_planar_engines_answers(name, motor_model):
    """The same arm through the planar engine (modal integrals, planar recursion) and the spatial
    one (stations, 6-D recursion, O(n) articulated forward dynamics), with gravity in the plane."""
    spec = replace(load_example(name), gravity=(0.7, -9.81))
    p_model, s_model = build_model(spec, motor_model=motor_model), build_spatial_model(spec, motor_model=motor_model)
    p_data, s_data = make_data(p_model), make_spatial_data(s_model)
    assert s_model.nq == p_model.nq
    for seed in range(3):
        q, v, _ = random_state(p_model.nq, seed)
        tau = np.random.default_rng(seed).normal(size=spec.n_links)
        assert _scaled_mass_error(spatial_mass_matrix(s_model, s_data, q),
                                  planar.mass_matrix(p_model, p_data, q)) < TOL
        assert _relative(spatial_bias_forces(s_model, s_data, q, v),
                         planar.bias_forces(p_model, p_data, q, v)) < TOL
        assert _relative(spatial_forward_dynamics(s_model, s_data, q, v, tau),
                         planar.forward_dynamics(p_model, p_data, q, v, tau)) < TOL
        e_p, e_s = planar.energy(p_model, p_data, q, v), spatial_energy(s_model, s_data, q, v)
        assert abs(e_p.total - e_s.total) < 1e-11 * (abs(e_p.kinetic) + abs(e_p.potential))


# --------------------------------------------------------------------------------------------
# A single spatial link, joint locked: beam and shaft theory
# --------------------------------------------------------------------------------------------
def _shaft_link(modes=4, out_of_plane=4, torsion=3):
    E, G, rho = 70e9, 26e9, 2700.0
    b, h, l = 0.01, 0.03, 0.9                      # rectangle: width (out of plane) x height
    A, Iz, Iy = b * h, b * h**3 / 12, h * b**3 / 12
    a_, b_ = h, b
    J = a_ * b_**3 / 3 * (1 - 192 * b_ / (math.pi**5 * a_) * sum(
        math.tanh(n * math.pi * a_ / (2 * b_)) / n**5 for n in range(1, 60, 2)))
    spatial = SpatialLink(EI_y=E * Iy, GJ=G * J, polar_mass=rho * (Iy + Iz),
                          modes_out_of_plane=out_of_plane, torsion_modes=torsion)
    link = Link(length=l, EI=E * Iz, mass=rho * A * l, modes=modes, mode_kind="clamped-free", spatial=spatial)
    return ArmSpec(links=(link,), space="spatial"), dict(E=E, G=G, rho=rho, A=A, Iy=Iy, Iz=Iz, J=J, l=l)


def test_a_locked_spatial_link_has_the_exact_bending_and_torsion_frequencies():
    """Clamped-free Euler-Bernoulli bending in both planes, ``(beta l)^2 sqrt(EI / (rho A l^4))``,
    and the clamped-free shaft, ``(2k - 1) pi / (2 l) sqrt(GJ / (rho I_p))``: the elastic block
    of the engine's M and K at rest, eigenvalues to 1e-9 (the clamped-free basis is the exact
    modes, so only the quadrature's 1e-14 remains)."""
    spec, p = _shaft_link()
    model = build_spatial_model(spec)
    data = make_spatial_data(model)
    M = spatial_mass_matrix(model, data, np.zeros(model.nq))[1:, 1:]
    K = model.K[1:, 1:]
    omega = np.sort(np.sqrt(scipy.linalg.eigh(K, M, eigvals_only=True)))
    bl = clamped_free_roots(4)
    bending_z = bl**2 * np.sqrt(p["E"] * p["Iz"] / (p["rho"] * p["A"] * p["l"] ** 4))
    bending_y = bl**2 * np.sqrt(p["E"] * p["Iy"] / (p["rho"] * p["A"] * p["l"] ** 4))
    torsion = (2 * np.arange(1, 4) - 1) * np.pi / (2 * p["l"]) * np.sqrt(p["G"] * p["J"] / (p["rho"] * (p["Iy"] + p["Iz"])))
    exact = np.sort(np.concatenate([bending_z, bending_y, torsion]))
    assert np.max(np.abs(omega / exact - 1)) < 1e-9
    # and the spatial engine's modes are those of each plane (none mixes): in-plane roots first
    assert omega.size == 11


# --------------------------------------------------------------------------------------------
# Conservation of energy
# --------------------------------------------------------------------------------------------
def _free_energy_drift(spec, t_end=10.0, motor_model="complete"):
    model = build_spatial_model(spec, motor_model=motor_model)
    data = make_spatial_data(model)
    zero = np.zeros(model.n_links)
    n = model.nq

    def rhs(_t, x):
        return np.concatenate([x[n:], spatial_forward_dynamics(model, data, x[:n], x[n:], zero)])

    q0, v0, _ = random_state(n, 11, scale=0.05)
    v0[:model.n_links] *= 0.5
    sol = solve_ivp(rhs, (0.0, t_end), np.concatenate([q0, v0]), method="DOP853",
                    rtol=1e-12, atol=1e-12, dense_output=False, t_eval=np.linspace(0, t_end, 201))
    energies = np.array([spatial_energy(model, data, x[:n], x[n:]).total for x in sol.y.T])
    kinetic = max(spatial_energy(model, data, x[:n], x[n:]).kinetic for x in sol.y.T)
    return np.max(np.abs(energies - energies[0])) / kinetic, sol


def test_energy_is_conserved_over_ten_seconds_of_free_motion_of_a_spatial_arm_with_rotors():
    """Three joints (random axes), two bending planes and torsion per link, geared rotors
    (complete model), 3-D gravity, no damping, no torque: the total energy stays within 1e-9 of
    the peak kinetic energy over 10 s (DOP853 at rtol 1e-12; its own error is ~1e-11 here). Soft
    links (highest frequency about 70 rad/s) keep the run short."""
    spec = random_spatial_arm(3, (2, 2, 1), seed=21, stiffness=0.01)
    drift, sol = _free_energy_drift(spec)
    assert sol.success
    assert drift < 1e-9


def test_energy_is_conserved_in_free_motion_of_the_bundled_spatial_arm():
    """spatial_waist (waist, shoulder, elbow; two links bending in both planes and twisting, free
    frequencies up to 500 Hz; geared rotors, complete model; gravity; no damping, no torque),
    released undeformed with the joints turning: 0.5 s here (benchmarks/spatial_energy.py runs
    the Must-show's 10 s: 1e-14). Dormand-Prince 5(4) in machine code at rtol 1e-11 drifts by
    about 1e-14 of the peak kinetic energy, so 1e-9 (the issue's bound) fails only on a wrong
    term of the equations (any inconsistency between M, h and the energy is >= 1e-6 here)."""
    model = build_spatial_model(load_example("spatial_waist"))
    q0, v0 = released_start(model)
    result = free_energy_drift(model, q0, v0, 0.5, 1e-11, 1e-12, outputs=101)
    assert result["status"] == 0
    assert result["drift_over_peak_kinetic"] < 1e-9


# --------------------------------------------------------------------------------------------
# Complete and approximate motor models (Bascetta et al. section 2.2 and section 3)
# --------------------------------------------------------------------------------------------
def _two_models(spec):
    models = [build_spatial_model(spec, motor_model=mm) for mm in ("complete", "approximate")]
    return models, [make_spatial_data(m) for m in models]


def test_the_joint_equation_carries_bascettas_rotor_terms():
    """Joint 2 of a two-link spatial arm, at q_e = 0 with only in-plane elastic rates of link 1:
    complete minus approximate model is Bascetta's ``k_r I_m (w_dot_1 + Phi_r q_e'' + w_1 x
    Phi_r q_e_dot) . z_m`` (the rotor's axial momentum rate; gravity, links and tip bodies
    cancel). The mount's rates come from the shapes alone (``Phi_r = (psi(l) e_x, -phi_z'(l) e_y,
    phi_y'(l) e_z)`` per coordinate), not from the engine."""
    spec = random_spatial_arm(2, (2, 2, 1), seed=31)
    (complete, approximate), (dc, da) = _two_models(spec)
    rng = np.random.default_rng(4)
    q = np.zeros(complete.nq)
    q[:2] = rng.normal(size=2)
    q[complete.elastic_slice(1)] = 0.05 * rng.normal(size=5)      # link 2 may deform
    v, a = rng.normal(size=complete.nq), rng.normal(size=complete.nq)
    v[complete.elastic_slice(0)][2:] = 0.0
    v[complete.q_offsets[0] + 2:complete.q_offsets[0] + 5] = 0.0     # link 1: in-plane rates only
    diff = spatial_rnea(complete, dc, q, v, a) - spatial_rnea(approximate, da, q, v, a)
    link1, link2 = spec.links
    by, bz = complete.bases[0]
    l = link1.length
    columns = np.hstack([np.outer([0, 0, 1.0], by.shapes([l], 1)[:, 0]),
                         np.outer([0, -1.0, 0], bz.shapes([l], 1)[:, 0]),
                         np.outer([1.0, 0, 0], [math.sqrt(2.0)])])       # Phi_r (3, 5)
    axis1 = np.asarray(link1.spatial.axis) / np.linalg.norm(link1.spatial.axis)
    w1, w1_dot = v[0] * axis1, a[0] * axis1                            # link 1 frame
    e1 = complete.elastic_slice(0)
    from flexarm.engine.spatial_model import mounting_rotation
    z_m = mounting_rotation(link2) @ (np.asarray(link2.spatial.axis) / np.linalg.norm(link2.spatial.axis))
    k_r, I_m = link2.motor.gear_ratio, link2.motor.rotor_inertia
    bascetta = k_r * I_m * (w1_dot + columns @ a[e1] + np.cross(w1, columns @ v[e1])) @ z_m
    assert abs(diff[1] - bascetta) < 1e-12 * abs(bascetta)
    assert abs(k_r * I_m * np.cross(w1, columns @ v[e1]) @ z_m) > 1e-3 * abs(bascetta)  # exercised


def test_complete_and_approximate_models_agree_on_velocity_terms_in_planar_motion_only():
    """Planar arm (Bascetta's prototype): the two models' bias forces are identical and their
    mass matrices differ by a constant (the rotors' ``J_r (w_mount + N theta')`` is linear in v
    with constant coefficients). Spatial arm: the bias forces differ (gyroscopic terms)."""
    spec = replace(load_example("bascetta_prototype"), gravity=(0.0, -9.81))
    (c, a), (dc, da) = _two_models(spec)
    q1, v1, _ = random_state(c.nq, 1)
    q2, _, _ = random_state(c.nq, 2)
    bias = spatial_bias_forces(c, dc, q1, v1)
    assert np.max(np.abs(bias - spatial_bias_forces(a, da, q1, v1))) < 1e-12 * np.max(np.abs(bias))
    M1 = spatial_mass_matrix(c, dc, q1)
    dM1 = M1 - spatial_mass_matrix(a, da, q1)
    dM2 = spatial_mass_matrix(c, dc, q2) - spatial_mass_matrix(a, da, q2)
    # round-off of M itself (its largest entry N^2 J_r = 0.32) bounds the constancy check
    assert np.max(np.abs(dM1)) > 1e-6 and np.max(np.abs(dM1 - dM2)) < 1e-13 * np.max(np.abs(M1))
    spatial_spec = random_spatial_arm(3, (2, 2, 1), seed=8)
    (c, a), (dc, da) = _two_models(spatial_spec)
    q, v, _ = random_state(c.nq, 3)
    velocity_c = spatial_bias_forces(c, dc, q, v) - spatial_bias_forces(c, dc, q, 0 * v)
    velocity_a = spatial_bias_forces(a, da, q, v) - spatial_bias_forces(a, da, q, 0 * v)
    # measured 3e-5 of the velocity terms (dominated by the links' own centrifugal loads at unit
    # elastic rates), seven orders above the planar case's round-off
    assert np.max(np.abs(velocity_c - velocity_a)) > 1e-5 * np.max(np.abs(velocity_c))


# --------------------------------------------------------------------------------------------
# Spin-up of a beam about a horizontal hub axis, gravity on (Kane, Ryan & Banerjee 1987 beam)
# --------------------------------------------------------------------------------------------
def _spin_up(stiffening: bool, t_end: float = 20.0):
    """Kane's spin-up beam scaled to 1 m (rho A = 1.2 kg/m, EI = 150 N m^2: first frequency
    39.3 rad/s, gravity sag 1 % of its length) driven through ``theta = Omega/T (t^2/2 +
    (T/2pi)^2 (cos(2 pi t/T) - 1))`` to 60 rad/s in 15 s, its hub axis horizontal (mount roll
    pi/2: it turns in the vertical x-z plane) under gravity, with out-of-plane bending and
    torsion. Returns (times, in-plane and out-of-plane tip deflections, the solution)."""
    spatial = SpatialLink(mount_rpy=(math.pi / 2, 0.0, 0.0), EI_y=600.0, GJ=1.0,
                          polar_mass=1e-4, modes_out_of_plane=1, torsion_modes=1)
    link = Link(length=1.0, EI=150.0, mass=1.2, modes=2, mode_kind="clamped-free", spatial=spatial)
    spec = ArmSpec(links=(link,), gravity=(0.0, 0.0, -9.81), space="spatial")
    model = build_spatial_model(spec, geometric_stiffening=stiffening)
    data = make_spatial_data(model)
    Omega, Ts = 60.0, 15.0
    n = model.nq

    def joint(t):
        if t < Ts:
            c = 2 * math.pi / Ts
            return (Omega / Ts * (t**2 / 2 + (math.cos(c * t) - 1) / c**2),
                    Omega / Ts * (t - math.sin(c * t) / c), Omega / Ts * (1 - math.cos(c * t)))
        return Omega * (t - Ts / 2), Omega, 0.0

    def rhs(t, x):
        th, thd, thdd = joint(t)
        q = np.concatenate([[th], x[:n - 1]])
        v = np.concatenate([[thd], x[n - 1:]])
        a = np.zeros(n)
        a[0] = thdd
        elastic = spatial_rnea(model, data, q, v, a)[1:]
        M = spatial_mass_matrix(model, data, q)[1:, 1:]
        return np.concatenate([x[n - 1:], -np.linalg.solve(M, elastic)])

    by, bz = model.bases[0]

    def runaway(_t, x):                  # stop a diverging run once the tip is 1 m off
        return 1.0 - abs(by.shapes([1.0])[:, 0] @ x[:2])
    runaway.terminal = True
    sol = solve_ivp(rhs, (0.0, t_end), np.zeros(2 * (n - 1)), method="DOP853", rtol=1e-7, atol=1e-9,
                    t_eval=np.linspace(0, t_end, 321), events=runaway)
    w_y = by.shapes([1.0])[:, 0] @ sol.y[:2]
    w_z = bz.shapes([1.0])[:, 0] @ sol.y[2:3]
    return sol.t, w_y, w_z, sol


def test_a_spatial_spin_up_beam_under_gravity_stays_bounded_with_stiffening():
    """With geometric stiffening the tip deflection stays bounded: 2 cm while the beam is slow,
    then the gravity load (at the spin rate in the link frame) crosses the stiffened first
    frequency near 1.11 x 39.3 rad/s (t ~ 9.5 s) and leaves an undamped vibration of about 0.18 m
    that no longer grows; gravity lies in the bending plane, so the out-of-plane modes stay at
    rest. With stiffening off, centrifugal softening past 39.3 rad/s makes it diverge."""
    t, w_y, w_z, sol = _spin_up(True, t_end=16.0)
    assert sol.status == 0
    assert np.max(np.abs(w_y[t < 8.0])) < 0.05
    after, late = (t > 11.0) & (t <= 13.5), t > 13.5
    assert np.max(np.abs(w_y)) < 0.3 and np.max(np.abs(w_y[late])) < 1.1 * np.max(np.abs(w_y[after]))
    assert np.max(np.abs(w_z)) < 1e-9
    t, w_y, _, sol = _spin_up(False, t_end=16.0)
    assert sol.status == 1 and t[-1] < 16.0            # the 1 m event fired: divergence


# --------------------------------------------------------------------------------------------
# Modes linearised about a configuration
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("joints", ["free", "locked"])
def test_spatial_modes_of_a_planar_arm_are_the_planar_modes(joints):
    """Damaren's arm at theta = (0.3, 1.2), with gravity in its plane for free joints (locked
    joints under gravity are unstable there): the spatial linearisation (finite-difference
    gravity stiffness, step 1e-6) against flexarm.linear.modes (planar engine) to 1e-6 relative
    (the differences' truncation error is ~1e-10)."""
    from flexarm.linear import modes
    from flexarm.linear.spatial_modes import spatial_modes

    spec = replace(load_example("damaren1998"), gravity=(0.0, -9.81) if joints == "free" else (0.0, 0.0))
    theta = np.array([0.3, 1.2])
    planar_hz = np.asarray(modes(build_model(spec), theta, joints=joints).frequencies_hz)
    spatial_hz = spatial_modes(build_spatial_model(spec), theta, joints=joints)
    assert np.max(np.abs(spatial_hz / planar_hz - 1)) < 1e-6


def test_flexarm_modes_runs_on_the_bundled_spatial_arm():
    """``flexarm modes spatial_waist --joints locked --json`` prints the library's frequencies
    (8 elastic coordinates), ascending and positive at rest under gravity."""
    import json
    import subprocess
    import sys

    from flexarm.linear.spatial_modes import spatial_modes

    run = subprocess.run([sys.executable, "-c", "from flexarm.cli import main; main(['modes', 'spatial_waist', '--joints', 'locked', '--json'])"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    hz = np.array(json.loads(run.stdout)["frequencies_hz"])
    expected = spatial_modes(build_spatial_model(load_example("spatial_waist")), joints="locked")
    assert hz.size == 8 and np.all(hz > 1.0) and np.all(np.diff(hz) > 0)
    assert np.max(np.abs(hz / expected - 1)) < 1e-12


def test_the_3d_picture_follows_the_reference_chain(tmp_path):
    """The drawn centre lines end at the reference's joint points and end effector (its own
    chain of frames), and the figure is written."""
    from flexarm.sim.spatial_plot import plot_spatial_arm, spatial_centre_lines

    spec = load_example("spatial_waist")
    model, ref = build_spatial_model(spec), SpatialLagrangianArm(spec)
    q, _, _ = random_state(model.nq, 6, scale=0.05)
    lines = spatial_centre_lines(model, q)
    assert np.max(np.abs(lines[-1][-1] - ref.end_effector(q)[0])) < 1e-13
    assert all(np.max(np.abs(a[-1] - b[0])) < 1e-15 for a, b in zip(lines, lines[1:]))
    plot_spatial_arm(model, q, str(tmp_path / "arm.png"), scale=5.0)
    assert (tmp_path / "arm.png").stat().st_size > 5000


def test_the_3d_picture_draws_the_flexible_base(tmp_path):
    """The mast of tests/data/spatial_slider_mast.toml: straight up from the origin to 0.6 m at
    rest (mount pitch -pi/2), and, deflected, its tip where the reference chain puts it and where
    link 1's root starts."""
    from flexarm.sim.spatial_plot import plot_spatial_arm, spatial_centre_lines

    spec = load_arm(Path(__file__).parent / "data" / "spatial_slider_mast.toml")
    model, ref = build_spatial_model(spec), SpatialLagrangianArm(spec)
    mast = spatial_centre_lines(model, np.zeros(model.nq), base=True)[-1]
    assert np.max(np.abs(mast[[0, -1]] - [[0, 0, 0], [0, 0, 0.6]])) < 1e-15
    assert np.max(np.abs(mast[:, :2])) < 1e-15 and np.all(np.diff(mast[:, 2]) > 0)
    q, _, _ = random_state(model.nq, 7, scale=0.05)
    *links, mast = spatial_centre_lines(model, q, base=True)
    particles = ref._bodies(seed_jet(q, None, 0, 0))[0]
    tip = particles[2 if ref.links[0].root_m else 1][0][0].val        # the mast's tip particle
    assert np.max(np.abs(mast[-1] - tip)) < 1e-13
    assert np.max(np.abs(mast[-1] - links[0][0])) < 1e-15
    assert len(spatial_centre_lines(model, q)) == spec.n_links       # the links alone by default
    plot_spatial_arm(model, q, str(tmp_path / "mast.png"), scale=5.0)
    assert (tmp_path / "mast.png").stat().st_size > 5000


def test_the_mode_shapes_of_links_on_a_flexible_base():
    """x, points and shapes of spatial_modal have a row per link, the straight links' stations
    spanning the file's 0.5 and 0.4 m; the mast's are apart (base_x, ...): straight up from the
    clamp to 0.6 m, held at the clamp, carrying link 1's root at its tip."""
    from flexarm.linear.spatial_modes import spatial_modal

    model = build_spatial_model(load_arm(Path(__file__).parent / "data" / "spatial_slider_mast.toml"))
    result = spatial_modal(model, joints="locked")
    assert result.x.shape[0] == result.points.shape[0] == result.shapes.shape[1] == 2
    np.testing.assert_allclose(result.x[:, -1], [0.5, 0.4], rtol=0, atol=1e-15)
    spans = np.linalg.norm(np.diff(result.points, axis=1), axis=2).sum(axis=1)
    np.testing.assert_allclose(spans, [0.5, 0.4], rtol=1e-12)
    mast, sway = result.base_points, result.base_shapes
    assert result.base_x[-1] == pytest.approx(0.6, abs=1e-15)
    assert np.max(np.abs(mast[:, :2])) < 1e-15 and mast[-1, 2] == pytest.approx(0.6, abs=1e-15)
    assert np.all(sway[:, 0] == 0) and np.abs(sway[:, -1]).max() > 0.1
    np.testing.assert_allclose(sway[:, -1], result.shapes[:, 0, 0], atol=1e-9)


# --------------------------------------------------------------------------------------------
# Arm files
# --------------------------------------------------------------------------------------------
SPATIAL_FILE = """
space = "spatial"
gravity = [0.0, 0.0, -9.81]
[[link]]
length = 0.5
EI = 100.0
mass = 1.0
modes = 1
axis = [0.0, 1.0, 0.0]
"""


@pytest.mark.parametrize("text, key, expected", [
    (SPATIAL_FILE.replace('space = "spatial"\n', "").replace("[0.0, 0.0, -9.81]", "[0.0, -9.81]"),
     "link[1].axis", 'write space = "spatial"'),
    (SPATIAL_FILE.replace("[0.0, 0.0, -9.81]", "[0.0, -9.81]"), "gravity", "array of 3"),
    (SPATIAL_FILE + "torsion_modes = 1\n", "link[1].GJ", "torsional stiffness"),
    (SPATIAL_FILE + "[link.tip]\nmass = 1.0\ninertia_matrix = [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n",
     "link[1].tip.inertia_matrix", "positive semi-definite"),
    (SPATIAL_FILE.replace('space = "spatial"', 'space = "spacial"'), "space", "did you mean 'spatial'"),
])
def test_spatial_arm_file_mistakes_are_one_line_errors(text, key, expected):
    from flexarm.arm.spec import loads_arm
    from flexarm.errors import ArmFileError

    with pytest.raises(ArmFileError) as error:
        loads_arm(text, "arm.toml")
    message = str(error.value)
    assert "\n" not in message and key in message and expected in message, message


def test_a_spatial_file_round_trips_and_derives_its_section_numbers():
    from flexarm.arm.spec import dump_arm, loads_arm

    spec = load_example("spatial_waist")
    assert loads_arm(dump_arm(spec)) == spec and spec.space == "spatial" and spec.nq == 11
    link = spec.links[1]
    b, h = link.section.width, link.section.height          # 0.04 out of plane, 0.005 in plane
    assert math.isclose(link.spatial.EI_y, 70e9 * h * b**3 / 12, rel_tol=1e-12)
    assert math.isclose(link.spatial.polar_mass, 2700.0 * (b * h**3 + h * b**3) / 12, rel_tol=1e-12)
    assert math.isclose(link.spatial.GJ, 26e9 * link.section.torsion_constant, rel_tol=1e-12)
