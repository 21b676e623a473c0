"""Kinematics of the flexible chain (flexarm.engine.kinematics): closed forms, Damaren (1998) eq. 16-19,
numerical Jacobians, the mu-tip (eq. 3), foreshortening and root strain."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexarm.engine import kinematics as kin
from flexarm.errors import ModelError
from flexarm.engine.model import build_model
from flexarm.arm.spec import ArmSpec, Link, Section, TipBody


def arm(modes=(2, 2), kind="clamped-free", lengths=None, section=None):
    lengths = lengths or [0.5 + 0.1 * i for i in range(len(modes))]
    return ArmSpec(links=tuple(Link(length=lengths[i], EI=1.0 + i, mass=0.1 + 0.05 * i, modes=m,
                                    mode_kind=kind, tip=TipBody(0.5, 0.001), section=section)
                               for i, m in enumerate(modes)))


def num_jac(f, q, h=1e-6):
    cols = []
    for e in np.eye(q.size):
        cols.append((np.asarray(f(q + h * e)) - np.asarray(f(q - h * e))) / (2 * h))
    return np.stack(cols, axis=-1)


def test_rigid_two_link_closed_form():
    model = build_model(arm((0, 0), lengths=[0.7, 0.4]))
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 2)
        c1, s1, c12, s12 = np.cos(q[0]), np.sin(q[0]), np.cos(q.sum()), np.sin(q.sum())
        p = np.array([0.7 * c1 + 0.4 * c12, 0.7 * s1 + 0.4 * s12])
        np.testing.assert_allclose(kin.end_effector(model, q), p, atol=1e-15)
        assert kin.end_effector_angle(model, q) == pytest.approx(q.sum())
        Jt, Je = kin.end_effector_jacobians(model, q)
        np.testing.assert_allclose(Jt, [[-p[1], -0.4 * s12], [p[0], 0.4 * c12]], atol=1e-15)
        assert Je.shape == (2, 0)
        fr = kin.link_frames(model, q)
        np.testing.assert_allclose(fr.origins[1], [0.7 * c1, 0.7 * s1], atol=1e-15)
        np.testing.assert_allclose(kin.point_position(model, q, 1, 0.2),
                                   fr.origins[1] + 0.2 * np.array([c12, s12]), atol=1e-15)


@pytest.mark.parametrize("th", [(0.3, 1.1), (-1.0, np.pi / 2), (2.0, -0.4)])
def test_damaren_jacobians_eq19(th):
    """J_theta = C02 J^_theta, J_e = C02 J^_e at q_e = 0 (eq. 19) - with the sign of the s_2 row
    corrected: the extracted eq. 17-19 print -l1 s2 and -s2 Psi1 in the first row, which would
    make J_theta disagree with the derivative of the rigid forward kinematics."""
    model = build_model(arm((2, 2), lengths=[0.5, 0.5]))
    q = np.array([th[0], th[1], 0, 0, 0, 0])
    mi1, mi2 = model.integrals
    l1 = l2 = 0.5
    s2, c2 = np.sin(th[1]), np.cos(th[1])
    C02 = np.array([[np.cos(sum(th)), -np.sin(sum(th))], [np.sin(sum(th)), np.cos(sum(th))]])
    Jt_hat = np.array([[l1 * s2, 0], [l1 * c2 + l2, l2]])
    Je_hat = np.block([[s2 * mi1.phi_tip[None, :], np.zeros((1, 2))],
                       [(c2 * mi1.phi_tip + l2 * mi1.dphi_tip)[None, :], mi2.phi_tip[None, :]]])
    Jt, Je = kin.end_effector_jacobians(model, q)
    np.testing.assert_allclose(Jt, C02 @ Jt_hat, atol=1e-14)
    np.testing.assert_allclose(Je, C02 @ Je_hat, atol=1e-14)
    if abs(s2) > 0.1:   # the printed sign is wrong
        printed = Jt_hat * np.array([[-1, 1], [1, 1]])
        assert np.abs(Jt - C02 @ printed).max() > 0.05
    # link frame velocities of eq. 16-18 in the link frame: v_t2 (first two rows)
    v = np.array([0.3, -0.7, 0.2, -0.1, 0.5, 0.4])
    vt2 = C02.T @ kin.end_effector_velocity(model, q, v)
    np.testing.assert_allclose(vt2, Jt_hat @ v[:2] + Je_hat @ v[2:], atol=1e-14)


@pytest.mark.parametrize("stiff", [True, False])
def test_point_jacobians_match_finite_differences(stiff):
    model = build_model(arm((2, 0, 3)), geometric_stiffening=stiff)
    rng = np.random.default_rng(1)
    q = np.concatenate([rng.uniform(-2, 2, 3), 0.1 * rng.normal(size=5)])
    v = rng.normal(size=model.nq)
    for link in range(3):
        xs = np.linspace(0, model.spec.links[link].length, 4)
        J = kin.point_jacobian(model, q, link, xs, angle=True)
        Jn_pos = num_jac(lambda qq: kin.point_position(model, qq, link, xs), q)
        Jn_ang = num_jac(lambda qq: kin.point_angle(model, qq, link, xs), q)
        np.testing.assert_allclose(J[:, :2], Jn_pos, atol=1e-8)
        np.testing.assert_allclose(J[:, 2], Jn_ang, atol=1e-8)
        np.testing.assert_allclose(kin.point_velocity(model, q, v, link, xs), J[:, :2] @ v, atol=1e-13)
        rigid_q, rigid_v = q.copy(), v.copy()
        rigid_q[3:] = rigid_v[3:] = 0.0
        np.testing.assert_allclose(kin.point_velocity(model, q, v, link, xs, deflected=False),
                                   kin.point_jacobian(model, rigid_q, link, xs) @ rigid_v, atol=1e-14)
        # scalar x gives the (2, nq) form
        assert kin.point_jacobian(model, q, link, xs[1]).shape == (2, model.nq)
    # the tip of link i is the origin of link i + 1, and x = l is the tip
    fr = kin.link_frames(model, q)
    for i in range(3):
        np.testing.assert_allclose(kin.point_position(model, q, i, model.spec.links[i].length),
                                   fr.tips[i], atol=1e-14)
        np.testing.assert_allclose(kin.point_position(model, q, i, 0.0), fr.origins[i], atol=1e-15)
        assert kin.point_angle(model, q, i, model.spec.links[i].length) == pytest.approx(fr.tip_angles[i])
    np.testing.assert_allclose(fr.origins[1:], fr.tips[:-1])
    np.testing.assert_allclose(kin.tip_positions(model, q), fr.tips)
    # end effector Jacobians = the last point's Jacobian; velocity = J v
    Jt, Je = kin.end_effector_jacobians(model, q)
    np.testing.assert_allclose(np.hstack([Jt, Je]), num_jac(lambda qq: kin.end_effector(model, qq), q),
                               atol=1e-8)
    Jt3, Je3 = kin.end_effector_jacobians(model, q, angle=True)
    np.testing.assert_allclose(np.hstack([Jt3, Je3])[2],
                               num_jac(lambda qq: kin.end_effector_angle(model, qq), q), atol=1e-8)


def test_foreshortening_keeps_the_link_length():
    """With geometric stiffening the deflected centre line is inextensible to O(q^4)
    (arc length - l ~ q^4); without it the arc length grows like 1/2 int w'^2 ~ q^2."""
    spec = arm((3,), lengths=[0.8])
    for stiff, order in ((True, 4), (False, 2)):
        model = build_model(spec, geometric_stiffening=stiff)
        ex = []
        for amp in (0.04, 0.02):
            q = np.array([0.3, amp, -0.3 * amp, 0.1 * amp])
            x = np.linspace(0, 0.8, 4001)
            p = kin.point_position(model, q, 0, x)
            ex.append(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)) - 0.8)
        assert np.log2(ex[0] / ex[1]) == pytest.approx(order, abs=0.15)
    # single linear shape: tip at (l (1 - q^2/2), l q): distance from the joint l sqrt(1 + q^4/4)
    model = build_model(arm((1,), kind="linear", lengths=[0.6]))
    d = kin.end_effector(model, np.array([0.0, 0.1]))
    np.testing.assert_allclose(d, [0.6 * (1 - 0.005), 0.06], atol=1e-15)


def test_mu_tip():
    model = build_model(arm((2, 2)))
    rng = np.random.default_rng(2)
    q = np.concatenate([rng.uniform(-2, 2, 2), 0.05 * rng.normal(size=4)])
    v = rng.normal(size=6)
    rigid = q.copy()
    rigid[2:] = 0
    np.testing.assert_allclose(kin.mu_tip_position(model, q, 1.0), kin.end_effector(model, q), atol=1e-15)
    np.testing.assert_allclose(kin.mu_tip_position(model, q, 0.0), kin.end_effector(model, rigid),
                               atol=1e-15)
    np.testing.assert_allclose(kin.end_effector(model, q, deflected=False), kin.end_effector(model, rigid))
    mu = 0.96
    Jt, Je = kin.end_effector_jacobians(model, q)
    np.testing.assert_allclose(kin.mu_tip_rate(model, q, v, mu), Jt @ v[:2] + mu * Je @ v[2:])
    h = 1e-6
    d_dt = (kin.mu_tip_position(model, q + h * v, mu) - kin.mu_tip_position(model, q - h * v, mu)) / (2 * h)
    np.testing.assert_allclose(kin.mu_tip_rate(model, q, v, mu, consistent=True), d_dt, atol=1e-8)
    # the two definitions differ by (1 - mu) (J_theta(q) - J_theta(theta, 0)) theta_dot = O(q_e)
    def gap(qq):
        return kin.mu_tip_rate(model, qq, v, mu) - kin.mu_tip_rate(model, qq, v, mu, consistent=True)
    Jt0, _ = kin.end_effector_jacobians(model, rigid)
    np.testing.assert_allclose(gap(q), (1 - mu) * (Jt - Jt0) @ v[:2], atol=1e-15)
    small, half = q.copy(), q.copy()
    small[2:] *= 1e-3
    half[2:] *= 0.5e-3
    assert np.linalg.norm(gap(half)) / np.linalg.norm(gap(small)) == pytest.approx(0.5, abs=1e-3)
    np.testing.assert_allclose(kin.mu_tip_rate(model, q, v, 1.0), kin.end_effector_velocity(model, q, v))


def test_root_strain_of_a_cantilever_under_a_tip_force():
    """Static tip force F on a clamped link: root moment F l, curvature F l / EI, extreme-fibre
    strain (h/2) F l / EI. The assumed-mode static solution K q = phi_tip F converges to it."""
    F, l, EI, h = 0.3, 0.8, 2.0, 0.01
    sec = Section("rectangle", width=0.02, height=h)
    spec = ArmSpec(links=(Link(l, EI, 0.4, modes=12, section=sec),))
    model = build_model(spec)
    mi = model.integrals[0]
    q = np.concatenate([[0.0], np.linalg.solve(mi.Kee, mi.phi_tip * F)])
    kappa = kin.root_curvature(model, q)[0]
    assert kappa == pytest.approx(F * l / EI, rel=0.02)
    assert kin.root_strain(model, q)[0] == pytest.approx(h / 2 * kappa, rel=1e-14)
    assert kin.section_y_max(model)[0] == h / 2
    # the tip deflection converges much faster: F l^3 / (3 EI)
    assert kin.end_effector(model, q)[1] == pytest.approx(F * l**3 / (3 * EI), rel=1e-4)
    # circle/tube: diameter/2; no section: ModelError unless y_max is given
    tube = dataclasses.replace(spec.links[0], section=Section("tube", diameter=0.03, inner_diameter=0.02))
    assert kin.section_y_max(build_model(ArmSpec(links=(tube,))))[0] == 0.015
    bare = build_model(arm((2, 0)))
    with pytest.raises(ModelError, match="link 1: root strain needs y_max"):
        kin.root_strain(bare, np.zeros(4))
    np.testing.assert_allclose(kin.root_strain(bare, np.array([0, 0, 0.01, 0.0]), y_max=0.005),
                               0.005 * kin.root_curvature(bare, np.array([0, 0, 0.01, 0.0])))
    assert kin.root_curvature(bare, np.array([0, 0, 0.01, 0.0]))[1] == 0.0     # rigid link


def test_bad_input():
    model = build_model(arm((2, 2)))
    q = np.zeros(6)
    with pytest.raises(ModelError, match=r"link=2: expected a link index 0..1"):
        kin.point_position(model, q, 2, 0.1)
    with pytest.raises(ModelError, match="station x"):
        kin.point_position(model, q, 0, 0.9)
    bad = q.copy()
    bad[4] = np.inf
    with pytest.raises(ModelError, match=r"q\[4\] \('q2.1'\) = inf"):
        kin.end_effector(model, bad)
    with pytest.raises(ModelError, match="shape"):
        kin.end_effector(model, q[:4])
    with pytest.raises(ModelError, match="mu"):
        kin.mu_tip_position(model, q, float("nan"))
