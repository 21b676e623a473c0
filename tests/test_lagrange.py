"""The Lagrangian reference (reference.lagrange) alone, against physics independent of it.

Every expected value here is computed in the test from first principles: textbook rigid-arm
formulas, scipy.integrate.quad of the mode shapes, energy balance of a simulation, and a
polynomial Rayleigh-Ritz solution of the rotating cantilever.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.linalg import eigh

from flexarm.link.beam import make_basis
from flexarm.errors import ModelError
from reference.lagrange import Jet, LagrangianArm, seed_jet
from flexarm.arm.spec import ArmSpec, Link, Motor, Payload, TipBody

G0 = 9.81


def rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


# ------------------------------------------------------------------------------------------
# The jet number type
# ------------------------------------------------------------------------------------------
def test_jet_derivatives_of_a_composite_function():
    """f(q) = sin(q0 q1) + q0 cos(q1)^2 : first derivatives and mixed second derivatives."""
    q = np.array([0.7, -1.3])
    v = np.array([0.4, 0.9])
    qj = seed_jet(q, v, 2, 3)
    f = (qj[0] * qj[1]).sin() + qj[0] * qj[1].cos() * qj[1].cos()

    def fun(x):
        return np.sin(x[0] * x[1]) + x[0] * np.cos(x[1]) ** 2

    a, b = q
    grad = np.array([b * np.cos(a * b) + np.cos(b) ** 2,
                     a * np.cos(a * b) - 2 * a * np.cos(b) * np.sin(b)])
    hess = np.array([
        [-b * b * np.sin(a * b), np.cos(a * b) - a * b * np.sin(a * b) - 2 * np.cos(b) * np.sin(b)],
        [0.0, -a * a * np.sin(a * b) - 2 * a * np.cos(2 * b)]])
    hess[1, 0] = hess[0, 1]
    assert f.val == pytest.approx(fun(q), abs=1e-15)
    np.testing.assert_allclose(f.d1[:2], grad, atol=1e-14)
    assert f.d1[2] == pytest.approx(grad @ v, abs=1e-14)
    np.testing.assert_allclose(f.d2[:2], hess @ v, atol=1e-14)
    assert f.d2[2] == pytest.approx(v @ hess @ v, abs=1e-14)


def test_jet_broadcasting_and_linear_maps():
    q = np.array([0.2, 0.5, -0.1])
    qj = seed_jet(q, np.ones(3), 3, 1)
    A = np.arange(12.0).reshape(3, 4)
    y = qj.lin(A)                                   # shape (4,)
    np.testing.assert_allclose(y.val, q @ A)
    np.testing.assert_allclose(y.d1[:3], A)
    z = (qj[0] * y + np.linspace(0, 1, 4)).sum()    # z = sum_p (q0 y_p + c_p), a scalar jet
    grad = q[0] * A.sum(1)                          # dz/dq_k = q0 sum_p A[k, p] ...
    grad[0] += y.val.sum()                          # ... plus sum_p y_p for k = 0
    np.testing.assert_allclose(z.d1[:3], grad)
    assert z.d1[3] == pytest.approx(grad.sum())     # along v = (1, 1, 1)
    assert z.d2[0] == pytest.approx(2 * A.sum())    # d2z/dt^2 = 2 v0 sum_p (v . A[:, p])
    assert isinstance(np.float64(2.0) * qj, Jet)


# ------------------------------------------------------------------------------------------
# Rigid two-link arm against the textbook
# ------------------------------------------------------------------------------------------
def textbook_two_link(m1, lc1, I1, m2, lc2, I2, l1, q, v, g=G0):
    """Spong-Hutchinson-Vidyasagar planar elbow arm: M, C (Christoffel), gravity vector;
    I_i about the link's centre of mass, gravity along -y."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M = np.array([
        [m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2,
         m2 * (lc2**2 + l1 * lc2 * c2) + I2],
        [m2 * (lc2**2 + l1 * lc2 * c2) + I2, m2 * lc2**2 + I2]])
    h = -m2 * l1 * lc2 * s2
    C = np.array([[h * v[1], h * (v[0] + v[1])], [-h * v[0], 0.0]])
    c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
    gvec = np.array([(m1 * lc1 + m2 * l1) * g * c1 + m2 * lc2 * g * c12, m2 * lc2 * g * c12])
    return M, C, gvec


def lumped(rod_mass, length, point_mass, point_inertia):
    """A uniform rod plus a body at its tip as (mass, centre-of-mass distance, inertia about it)."""
    m = rod_mass + point_mass
    lc = (rod_mass * length / 2 + point_mass * length) / m
    inertia = (rod_mass * length**2 / 12 + rod_mass * (length / 2 - lc) ** 2
               + point_mass * (length - lc) ** 2 + point_inertia)
    return m, lc, inertia


@pytest.mark.parametrize("motor_model", ["complete", "approximate"])
def test_rigid_two_link_against_textbook(motor_model):
    l1, l2, m1, m2 = 0.9, 0.6, 2.0, 1.1
    ms, Is, mp, Ip = 0.4, 0.003, 0.25, 0.002       # stator of motor 2 at link 1 tip, payload
    Jr1, N1, Jr2, N2 = 2e-4, 30.0, 1e-4, 20.0
    spec = ArmSpec(
        links=(Link(l1, 1.0, m1, modes=0, motor=Motor(Jr1, N1, 0.7, 0.01)),
               Link(l2, 1.0, m2, modes=0, motor=Motor(Jr2, N2, ms, Is))),
        gravity=(0.0, -G0), payload=Payload(mp, Ip))
    arm = LagrangianArm(spec, motor_model=motor_model)
    A1 = lumped(m1, l1, ms, Is)
    A2 = lumped(m2, l2, mp, Ip)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, v, a = rng.uniform(-3, 3, 2), rng.normal(size=2), rng.normal(size=2)
        M, C, gvec = textbook_two_link(*A1, *A2, l1, q, v)
        # rotors: psi_1 = N1 theta_1; psi_2 = theta_1 + N2 theta_2 (complete) or N2 theta_2
        M = M + np.diag([N1**2 * Jr1, 0.0])
        if motor_model == "complete":
            M = M + Jr2 * np.array([[1.0, N2], [N2, N2**2]])
        else:
            M = M + np.diag([0.0, N2**2 * Jr2])
        np.testing.assert_allclose(arm.mass_matrix(q), M, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(arm.coriolis_matrix(q, v), C, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(arm.bias_forces(q, v), C @ v + gvec, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(arm.inverse_dynamics(q, v, a), M @ a + C @ v + gvec,
                                   rtol=1e-13, atol=1e-13)
        tip = np.array([l1 * np.cos(q[0]) + l2 * np.cos(q[0] + q[1]),
                        l1 * np.sin(q[0]) + l2 * np.sin(q[0] + q[1])])
        np.testing.assert_allclose(arm.end_effector(q), tip, atol=1e-15)
        e = arm.energy(q, v)
        assert e.kinetic == pytest.approx(0.5 * v @ M @ v, rel=1e-13)
        assert e.elastic == 0.0
        yc = A1[1] * np.sin(q[0]) * A1[0] + A2[0] * (l1 * np.sin(q[0]) + A2[1] * np.sin(q[0] + q[1]))
        assert e.gravitational == pytest.approx(G0 * yc, rel=1e-13, abs=1e-13)


# ------------------------------------------------------------------------------------------
# One flexible link about a fixed joint, against quadrature of the mode shapes
# ------------------------------------------------------------------------------------------
def _single(modes=3, kind="clamped-free", tip=None, stiffening=True, EI=2.0, mass=1.5, length=0.8):
    spec = ArmSpec(links=(Link(length, EI, mass, modes=modes, mode_kind=kind, tip=tip),))
    return spec, LagrangianArm(spec, geometric_stiffening=stiffening)


def test_single_link_rigid_flexible_coupling_is_H():
    spec, arm = _single()
    link = spec.links[0]
    rho, l = link.mass_per_length, link.length
    basis = make_basis("clamped-free", 3, l)
    M = arm.mass_matrix(np.zeros(arm.nq))
    for j in range(3):
        H = quad(lambda x: rho * x * basis.shapes(x)[j, 0], 0, l, epsabs=1e-14, epsrel=1e-14)[0]
        assert M[0, 1 + j] == pytest.approx(H, rel=1e-12, abs=1e-14)
    assert M[0, 0] == pytest.approx(rho * l**3 / 3, rel=1e-14)
    np.testing.assert_allclose(M[1:, 1:], link.mass * np.eye(3), atol=1e-12)


def test_single_link_with_tip_body_at_rest():
    tip = TipBody(0.3, 0.004)
    spec, arm = _single(modes=2, kind="clamped-tip", tip=tip)
    link = spec.links[0]
    rho, l = link.mass_per_length, link.length
    basis = make_basis("clamped-tip", 2, l, tip.mass / (rho * l), tip.inertia / (rho * l**3))
    M = arm.mass_matrix(np.zeros(arm.nq))
    phi_l, dphi_l = basis.shapes([l])[:, 0], basis.shapes([l], 1)[:, 0]
    assert M[0, 0] == pytest.approx(rho * l**3 / 3 + tip.mass * l**2 + tip.inertia, rel=1e-14)
    for j in range(2):
        H = quad(lambda x: rho * x * basis.shapes(x)[j, 0], 0, l, epsabs=1e-14, epsrel=1e-14)[0]
        expected = H + tip.mass * l * phi_l[j] + tip.inertia * dphi_l[j]
        assert M[0, 1 + j] == pytest.approx(expected, rel=1e-12)
        for k in range(2):
            Mee = quad(lambda x: rho * basis.shapes(x)[j, 0] * basis.shapes(x)[k, 0], 0, l,
                       epsabs=1e-14, epsrel=1e-13)[0]
            expected = Mee + tip.mass * phi_l[j] * phi_l[k] + tip.inertia * dphi_l[j] * dphi_l[k]
            assert M[1 + j, 1 + k] == pytest.approx(expected, rel=1e-11, abs=1e-13)


# M12 and K01 integrate products of orthogonal modes (~0): quad cannot reach a relative
# tolerance there and says so; the assertions bound them absolutely
@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
def test_single_link_deformed_mass_matrix_and_stiffness_by_nested_quad():
    """At a deformed state with foreshortening: M entries, K and the tip position by quad."""
    spec, arm = _single(modes=2)
    link = spec.links[0]
    rho, l = link.mass_per_length, link.length
    b = make_basis("clamped-free", 2, l)
    qe = np.array([0.08, -0.02])
    q = np.concatenate([[0.4], qe])

    def w(x):
        return float(qe @ b.shapes(x)[:, 0])

    def Sq(x):       # S(x) q
        if x == 0:
            return np.zeros(2)
        return np.array([quad(lambda s: b.shapes(s, 1)[j, 0] * float(qe @ b.shapes(s, 1)[:, 0]),
                              0, x, epsabs=1e-15, epsrel=1e-13)[0] for j in range(2)])

    def u(x):
        return -0.5 * float(qe @ Sq(x))

    opts = dict(epsabs=1e-13, epsrel=1e-12, limit=100)
    M = arm.mass_matrix(q)
    M00 = quad(lambda x: rho * ((x + u(x)) ** 2 + w(x) ** 2), 0, l, **opts)[0]
    M01 = quad(lambda x: rho * ((x + u(x)) * b.shapes(x)[0, 0] + w(x) * Sq(x)[0]), 0, l, **opts)[0]
    M12 = quad(lambda x: rho * (b.shapes(x)[0, 0] * b.shapes(x)[1, 0] + Sq(x)[0] * Sq(x)[1]),
               0, l, **opts)[0]
    assert M[0, 0] == pytest.approx(M00, rel=1e-11)
    assert M[0, 1] == pytest.approx(M01, rel=1e-11)
    assert M[1, 2] == pytest.approx(M12, rel=1e-9, abs=1e-12)
    K01 = link.EI * quad(lambda x: b.shapes(x, 2)[0, 0] * b.shapes(x, 2)[1, 0], 0, l, **opts)[0]
    K11 = link.EI * quad(lambda x: b.shapes(x, 2)[1, 0] ** 2, 0, l, **opts)[0]
    assert arm.K[1, 2] == pytest.approx(K01, abs=1e-10 * K11)
    assert arm.K[2, 2] == pytest.approx(K11, rel=1e-12)
    c, s = np.cos(0.4), np.sin(0.4)
    r = np.array([l + u(l), w(l)])
    np.testing.assert_allclose(arm.end_effector(q), [c * r[0] - s * r[1], s * r[0] + c * r[1]],
                               atol=1e-14)
    xm = 0.37 * l
    r = np.array([xm + u(xm), w(xm)])
    np.testing.assert_allclose(arm.point_position(q, 0, xm), [c * r[0] - s * r[1], s * r[0] + c * r[1]],
                               atol=1e-14)


def test_two_link_flexible_forward_kinematics_without_stiffening():
    l1, l2 = 1.0, 0.7
    spec = ArmSpec(links=(Link(l1, 3.0, 1.0, modes=2), Link(l2, 2.0, 0.5, modes=3, mode_kind="pinned-free")))
    arm = LagrangianArm(spec, geometric_stiffening=False)
    b1, b2 = make_basis("clamped-free", 2, l1), make_basis("pinned-free", 3, l2)
    rng = np.random.default_rng(7)
    q = np.concatenate([rng.uniform(-2, 2, 2), 0.05 * rng.normal(size=5)])
    e1, e2 = q[2:4], q[4:]

    def R(a):
        return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])

    d1 = np.array([l1, e1 @ b1.shapes([l1])[:, 0]])
    alpha1 = e1 @ b1.shapes([l1], 1)[:, 0]
    p2 = R(q[0]) @ d1
    phi2 = q[0] + alpha1 + q[1]
    x = np.array([0.0, 0.3, l2])
    expect = np.array([p2 + R(phi2) @ np.array([xi, e2 @ b2.shapes([xi])[:, 0]]) for xi in x])
    np.testing.assert_allclose(arm.point_position(q, 1, x), expect, atol=1e-14)
    np.testing.assert_allclose(arm.end_effector(q), expect[-1], atol=1e-14)
    frames = arm.joint_frames(q)
    assert frames[1][1] == pytest.approx(phi2, abs=1e-15)
    alpha2 = e2 @ b2.shapes([l2], 1)[:, 0]
    assert arm.end_effector_angle(q) == pytest.approx(phi2 + alpha2, abs=1e-15)
    # Jacobian of the end effector against central differences
    J = arm.jacobian(q)
    h = 1e-6
    Jfd = np.stack([(arm.end_effector(q + h * e) - arm.end_effector(q - h * e)) / (2 * h)
                    for e in np.eye(arm.nq)], axis=1)
    np.testing.assert_allclose(J, Jfd, atol=1e-8)
    # tangent angle phi_2 + w_2'(x) and its Jacobian row at an inner station
    xm = 0.45
    assert arm.point_angle(q, 1, xm) == pytest.approx(phi2 + e2 @ b2.shapes([xm], 1)[:, 0], abs=1e-15)
    assert arm.point_angle(q, 1, l2) == pytest.approx(arm.end_effector_angle(q), abs=1e-15)
    Ja = arm.jacobian(q, 1, xm, angle=True)
    Jafd = np.array([(arm.point_angle(q + h * e, 1, xm) - arm.point_angle(q - h * e, 1, xm)) / (2 * h)
                     for e in np.eye(arm.nq)])
    np.testing.assert_allclose(Ja[2], Jafd, atol=1e-8)
    Jp = np.stack([(arm.point_position(q + h * e, 1, xm) - arm.point_position(q - h * e, 1, xm)) / (2 * h)
                   for e in np.eye(arm.nq)], axis=1)
    np.testing.assert_allclose(Ja[:2], Jp, atol=1e-8)


def test_rotor_kinetic_energy_complete_minus_approximate():
    """T_complete - T_approximate = 1/2 J_r2 [(theta1' + alpha1' + N2 theta2')^2 - (N2 theta2')^2]."""
    Jr2, N2 = 3e-4, 12.0
    links = (Link(1.0, 5.0, 1.0, modes=2, mode_kind="clamped-free", motor=Motor(1e-4, 50.0)),
             Link(0.8, 4.0, 0.6, modes=1, motor=Motor(Jr2, N2, 0.2, 0.001)))
    spec = ArmSpec(links=links)
    full = LagrangianArm(spec, motor_model="complete")
    approx = LagrangianArm(spec, motor_model="approximate")
    dphi = make_basis("clamped-free", 2, 1.0).shapes([1.0], 1)[:, 0]
    rng = np.random.default_rng(3)
    q, v = 0.1 * rng.normal(size=5), rng.normal(size=5)
    dT = full.energy(q, v).kinetic - approx.energy(q, v).kinetic
    rate = v[0] + dphi @ v[2:4] + N2 * v[1]
    assert dT == pytest.approx(0.5 * Jr2 * (rate**2 - (N2 * v[1]) ** 2), rel=1e-12)
    # the stator inertia rides on the link-1 tip angle in both models
    assert approx.energy(q, v).gravitational == full.energy(q, v).gravitational


# ------------------------------------------------------------------------------------------
# Structural properties
# ------------------------------------------------------------------------------------------
def _rich_spec(n_links=3, gravity=(0.0, -G0)):
    kinds = ["clamped-free", "clamped-tip", "pinned-free", "linear"]
    links = []
    for i in range(n_links):
        kind = kinds[i % 4]
        links.append(Link(0.5 + 0.2 * i, 3.0 + i, 0.8 + 0.3 * i, modes=1 if kind == "linear" else 2 + i,
                          mode_kind=kind, damping_ratio=0.02, tip=TipBody(0.1 * i, 0.001 * i),
                          motor=Motor(1e-4 * (i + 1), 10.0 + 5 * i, 0.2, 0.002)))
    return ArmSpec(links=tuple(links), gravity=gravity, payload=Payload(0.15, 0.003))


@pytest.mark.parametrize("motor_model", ["complete", "approximate"])
@pytest.mark.parametrize("stiffening", [True, False])
def test_skew_symmetry_and_mass_matrix_rate(motor_model, stiffening):
    arm = LagrangianArm(_rich_spec(4), geometric_stiffening=stiffening, motor_model=motor_model)
    rng = np.random.default_rng(11)
    for _ in range(3):
        q = np.concatenate([rng.uniform(-np.pi, np.pi, 4), 0.1 * rng.normal(size=arm.nq - 4)])
        v = np.concatenate([rng.normal(size=4), 0.1 * rng.normal(size=arm.nq - 4)])
        M, Md, C = arm.mass_matrix(q), arm.mass_matrix_rate(q, v), arm.coriolis_matrix(q, v)
        assert np.linalg.norm(Md - Md.T) <= 1e-13 * np.linalg.norm(Md)
        S = Md - 2 * C
        assert np.linalg.norm(S + S.T) <= 1e-12 * np.linalg.norm(Md)
        h = 3e-4   # fourth-order central stencil
        Mfd = (-arm.mass_matrix(q + 2 * h * v) + 8 * arm.mass_matrix(q + h * v)
               - 8 * arm.mass_matrix(q - h * v) + arm.mass_matrix(q - 2 * h * v)) / (12 * h)
        assert rel(Md, Mfd) < 1e-10
        # C v is the velocity part of the bias forces
        h_v = arm.bias_forces(q, v) - arm.bias_forces(q, np.zeros_like(v)) - arm.D @ v
        assert rel(C @ v, h_v) < 1e-12
        assert np.all(np.linalg.eigvalsh(M) > 0)
        # gravity force is minus the gradient of the gravitational energy
        g = arm.gravity_forces(q)
        h = 1e-5
        gfd = np.array([(arm.energy(q + h * e, v).gravitational - arm.energy(q - h * e, v).gravitational)
                        / (2 * h) for e in np.eye(arm.nq)])
        np.testing.assert_allclose(-g, gfd, atol=1e-8 * np.abs(g).max())
        assert arm.energy(q, v).kinetic == pytest.approx(0.5 * v @ M @ v, rel=1e-12)


def test_quadrature_is_converged():
    spec = ArmSpec(links=(Link(1.0, 2.0, 1.0, modes=10), Link(0.8, 1.0, 0.5, modes=10, mode_kind="clamped-tip",
                                                                 tip=TipBody(0.3, 0.01))), gravity=(0, -G0))
    arm = LagrangianArm(spec)
    fine = LagrangianArm(spec, n_quad=2 * arm._links[0].x.size + 10)
    rng = np.random.default_rng(5)
    q = np.concatenate([rng.uniform(-2, 2, 2), 0.05 * rng.normal(size=20)])
    v = rng.normal(size=22)
    assert rel(arm.mass_matrix(q), fine.mass_matrix(q)) < 5e-14
    assert rel(arm.bias_forces(q, v), fine.bias_forces(q, v)) < 1e-13
    assert rel(arm.K, fine.K) < 1e-13


def test_damping_matrix_is_modal():
    spec = ArmSpec(links=(Link(1.0, 2.0, 1.0, modes=3, damping_ratio=0.05),))
    arm = LagrangianArm(spec)
    b = make_basis("clamped-free", 3, 1.0)
    lam = b.beta_l**4 * 2.0 / 1.0            # omega^2 = beta^4 EI / rho, Mee = m = 1
    np.testing.assert_allclose(np.diag(arm.D)[1:], 2 * 0.05 * np.sqrt(lam), rtol=1e-12)
    np.testing.assert_allclose(np.diag(arm.K)[1:], lam, rtol=1e-12)


@pytest.mark.parametrize("kind, modes, tol", [("linear", 1, 1e-14), ("clamped-free", 10, 1e-3)])
def test_static_tip_load_gives_the_cantilever_deflection(kind, modes, tol):
    """A transverse tip force F on a link held at theta = 0: K q_e = J_e^T F must give the
    cantilever tip deflection F l^3 / (3 EI) (exact for the 'linear' basis, whose lumped root
    spring 3 EI / l is defined that way; the Ritz value from below for the cantilever modes)."""
    l, EI, F = 0.8, 2.5, 1.7
    arm = LagrangianArm(ArmSpec(links=(Link(l, EI, 1.0, modes=modes, mode_kind=kind),)))
    J = arm.jacobian(np.zeros(arm.nq))
    qe = np.linalg.solve(arm.K[1:, 1:], J[1, 1:] * F)
    q = np.concatenate([[0.0], qe])
    w_tip = float(arm.end_effector(q)[1]) if kind == "linear" else float(J[1, 1:] @ qe)
    exact = F * l**3 / (3 * EI)
    assert w_tip == pytest.approx(exact, rel=tol)
    assert w_tip <= exact * (1 + 1e-14)


def test_speed_five_links_ten_modes():
    import time
    spec = ArmSpec(links=tuple(Link(1.0, 10.0, 2.0, modes=10, tip=TipBody(0.1, 0.01),
                                    motor=Motor(0.01, 50, 0.3, 0.001)) for _ in range(5)))
    arm = LagrangianArm(spec)
    q, v = 0.01 * np.ones(arm.nq), np.ones(arm.nq)
    t = time.perf_counter()
    arm.mass_matrix(q), arm.bias_forces(q, v), arm.coriolis_matrix(q, v)
    assert time.perf_counter() - t < 1.0


def test_bad_input():
    spec = ArmSpec(links=(Link(1.0, 2.0, 1.0, modes=1),))
    with pytest.raises(ModelError):
        LagrangianArm(spec, motor_model="magic")
    arm = LagrangianArm(spec)
    with pytest.raises(ModelError):
        arm.mass_matrix(np.zeros(3))
    with pytest.raises(ModelError):
        arm.bias_forces(np.zeros(2), np.array([0.0, np.nan]))


# ------------------------------------------------------------------------------------------
# Energy: conservative simulation and power balance
# ------------------------------------------------------------------------------------------
def _two_link_flexible(damping=0.0):
    return ArmSpec(
        links=(Link(1.0, 40.0, 1.0, modes=2, damping_ratio=damping, motor=Motor(0.002, 10.0)),
               Link(0.8, 20.0, 0.6, modes=2, damping_ratio=damping, mode_kind="clamped-tip",
                    tip=TipBody(0.2, 0.002), motor=Motor(0.001, 5.0, 0.3, 0.001))),
        gravity=(0.0, -G0), payload=Payload(0.1, 0.001))


def test_energy_is_conserved_by_a_free_conservative_arm():
    arm = LagrangianArm(_two_link_flexible())
    nq = arm.nq
    q0 = np.array([0.4, -0.6, 0.01, -0.002, 0.01, 0.001])
    v0 = np.array([1.0, -2.0, 0.1, 0.0, -0.2, 0.05])

    def f(t, x):
        return np.concatenate([x[nq:], arm.forward_dynamics(x[:nq], x[nq:])])

    sol = solve_ivp(f, (0, 0.4), np.concatenate([q0, v0]), method="DOP853", rtol=1e-11, atol=1e-12)
    assert sol.success
    energies = [arm.energy(x[:nq], x[nq:]) for x in sol.y.T]
    E = np.array([e.total for e in energies])
    scale = max(abs(e.kinetic) + abs(e.elastic) + abs(e.gravitational) for e in energies)
    assert np.abs(E - E[0]).max() < 1e-8 * scale
    # the motion is not trivial: energy really moves between its forms
    T = np.array([e.kinetic for e in energies])
    assert T.max() - T.min() > 0.05 * scale


def test_power_balance_with_torques_and_damping():
    """E(t) - E(0) = int (tau . theta' - v^T D v) dt."""
    arm = LagrangianArm(_two_link_flexible(damping=0.05), motor_model="approximate")
    nq = arm.nq

    def tau(t):
        return np.array([2.0 * np.sin(7 * t), -0.5 * np.cos(11 * t)])

    def f(t, x):
        q, v = x[:nq], x[nq:2 * nq]
        a = arm.forward_dynamics(q, v, tau(t))
        return np.concatenate([v, a, [tau(t) @ v[:2] - v @ arm.D @ v]])

    q0 = np.array([0.2, 0.3, 0.0, 0.0, 0.0, 0.0])
    sol = solve_ivp(f, (0, 0.3), np.concatenate([q0, np.zeros(nq), [0.0]]), method="DOP853",
                    rtol=1e-11, atol=1e-12)
    x = sol.y[:, -1]
    E0, E1 = arm.energy(q0, np.zeros(nq)).total, arm.energy(x[:nq], x[nq:2 * nq]).total
    assert E1 - E0 == pytest.approx(x[-1], abs=1e-8 * max(abs(E0), 1.0))
    assert abs(x[-1]) > 1e-2


# ------------------------------------------------------------------------------------------
# Geometric stiffening: the rotating cantilever
# ------------------------------------------------------------------------------------------
def polynomial_rayleigh_ritz(lam: float, n: int = 10) -> np.ndarray:
    """Out-of-plane (flapwise) frequencies of a uniform cantilever spinning at lam about its root
    (rho = EI = l = 1, no hub radius), Rayleigh-Ritz with w = sum c_a x^a, a = 2..n+1:
    EI int w''^2 + lam^2 int N(x) w'^2, N(x) = (1 - x^2)/2 the centrifugal tension, all exact."""
    p = np.arange(2, n + 2, dtype=float)
    a, b = p[:, None], p[None, :]
    M = 1.0 / (a + b + 1)
    K = a * (a - 1) * b * (b - 1) / (a + b - 3)
    Kg = 0.5 * a * b * (1.0 / (a + b - 1) - 1.0 / (a + b + 1))
    return np.sqrt(eigh(K + lam**2 * Kg, M, eigvals_only=True))


def linearised_in_plane_frequencies(arm: LagrangianArm, Omega: float) -> np.ndarray:
    """Elastic frequencies of the single link spinning at the prescribed rate Omega (theta'' = 0):
    M_ee q'' + (dh_e/dq) q = 0 linearised about q_e = 0 (the steady state); dh_e/dq_e by
    central differences of the reference's bias forces at v = (Omega, 0)."""
    nq = arm.nq
    v = np.zeros(nq)
    v[0] = Omega
    h = 1e-4
    cols = []
    for j in range(1, nq):
        e = np.zeros(nq)
        e[j] = h
        cols.append((arm.bias_forces(e, v)[1:] - arm.bias_forces(-e, v)[1:]) / (2 * h))
    Keff = np.array(cols).T
    assert np.allclose(arm.bias_forces(np.zeros(nq), v)[1:], 0.0, atol=1e-12)  # q_e = 0 is steady
    Mee = arm.mass_matrix(np.zeros(nq))[1:, 1:]
    w2 = eigh(0.5 * (Keff + Keff.T), Mee, eigvals_only=True)
    return np.sqrt(np.clip(w2, 0, None))


def test_polynomial_rayleigh_ritz_reproduces_the_literature():
    """Flapwise first frequencies of the rotating cantilever, hub radius 0 (Wright et al. 1982,
    also tabulated by Yoo & Shin 1998): 3.5160, 3.6816, 4.1373, 6.4495, 11.2023 at lam = 0, 1, 2,
    5, 10."""
    for lam, ref in [(0, 3.5160), (1, 3.6816), (2, 4.1373), (5, 6.4495), (10, 11.2023)]:
        assert polynomial_rayleigh_ritz(lam)[0] == pytest.approx(ref, abs=1.5e-4)


def test_geometric_stiffening_raises_the_in_plane_frequency():
    """In the plane of rotation (the arm's plane) the centrifugal tension stiffens and the
    rotating-frame mass term softens by Omega^2: omega_in^2 = omega_flap^2 - Omega^2 (exact for
    hub radius 0). At Omega = omega_1 the first in-plane frequency is raised by the factor
    ~1.0864 (the out-of-plane/flapwise factor is ~1.4766). Without stiffening the linear model
    predicts omega^2 = omega_1^2 - Omega^2: zero at Omega = omega_1 (the known failure of the
    model without foreshortening, Kane, Ryan & Banerjee 1987)."""
    spec = ArmSpec(links=(Link(1.0, 1.0, 1.0, modes=10),))
    stiff = LagrangianArm(spec, geometric_stiffening=True)
    soft = LagrangianArm(spec, geometric_stiffening=False)
    w1 = make_basis("clamped-free", 1, 1.0).beta_l[0] ** 2      # 3.5160 (rho = EI = l = 1)
    for lam in (1.0, w1, 5.0):
        model = linearised_in_plane_frequencies(stiff, lam)[:2]
        flap = polynomial_rayleigh_ritz(lam)[:2]
        expected = np.sqrt(flap**2 - lam**2)
        # Rayleigh-Ritz with 10 cantilever modes converges from above (algebraically, ~1e-6 Omega^2/omega_1^2)
        assert np.all(model >= expected * (1 - 1e-12))
        np.testing.assert_allclose(model, expected, rtol=5e-6)
        assert model[0] > w1
    ratio = linearised_in_plane_frequencies(stiff, w1)[0] / w1
    assert ratio == pytest.approx(1.0864, abs=2e-4)
    assert np.sqrt(ratio**2 * w1**2 + w1**2) / w1 == pytest.approx(1.4766, abs=2e-4)
    soft_w = linearised_in_plane_frequencies(soft, 0.5 * w1)
    beta = make_basis("clamped-free", 10, 1.0).beta_l
    np.testing.assert_allclose(soft_w, np.sqrt(beta**4 - 0.25 * w1**2), rtol=1e-9)
    assert linearised_in_plane_frequencies(soft, w1)[0] < 1e-4 * w1


def test_southwell_coefficient_of_the_first_mode():
    """One clamped-free mode: omega^2 = omega_1^2 + (K_S - 1) Omega^2 in-plane, with the classical
    Southwell coefficient K_S = 1.1933 (hub radius 0)."""
    arm = LagrangianArm(ArmSpec(links=(Link(1.0, 1.0, 1.0, modes=1),)))
    w1 = make_basis("clamped-free", 1, 1.0).beta_l[0] ** 2
    lam = 2.0
    w = linearised_in_plane_frequencies(arm, lam)[0]
    Ks = (w**2 - w1**2) / lam**2 + 1.0
    assert Ks == pytest.approx(1.1933, abs=1e-4)
