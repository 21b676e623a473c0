"""The linear analyses of spatial arms (issue 12, docs/spatial.md section 11): J_alpha, the
state-space model, Damaren's transfer matrix and the mode-shape picture, against the planar
analyses (a planar arm written as a spatial file), the closed-form pinned-free beam, the
eigenproblem of the modes, and a finite-difference linearisation of two independent forward
dynamics (the spatial engine's articulated-body recursion and the Lagrangian reference)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg

from flexarm.arm.examples import load_example
from flexarm.arm.spec import ArmSpec, Link, SpatialLink
from flexarm.engine.model import build_model
from flexarm.engine.spatial_dynamics import make_spatial_data, spatial_forward_dynamics, spatial_mass_matrix
from flexarm.engine.spatial_model import build_spatial_model
from flexarm.errors import OptionError
from flexarm.linear import lemma1_residual, linearize, load_npz, modes, transfer_matrix
from flexarm.linear.spatial_modes import (spatial_endpoint_node_measure, spatial_lemma1_residual, spatial_modal,
                                          spatial_task_jacobians)
from flexarm.linear.spatial_state_space import spatial_linearize, spatial_transfer_matrix
from reference.spatial_lagrange import SpatialLagrangianArm
from spatial_arms import random_spatial_arm

PLANAR_OUTPUTS = ("theta", "theta_dot", "end_effector", "tip_deflection")


def _relative(x, ref):
    return np.max(np.abs(np.asarray(x) - ref)) / np.max(np.abs(ref))


def _planar_arms():
    """Damaren's arm (2 links), its first link alone (1), a three-link extension, Bascetta's
    geared prototype; each with the task rows that make the planar default task."""
    damaren = replace(load_example("damaren1998"), gravity=(0.4, -9.81))
    one = replace(damaren, links=damaren.links[:1], initial_theta=(0.3,))
    three = replace(damaren, links=damaren.links + damaren.links[1:], initial_theta=(0.3, 1.2, -0.7))
    bascetta = replace(load_example("bascetta_prototype"), gravity=(0.0, -9.81), initial_theta=(0.4, 0.9))
    return [("damaren 2 links", replace(damaren, initial_theta=(0.3, 1.2)), ("x", "y")),
            ("damaren 1 link", one, "position"), ("damaren 3 links", three, ("x", "y", "rz")),
            ("bascetta", bascetta, ("x", "y"))]


# --------------------------------------------------------------------------------------------
# (a) a planar arm written as a spatial file
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("label, spec, task", _planar_arms(), ids=[a[0] for a in _planar_arms()])
def test_a_planar_arm_read_as_spatial_gives_the_planar_jalpha_state_space_and_transfer(label, spec, task):
    """Both engines agree on M to ~1e-14 (tests/test_spatial.py) and both take the gravity
    stiffness by the same fourth-order differences (truncation ~h^4 = 1e-16, round-off ~1e-12 of
    the gravity torque), so 1e-10 leaves two orders of margin. J_alpha is itself a ratio (the
    elastic tip motion over the rigid one), so its error is taken absolute: small J_alpha (5e-4
    here) comes from cancelling tip motions, and their 1e-14 relative errors show up as ~1e-11."""
    p_model, s_model = build_model(spec), build_spatial_model(spec)
    planar, spatial = modes(p_model), spatial_modal(s_model, task=task)
    assert _relative(spatial.frequencies_hz, planar.frequencies_hz) < 1e-10
    assert np.max(np.abs(spatial.j_alpha - planar.j_alpha)) < 1e-10
    assert np.max(np.abs(spatial.damping_ratios - planar.damping_ratios)) < 1e-10
    if spec.n_links == 2:   # the default 3-D position task: the z rows are zero in the plane
        assert np.max(np.abs(spatial_endpoint_node_measure(s_model) - planar.j_alpha)) < 1e-10

    p_lin = linearize(p_model, outputs=PLANAR_OUTPUTS)
    s_lin = spatial_linearize(s_model, outputs=PLANAR_OUTPUTS)
    planar_rows = [s_lin.output_names.index(name + ".y" if name.startswith("w_tip") else name)
                   for name in p_lin.output_names]
    for key in ("A", "B", "M", "K", "K_gravity"):
        assert _relative(getattr(s_lin, key), getattr(p_lin, key)) < 1e-10, key
    assert _relative(s_lin.C[planar_rows], p_lin.C) < 1e-10
    assert _relative(s_lin.y_bar[planar_rows], p_lin.y_bar) < 1e-10
    assert _relative(s_lin.tau_bar, p_lin.tau_bar) < 1e-10
    s = 1j * np.geomspace(1.0, 1e3, 7) + 0.3
    assert _relative(s_lin.transfer(s)[:, planar_rows], p_lin.transfer(s)) < 1e-10
    z_rows = [k for k, name in enumerate(s_lin.output_names) if name in ("z_ee",) or name.endswith(".z")]
    assert np.max(np.abs(s_lin.C[z_rows])) == 0.0      # nothing leaves the plane

    p_sag = linearize(p_model, equilibrium="gravity", outputs=PLANAR_OUTPUTS)
    s_sag = spatial_linearize(s_model, equilibrium="gravity", outputs=PLANAR_OUTPUTS)
    assert _relative(s_sag.q_bar, p_sag.q_bar) < 1e-10     # the same static deflection
    assert _relative(s_sag.A, p_sag.A) < 1e-10
    assert _relative(s_sag.y_bar[planar_rows], p_sag.y_bar) < 1e-10

    if spec.n_links >= 2:   # Damaren's G(s) and Lemma 1 need a square J_theta
        assert _relative(spatial_lemma1_residual(s_model, task=task), lemma1_residual(p_model)) < 1e-10
        p_tf, s_tf = transfer_matrix(p_model, mu=0.7), spatial_transfer_matrix(s_model, mu=0.7, task=task)
        assert _relative(s_tf.omega, p_tf.omega) < 1e-10
        assert _relative(s_tf(s), p_tf(s)) < 1e-10
        assert _relative(s_tf.R0, p_tf.R0) < 1e-10


# --------------------------------------------------------------------------------------------
# (b) the state-space poles are the modes
# --------------------------------------------------------------------------------------------
def test_the_spatial_state_space_poles_are_the_spatial_modes():
    """The bundled waist arm without damping, gravity on, at theta = (0.5, 0.4, 1.1): the
    eigenvalues of A (a nonsymmetric eigenproblem of size 2 nq) against the modes (Cholesky
    reduction and a symmetric one of size nq). A's norm is set by its kHz torsion modes
    (omega^2 ~ 1e9 s^-2), so the nonsymmetric solver's error on the 6 Hz mode is about
    eps |A| / omega ~ 1e-16 x 1e9 / 40 ~ 3e-9 rad/s, 1e-10 relative at worst (observed 1.4e-12):
    the bound is 1e-9."""
    spec = load_example("spatial_waist")
    spec = replace(spec, links=tuple(replace(link, damping_ratio=0.0) for link in spec.links))
    model = build_spatial_model(spec)
    theta = np.array([0.5, 0.4, 1.1])
    lin = spatial_linearize(model, theta)
    result = spatial_modal(model, theta)
    poles = np.linalg.eigvals(lin.A)
    vibration = poles[poles.imag > 0.5 * result.omega[0]]     # the rigid (pendulum) poles are far below
    vibration = vibration[np.argsort(vibration.imag)]
    assert vibration.size == result.n_modes
    assert np.max(np.abs(vibration.real) / vibration.imag) < 1e-9      # undamped: on the axis
    assert np.max(np.abs(vibration.imag / result.omega - 1)) < 1e-9


def test_lemma1_predicts_every_modes_tip_motion_on_the_spatial_arm():
    """Without gravity the joint rows of the eigenproblem read M_thth theta_a + M_thetae q_ea = 0
    (omega_a > 0), so the tip motion of mode a is ``J_theta theta_a + J_e q_ea = J_theta M_thth^-1 R
    q_ea`` with Lemma 1's R: the residual (M, the Jacobians, one solve) against the modes (the
    eigen-solver's vectors) on the waist arm's 3-D position task. The vectors carry ~1e-12 of the
    solver's round-off relative to the largest mode component: 1e-8 relative to |J_theta theta_a|."""
    spec = replace(load_example("spatial_waist"), gravity=(0.0, 0.0, 0.0))
    model = build_spatial_model(spec)
    theta = np.array([0.2, 0.7, -1.1])
    result = spatial_modal(model, theta)
    R = spatial_lemma1_residual(model, theta)
    Jt, _ = spatial_task_jacobians(model, result.q_bar)
    n, V = model.n_links, result.vectors
    M_thth = spatial_mass_matrix(model, make_spatial_data(model), result.q_bar)[:n, :n]
    predicted = Jt @ np.linalg.solve(M_thth, R @ V[n:])
    rigid = Jt @ V[:n]
    finite = np.isfinite(result.j_alpha)
    assert np.all(finite) and np.max(np.abs(R)) > 1e-3          # no node: R is not zero
    assert np.allclose(np.linalg.norm(predicted, axis=0) / np.linalg.norm(rigid, axis=0), result.j_alpha,
                       rtol=1e-8, atol=0)


# --------------------------------------------------------------------------------------------
# (c) against finite differences of two independent forward dynamics
# --------------------------------------------------------------------------------------------
def _fd_first_order(forward, q0, tau0, step=1e-6):
    """A, B of ``x' = (v, forward(q, v, tau))`` at (q0, 0, tau0) by central differences."""
    nq, n = q0.size, tau0.size
    A = np.zeros((2 * nq, 2 * nq))
    A[:nq, nq:] = np.eye(nq)
    B = np.zeros((2 * nq, n))
    zero_v, zero_tau = np.zeros(nq), tau0
    for j in range(nq):
        e = np.zeros(nq)
        e[j] = step
        A[nq:, j] = (forward(q0 + e, zero_v, zero_tau) - forward(q0 - e, zero_v, zero_tau)) / (2 * step)
        A[nq:, nq + j] = (forward(q0, e, zero_tau) - forward(q0, -e, zero_tau)) / (2 * step)
    for j in range(n):
        e = np.zeros(n)
        e[j] = step
        B[nq:, j] = (forward(q0, zero_v, tau0 + e) - forward(q0, zero_v, tau0 - e)) / (2 * step)
    return A, B


def _responses(A, B, C, t, u):
    """Step response (input u from rest) and impulse response (x(0+) = B u) of y = C x."""
    step, impulse = [], []
    aug = np.zeros((A.shape[0] + B.shape[1],) * 2)
    aug[:A.shape[0], :A.shape[0]], aug[:A.shape[0], A.shape[0]:] = A, B
    z0 = np.concatenate([np.zeros(A.shape[0]), u])
    for tk in t:
        step.append(C @ (scipy.linalg.expm(aug * tk) @ z0)[:A.shape[0]])
        impulse.append(C @ scipy.linalg.expm(A * tk) @ (B @ u))
    return np.array(step), np.array(impulse)


@pytest.mark.parametrize("gravity", [False, True])
def test_step_and_impulse_responses_match_finite_differences_of_two_forward_dynamics(gravity):
    """A random three-joint spatial arm (random axes and mounts, 3x3 bodies, geared rotors,
    (1 + 1 + 1) modes per link, 2 % damping), without gravity (every (theta, 0) is an equilibrium)
    or with a random 3-D gravity about the static deflection, held by the joint torques tau_bar
    (then the gravity stiffness is tested as well). The linear model (mass matrix, K_t, D) against
    central differences (step 1e-6) of (i) the engine's articulated-body forward dynamics and
    (ii) the Lagrangian reference's, about (q_bar, 0, tau_bar): truncation ~1e-12, round-off
    ~eps |tau_bar| / step (the accelerations at rest are differences of forces of order tau_bar,
    up to 23 N m here) ~ 1e-9 relative; observed 1e-11 (A) to 4e-11 (responses) without gravity
    and 1.3e-9 (B, responses) about the sagged and unstable gravity equilibrium (its responses
    grow 1e4 times in the 2 s), so the bound is 1e-7 on A, B and 2 s of step and impulse responses
    of the joint angles and the tip position. The end-effector rows of C against central
    differences of the reference's tip position."""
    spec = random_spatial_arm(3, (1, 1, 1), seed=4, damping=0.02, stiffness=0.05)
    spec = spec if gravity else replace(spec, gravity=(0.0, 0.0, 0.0))
    model = build_spatial_model(spec)
    ref = SpatialLagrangianArm(spec)
    theta = np.array([0.4, -0.8, 1.3])
    lin = spatial_linearize(model, theta, outputs=("theta", "end_effector"),
                            equilibrium="gravity" if gravity else "undeformed")
    assert np.max(np.abs(lin.residual)) < 1e-9 * max(1.0, np.max(np.abs(lin.tau_bar)))
    assert (np.max(np.abs(lin.q_bar[3:])) > 1e-3) == gravity     # the arm sags under gravity
    q0 = lin.q_bar
    data = make_spatial_data(model)
    engines = {"articulated": lambda q, v, tau: spatial_forward_dynamics(model, data, q, v, tau),
               "reference": ref.forward_dynamics}
    t = np.linspace(0.0, 2.0, 9)
    u = np.array([0.3, -0.2, 0.1])
    step, impulse = _responses(lin.A, lin.B, lin.C, t, u)
    for name, forward in engines.items():
        A, B = _fd_first_order(forward, q0, lin.tau_bar)
        assert _relative(lin.A, A) < 1e-7, name
        assert _relative(lin.B, B) < 1e-7, name
        fd_step, fd_impulse = _responses(A, B, lin.C, t, u)
        assert _relative(step, fd_step) < 1e-7, name
        assert _relative(impulse, fd_impulse) < 1e-7, name
    assert np.max(np.abs(step[-1])) > 1e-3          # the arm did move
    h = 1e-6
    C_tip = np.array([(ref.end_effector(q0 + h * e)[0] - ref.end_effector(q0 - h * e)[0]) / (2 * h)
                      for e in np.eye(model.nq)]).T
    assert _relative(lin.C_q[3:6], C_tip) < 1e-8
    assert np.max(np.abs(lin.y_bar[3:6] - ref.end_effector(q0)[0])) < 1e-13


# --------------------------------------------------------------------------------------------
# (d) a single link rotated out of the plane: the pinned-free beam
# --------------------------------------------------------------------------------------------
def _pinned_free_roots(count):
    """beta l of the pinned-free beam's elastic modes: tan(beta l) = tanh(beta l), near (k + 1/4) pi."""
    from scipy.optimize import brentq

    return np.array([brentq(lambda b: math.tan(b) - math.tanh(b), (k + 0.25) * math.pi - 0.1,
                            (k + 0.25) * math.pi + 0.1) for k in range(1, count + 1)])


def test_jalpha_of_a_spatial_link_rotated_out_of_plane_is_the_pinned_free_beams():
    """One uniform link, no hub, tip or rotor inertia, its joint turning about the link frame's
    y axis under a random mounting rotation: it swings and bends in its x-z plane (the
    out-of-plane basis, EI_y), while its in-plane bending (EI) and torsion modes are not moved
    by the joint. Free joint = a pinned-free beam, w = sin(beta x) + sin(beta l) / sinh(beta l)
    sinh(beta x) with tan(beta l) = tanh(beta l); in the clamped-at-the-joint coordinates
    theta_a = w'(0), so ``J_alpha = |w(l)| / (l |w'(0)|) = 2 |sin beta l| / (beta l (1 +
    sin beta l / sinh beta l))``. The clamped-free assumed modes converge to it from above, about as
    N^-5: with 4 / 8 / 12 modes the third frequency is 4.8e-3 / 3.2e-5 / 1.9e-6 high and its J_alpha
    9e-3 / 1e-4 / 9e-6 off. With ten modes (observed: frequencies 2e-8, 7e-7, 6.7e-6; J_alpha 5e-7,
    4.5e-6, 2.6e-5) the bounds are 1e-5 and 5e-5. The planar single link (the same beam bending in
    its plane) gives the same numbers to 1e-10."""
    E, rho, length = 70e9, 2700.0, 0.8
    A, Iy, Iz = 3e-4, 2.5e-9, 2.25e-8
    sp = SpatialLink(axis=(0.0, 1.0, 0.0), mount_rpy=(0.4, -0.7, 1.1), EI_y=E * Iy, GJ=26e9 * 1e-8,
                     polar_mass=rho * (Iy + Iz), modes_out_of_plane=10, torsion_modes=1)
    link = Link(length=length, EI=E * Iz, mass=rho * A * length, modes=2, mode_kind="clamped-free", spatial=sp)
    spec = ArmSpec(links=(link,), space="spatial", gravity=(0.0, 0.0, 0.0))
    result = spatial_modal(build_spatial_model(spec), theta=[0.6])
    swing = np.isfinite(result.j_alpha)
    assert swing.sum() == 10 and (~swing).sum() == 3      # 2 in-plane + 1 torsion: the joint keeps still
    bl = _pinned_free_roots(3)
    closed_hz = bl**2 * math.sqrt(E * Iy / (rho * A * length**4)) / (2 * math.pi)
    closed_ja = 2 * np.abs(np.sin(bl)) / (bl * (1 + np.sin(bl) / np.sinh(bl)))
    assert np.max(np.abs(result.frequencies_hz[swing][:3] / closed_hz - 1)) < 1e-5
    assert np.max(np.abs(result.j_alpha[swing][:3] - closed_ja)) < 5e-5
    planar = ArmSpec(links=(replace(link, EI=E * Iy, modes=10, spatial=None),), gravity=(0.0, 0.0))
    planar_result = modes(build_model(planar), [0.6])
    assert _relative(result.frequencies_hz[swing], planar_result.frequencies_hz) < 1e-10
    assert np.max(np.abs(result.j_alpha[swing] - planar_result.j_alpha)) < 1e-10


def test_the_3d_mode_shapes_move_the_tip_as_the_reference_jacobian_says():
    """Each mode's drawn tip displacement (central differences of the centre lines, ~1e-12) is
    the reference's end-effector Jacobian (its own chain of frames) times the mode vector, and
    each link's root follows the previous link's tip: 1e-8 relative."""
    spec = load_example("spatial_waist")
    model, ref = build_spatial_model(spec), SpatialLagrangianArm(spec)
    result = spatial_modal(model, theta=[0.3, -0.5, 1.2])
    expected_tip = (ref.end_effector_jacobian(result.q_bar)[3:] @ result.vectors).T      # (m, 3)
    assert _relative(result.shapes[:, -1, -1], expected_tip) < 1e-8
    assert np.max(np.abs(result.shapes[:, 1:, 0] - result.shapes[:, :-1, -1])) < 1e-8 * np.abs(expected_tip).max()
    assert np.max(np.abs(result.points[-1, -1] - ref.end_effector(result.q_bar)[0])) < 1e-13


# --------------------------------------------------------------------------------------------
# The command line
# --------------------------------------------------------------------------------------------
def test_flexarm_modes_on_a_spatial_arm_prints_jalpha_and_writes_the_export_and_the_plot(tmp_path, capsys):
    """``flexarm modes spatial_waist --theta ... --json --plot --export``: the library's J_alpha,
    an export whose A has the modes' frequencies among its poles, and a 3-D picture."""
    from flexarm.cli import main

    plot, export = tmp_path / "modes.png", tmp_path / "arm.npz"
    assert main(["modes", "spatial_waist", "--theta", "0,30deg,60deg", "--json", "--plot", str(plot),
                 "--export", str(export)]) == 0
    printed = json.loads(capsys.readouterr().out)
    model = build_spatial_model(load_example("spatial_waist"))
    theta = np.radians([0.0, 30.0, 60.0])
    expected = spatial_modal(model, theta)
    assert np.allclose(printed["j_alpha"], expected.j_alpha, rtol=1e-12, atol=0)
    assert np.allclose(printed["frequencies_hz"], expected.frequencies_hz, rtol=1e-12, atol=0)
    lin = load_npz(export)
    assert lin.output_names[:9] == ("theta1", "theta2", "theta3", "theta1_dot", "theta2_dot", "theta3_dot",
                                    "x_ee", "y_ee", "z_ee")
    omega = np.abs(np.linalg.eigvals(lin.A))
    assert all(np.min(np.abs(omega / w - 1)) < 1e-6 for w in expected.omega[:3])   # damped: |lambda| = omega
    assert plot.stat().st_size > 10000
    assert main(["modes", "spatial_waist"]) == 0
    text = capsys.readouterr().out
    assert "J_alpha" in text and "spatial arm" in text
    assert main(["modes", "spatial_waist", "--task", "pose", "--json"]) == 0
    pose = spatial_modal(model, task="pose").j_alpha
    assert np.allclose(json.loads(capsys.readouterr().out)["j_alpha"], pose, rtol=1e-12, atol=0)
    assert main(["modes", "damaren1998", "--task", "pose"]) == 2
    assert "--task 'pose'" in capsys.readouterr().err


def test_spatial_linear_mistakes_are_one_line_errors():
    """A task row, an output group or an equilibrium that does not exist."""
    model = build_spatial_model(load_example("spatial_waist"))
    with pytest.raises(OptionError, match="task"):
        spatial_modal(model, task=("x", "w"))
    with pytest.raises(OptionError, match="outputs"):
        spatial_linearize(model, outputs=("root_strain",))
    with pytest.raises(OptionError, match="equilibrium"):
        spatial_linearize(model, equilibrium="sagging")
