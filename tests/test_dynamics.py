"""The recursive dynamics engine (flexarm.engine.model / rnea / dynamics) on its own.

Checks: mass-matrix structure, FD(ID(a)) = a, M = d rnea / d a, v.M.v = 2T from the independent
energy routine, exact energy conservation along the flow (complex-step time derivative of the
energy), the power balance with gravity, torques and damping, Damaren (1998) eq. 24-32 at
q_e = 0, the textbook rigid two-link arm, the rotating-beam stiffening, the motor models, bad
input, compiled kernels from other @njit code and NUMBA_DISABLE_JIT=1.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from numba import njit

from flexarm.engine.dynamics import (Energy, bias_forces, damping_power, energy, forward_dynamics,
                              gravity_forces, joint_power, mass_matrix, rnea)
from flexarm.errors import ModelError
from flexarm.engine.model import build_model, make_data
from flexarm.engine.energy import energy_kernel
from flexarm.engine.forward_dynamics import forward_dynamics_kernel
from flexarm.engine.rnea import rnea_kernel
from flexarm.arm.spec import ArmSpec, Link, Motor, Payload, TipBody

EPS = np.finfo(float).eps


def rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def make_arm(modes, tips=True, motors=True, gravity=(0.0, -9.81), kind="clamped-free",
             damping=0.02, seed=0, payload=True) -> ArmSpec:
    rng = np.random.default_rng(seed)
    links = []
    for i, nm in enumerate(modes):
        links.append(Link(
            length=float(rng.uniform(0.3, 1.0)), EI=float(rng.uniform(1.0, 20.0)),
            mass=float(rng.uniform(0.1, 2.0)), modes=nm, mode_kind=kind, damping_ratio=damping,
            tip=TipBody(float(rng.uniform(0.05, 0.6)), float(rng.uniform(1e-4, 5e-3))) if tips else None,
            motor=(Motor(float(rng.uniform(1e-5, 1e-3)), float(rng.uniform(1.0, 30.0)),
                         float(rng.uniform(0.0, 0.4)), float(rng.uniform(0.0, 2e-3)))
                   if motors else None)))
    pay = Payload(0.3, 0.002) if payload else Payload()
    return ArmSpec(links=tuple(links), gravity=gravity, payload=pay)


def random_state(rng, model, qe_scale=0.05):
    n, nq = model.n_links, model.nq
    q = np.concatenate([rng.uniform(-np.pi, np.pi, n), qe_scale * rng.normal(size=nq - n)])
    v = np.concatenate([rng.normal(size=n), 0.5 * rng.normal(size=nq - n)])
    a = rng.normal(size=nq)
    return q, v, a


# (modes per link, tips, motors, geometric stiffening, motor model, mode kind)
CASES = [
    ((0,), False, False, True, "complete", "clamped-free"),
    ((3,), True, True, True, "complete", "clamped-free"),
    ((10,), True, False, False, "approximate", "clamped-free"),
    ((0, 0), True, True, True, "complete", "clamped-free"),
    ((2, 2), True, True, True, "complete", "clamped-free"),
    ((2, 2), True, True, False, "approximate", "clamped-tip"),
    ((1, 0, 3), False, True, True, "complete", "clamped-free"),
    ((4, 2, 0, 1), True, False, True, "approximate", "clamped-tip"),
    ((2, 3, 1, 2, 2), True, True, True, "complete", "clamped-free"),
    ((0, 5, 0, 10, 1), True, True, False, "complete", "pinned-free"),
]


def _case_id(c):
    return f"m{''.join(map(str, c[0]))}-{'T' if c[1] else 't'}{'M' if c[2] else 'm'}-" \
           f"{'GS' if c[3] else 'noGS'}-{c[4][:4]}-{c[5]}"


@pytest.fixture(scope="module", params=CASES, ids=_case_id)
def case(request):
    modes, tips, motors, stiff, mm, kind = request.param
    spec = make_arm(modes, tips, motors, kind=kind, seed=len(modes) * 11 + sum(modes))
    model = build_model(spec, geometric_stiffening=stiff, motor_model=mm)
    return model, make_data(model)


# ------------------------------------------------------------------------------------------
# Structure: symmetric positive definite M; FD(ID(a)) = a; M = d rnea/da; v.M.v = 2T
# ------------------------------------------------------------------------------------------
def test_mass_matrix_symmetric_positive_definite(case):
    model, data = case
    rng = np.random.default_rng(1)
    for _ in range(4):
        q, _, _ = random_state(rng, model, qe_scale=0.2)
        M = mass_matrix(model, data, q)
        assert M.shape == (model.nq, model.nq)
        assert np.array_equal(M, M.T)                      # filled symmetric by construction
        assert np.linalg.eigvalsh(M).min() > 0
        np.linalg.cholesky(M)


def test_forward_dynamics_inverts_inverse_dynamics(case):
    """a -> f = ID(q, v, a) -> FD(q, v, f): a back to round-off.

    Backward error ||M (a' - a)|| / (||M a|| + ||h||) < 1e-13 always (h = bias, dominated by
    K q for many modes). Forward error ||a' - a|| / ||a|| < 1e-12, or where that is more than
    round-off can promise, < 20 eps kappa (1 + ||h|| / ||M a||): kappa = Jacobi-scaled condition
    number of M (Cholesky's error amplification), ||h||/||M a|| = the cancellation in f - h
    when the stiff modes' K q dominates f (10 modes per link)."""
    model, data = case
    rng = np.random.default_rng(2)
    for _ in range(3):
        q, v, a = random_state(rng, model)
        f = rnea(model, data, q, v, a)
        a2 = forward_dynamics(model, data, q, v, f)
        M = mass_matrix(model, data, q)
        h = bias_forces(model, data, q, v)
        back = np.linalg.norm(M @ (a2 - a)) / (np.linalg.norm(M @ a) + np.linalg.norm(h))
        assert back < 1e-13
        d = 1 / np.sqrt(np.diag(M))
        kappa = np.linalg.cond(M * np.outer(d, d))
        cancel = 1 + np.linalg.norm(h) / np.linalg.norm(M @ a)
        assert rel(a2, a) < max(1e-12, 20 * EPS * kappa * cancel)
    # an arm with moderate conditioning: the plain 1e-12
    if model.nq <= 6:
        assert rel(a2, a) < 1e-12


def test_mass_matrix_is_the_jacobian_of_rnea_and_twice_the_kinetic_energy(case):
    model, data = case
    rng = np.random.default_rng(3)
    q, v, a = random_state(rng, model)
    M = mass_matrix(model, data, q)
    zero = np.zeros(model.nq)
    base = rnea(model, data, q, zero, zero, gravity=False)
    J = np.column_stack([rnea(model, data, q, zero, e, gravity=False) - base for e in np.eye(model.nq)])
    # (base holds K q, so the differences cancel: tolerance relative to it as well)
    assert np.linalg.norm(J - M) < 1e-13 * (np.linalg.norm(M) + np.linalg.norm(base))
    # rnea is affine in a at any (q, v)
    h = rnea(model, data, q, v, zero)
    err = rnea(model, data, q, v, a) - h - M @ a
    assert np.linalg.norm(err) < 1e-13 * (np.linalg.norm(M @ a) + np.linalg.norm(h))
    # kinetic energy from the point velocities (energy kernel, no M involved)
    T = energy(model, data, q, v).kinetic
    assert v @ M @ v == pytest.approx(2 * T, rel=1e-13)


def test_bias_and_gravity_forces(case):
    model, data = case
    rng = np.random.default_rng(4)
    q, v, _ = random_state(rng, model)
    zero = np.zeros(model.nq)
    np.testing.assert_allclose(bias_forces(model, data, q, v), rnea(model, data, q, v, zero),
                               rtol=0, atol=1e-13 * np.abs(rnea(model, data, q, v, zero)).max())
    g = gravity_forces(model, data, q)
    np.testing.assert_allclose(g, rnea(model, data, q, zero, zero) - model.K @ q, atol=1e-12)
    # the gravity force is the gradient of the gravitational energy (central differences)
    h = 1e-6
    grad = np.array([(energy(model, data, q + h * e, zero).gravitational
                      - energy(model, data, q - h * e, zero).gravitational) / (2 * h)
                     for e in np.eye(model.nq)])
    assert np.abs(grad - g).max() < 1e-7 * max(1.0, np.abs(g).max())


# ------------------------------------------------------------------------------------------
# Energy along the flow: exact time derivative by complex step
# ------------------------------------------------------------------------------------------
def energy_rate(model, q, v, a, h=1e-30):
    """d/dt of (T, V_e, V_g) along (q, v, a), exactly: Im E(q + i h v, v + i h a) / h.

    The energy kernel is generic in its number type, so complex-step differentiation has no
    truncation or cancellation error: the result is exact to round-off."""
    out = np.zeros(3, dtype=complex)
    energy_kernel(*model.kernel_args, q + 1j * h * v, v + 1j * h * a, out)
    return out.imag / h


def test_energy_is_conserved_by_the_free_flow(case):
    """No gravity, damping or torque: dE/dt along a = FD(q, v, 0) vanishes.

    Tolerance 1e-11 x the power scale |dT/dt| + |dV_e/dt| + (T + V_e) max|v| (the two terms
    that cancel, floored by energy x rate for the trivial rigid cases): the rate is exact
    (complex step), so what is left is the round-off of a, ~ eps kappa(M)."""
    model, _ = case
    spec = model.spec
    free = dataclasses.replace(spec, gravity=(0.0, 0.0), links=tuple(
        dataclasses.replace(link, damping_ratio=0.0) for link in spec.links))
    m0 = build_model(free, model.geometric_stiffening, model.motor_model)
    d0 = make_data(m0)
    rng = np.random.default_rng(5)
    for _ in range(3):
        q, v, _ = random_state(rng, m0, qe_scale=0.1)
        a = forward_dynamics(m0, d0, q, v, np.zeros(m0.n_links))
        dT, dVe, dVg = energy_rate(m0, q, v, a)
        assert dVg == 0.0
        e = energy(m0, d0, q, v)
        scale = abs(dT) + abs(dVe) + (e.kinetic + e.elastic) * np.abs(v).max()
        assert abs(dT + dVe) < 1e-11 * scale, (dT, dVe)


def test_power_balance_with_gravity_torque_and_damping(case):
    """dE/dt = tau . theta_dot - v . D v exactly (complex-step rate, same tolerance argument)."""
    model, data = case
    rng = np.random.default_rng(6)
    for _ in range(3):
        q, v, _ = random_state(rng, model, qe_scale=0.1)
        tau = rng.normal(size=model.n_links) * 3
        a = forward_dynamics(model, data, q, v, tau)
        rates = energy_rate(model, q, v, a)
        power = joint_power(tau, v) - damping_power(model, v)
        scale = np.abs(rates).sum() + abs(joint_power(tau, v)) + damping_power(model, v)
        assert abs(rates.sum() - power) < 1e-11 * scale
    e = energy(model, data, q, v)
    assert isinstance(e, Energy) and e.total == pytest.approx(e.kinetic + e.elastic + e.gravitational)


# ------------------------------------------------------------------------------------------
# Damaren (1998) two-link arm, Table 1: eq. 24-32 at q_e = 0
# ------------------------------------------------------------------------------------------
def damaren_spec(mode_kind="clamped-free", modes=2, J_r=0.001, J_t=0.001, m_t=1.0):
    link = Link(length=0.5, EI=1.0, mass=0.1, modes=modes, mode_kind=mode_kind,
                tip=TipBody(m_t, J_t), motor=Motor(rotor_inertia=J_r, gear_ratio=1.0))
    return ArmSpec(links=(link, link), gravity=(0.0, 0.0), name="Damaren 1998 Table 1")


def damaren_partitions(mi1, mi2, th2, l1=0.5, l2=0.5, ml1=0.1, ml2=0.1, mt1=1.0, mt2=1.0,
                       Jt1=0.001, Jt2=0.001, Jr1=0.001, Jr2=0.001, mr2=0.0):
    """M_theta_theta (2x2) and M_theta_e (2 x (n1+n2)) of Damaren eq. 24-32, as re-derived
    (docs/dynamics.md section 9 lists what the extracted equations garble)."""
    c2 = np.cos(th2)
    Psi1, Phi1, P1, H1 = mi1.phi_tip, mi1.dphi_tip, mi1.P, mi1.H
    Psi2, Phi2, P2, H2 = mi2.phi_tip, mi2.dphi_tip, mi2.P, mi2.H
    # eq. 24, 26: tip bodies
    Mtt_tip = np.array([
        [(mt1 + mt2) * l1**2 + 2 * mt2 * l1 * l2 * c2 + mt2 * l2**2 + Jt1 + Jt2,
         mt2 * l2 * (l1 * c2 + l2) + Jt2],
        [mt2 * l2 * (l1 * c2 + l2) + Jt2, mt2 * l2**2 + Jt2]])
    Mte_tip = np.block([
        [((mt1 + mt2) * l1 + mt2 * l2 * c2) * Psi1 + mt2 * l2 * (l1 * c2 + l2) * Phi1
         + (Jt1 + Jt2) * Phi1, mt2 * (l2 + l1 * c2) * Psi2 + Jt2 * Phi2],
        [mt2 * l2 * (c2 * Psi1 + l2 * Phi1) + Jt2 * Phi1, mt2 * l2 * Psi2 + Jt2 * Phi2]])
    # eq. 27, 29: links
    Mtt_lnk = np.array([
        [(ml1 + 3 * ml2) * l1**2 / 3 + ml2 * l1 * l2 * c2 + ml2 * l2**2 / 3,
         ml2 * l1 * l2 * c2 / 2 + ml2 * l2**2 / 3],
        [ml2 * l1 * l2 * c2 / 2 + ml2 * l2**2 / 3, ml2 * l2**2 / 3]])
    Mte_lnk = np.block([
        [ml2 * (l1 + l2 * c2 / 2) * Psi1 + ml2 * (l2 / 6) * (2 * l2 + 3 * l1 * c2) * Phi1 + H1,
         H2 + c2 * l1 * P2],
        [ml2 * (l2 / 6) * (3 * c2 * Psi1 + 2 * l2 * Phi1), H2]])
    # eq. 30, 32: rotors (rotor n turns with frame F_n: gear ratio 1)
    Mtt_rot = np.array([[Jr1 + Jr2 + mr2 * l1**2, Jr2], [Jr2, Jr2]])
    Mte_rot = np.block([[mr2 * l1 * Psi1 + Jr2 * Phi1, 0 * Psi2], [Jr2 * Phi1, 0 * Psi2]])
    return Mtt_tip + Mtt_lnk + Mtt_rot, Mte_tip + Mte_lnk + Mte_rot


def damaren_full_mass_matrix(mi1, mi2, th2, l1=0.5, l2=0.5, ml1=0.1, ml2=0.1, mt=1.0, Jt=0.001,
                             Jr=0.001):
    """The whole M at q_e = 0 assembled from Damaren eq. 16-18 (velocities, with the sign of the
    s_2 terms corrected) and eq. 20-23 (kinetic energies of tips, links, rotors)."""
    n1, n2 = mi1.P.size, mi2.P.size
    nq = 2 + n1 + n2
    s2, c2 = np.sin(th2), np.cos(th2)
    e1 = slice(2, 2 + n1)
    e2 = slice(2 + n1, nq)
    A1 = np.zeros((3, nq)); A1[2, 0] = 1                                   # v_1      (16)
    At1 = np.zeros((3, nq)); At1[1, 0] = l1; At1[2, 0] = 1                 # v_t1     (16)
    At1[1, e1] = mi1.phi_tip; At1[2, e1] = mi1.dphi_tip
    A2 = np.zeros((3, nq))                                                 # v_2      (17)
    A2[0, 0] = l1 * s2; A2[1, 0] = l1 * c2; A2[2, 0:2] = 1
    A2[0, e1] = s2 * mi1.phi_tip; A2[1, e1] = c2 * mi1.phi_tip; A2[2, e1] = mi1.dphi_tip
    At2 = A2.copy()                                                        # v_t2     (18)
    At2[1] += l2 * A2[2]
    At2[1, e2] = mi2.phi_tip; At2[2, e2] = mi2.dphi_tip
    M = np.zeros((nq, nq))
    Mtip = np.diag([mt, mt, Jt])                                            # (20)
    M += At1.T @ Mtip @ At1 + At2.T @ Mtip @ At2
    for A, e, mi, ml, l in ((A1, e1, mi1, ml1, l1), (A2, e2, mi2, ml2, l2)):   # (21)-(22)
        Mlnk = ml * np.array([[1, 0, 0], [0, 1, l / 2], [0, l / 2, l**2 / 3]])
        E = np.zeros((mi.P.size, nq)); E[:, e] = np.eye(mi.P.size)
        C = np.vstack([0 * mi.P, mi.P, mi.H])                               # (3, n)
        M += A.T @ Mlnk @ A + E.T @ C.T @ A + A.T @ C @ E + E.T @ mi.Mee @ E
    for A in (A1, A2):                                                      # (23), m_r = 0
        M += A.T @ np.diag([0.0, 0.0, Jr]) @ A
    return M


@pytest.mark.parametrize("th2", [0.0, np.pi / 2, 2.0, -0.7])
def test_damaren_mass_matrix_partitions(th2):
    spec = damaren_spec()
    model = build_model(spec)
    data = make_data(model)
    mi1, mi2 = model.integrals
    q = np.array([0.3, th2, 0, 0, 0, 0])
    M = mass_matrix(model, data, q)
    Mtt, Mte = damaren_partitions(mi1, mi2, th2)
    np.testing.assert_allclose(M[:2, :2], Mtt, rtol=1e-13)
    np.testing.assert_allclose(M[:2, 2:], Mte, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(M, damaren_full_mass_matrix(mi1, mi2, th2), rtol=1e-12, atol=1e-15)
    # the paper's numbers for the first cantilever mode (Section 3): psi(l) = 0.726 l psi'(l),
    # 2.56 P = m Psi, 3.52 H = m l Psi (we get 0.7265, 2.554, 3.516: his 2.56 is rounded up)
    assert mi1.phi_tip[0] / (0.5 * mi1.dphi_tip[0]) == pytest.approx(0.726, abs=5e-4)
    assert 0.1 * mi1.phi_tip[0] / mi1.P[0] == pytest.approx(2.56, abs=0.01)
    assert 0.1 * 0.5 * mi1.phi_tip[0] / mi1.H[0] == pytest.approx(3.52, abs=0.005)


@pytest.mark.parametrize("th2", [0.6, np.pi / 2, 2.4])
def test_damaren_momentum_imbalance_of_eq25_28_31(th2):
    """M_tt J_t^-1 J_e - M_te at q_e = 0 (eq. 25 - 26, 28 - 29, 31 - 32, proof of Theorem 1):
    the tip masses balance exactly, what is left is the links' first/second moments and the
    rotary inertias, [[m1 l1/3 Psi1 - H1 + Jt1 (Psi1/l1 - Phi1) + Jr1 Psi1/l1,
    m2 l2/3 Psi2 - H2 + l1 c2 (m2/2 Psi2 - P2) + Jt2 (Psi2/l2 - Phi2) + Jr2 Psi2/l2],
    [0, m2 l2/3 Psi2 - H2 + Jt2 (Psi2/l2 - Phi2) + Jr2 Psi2/l2]]."""
    from flexarm.engine.kinematics import end_effector_jacobians
    model = build_model(damaren_spec())
    q = np.array([0.2, th2, 0, 0, 0, 0])
    M = mass_matrix(model, make_data(model), q)
    Jt, Je = end_effector_jacobians(model, q)
    got = M[:2, :2] @ np.linalg.solve(Jt, Je) - M[:2, 2:]
    (mi1, mi2), l, m, Jt_, Jr = model.integrals, 0.5, 0.1, 0.001, 0.001
    Psi1, Phi1, Psi2, Phi2 = mi1.phi_tip, mi1.dphi_tip, mi2.phi_tip, mi2.dphi_tip
    d22 = m * l / 3 * Psi2 - mi2.H + Jt_ * (Psi2 / l - Phi2) + Jr * Psi2 / l
    expected = np.block([
        [m * l / 3 * Psi1 - mi1.H + Jt_ * (Psi1 / l - Phi1) + Jr * Psi1 / l,
         d22 + l * np.cos(th2) * (m / 2 * Psi2 - mi2.P)],
        [0 * Psi1, d22]])
    np.testing.assert_allclose(got, expected, atol=1e-13)


def test_damaren_lemma2_momentum_balance_with_linear_shapes():
    """Lemma 2: one linear shape per link and J_r = 0 give M_tt J_t^-1 J_e = M_te (any m_t,
    J_t, theta_2 in (0, pi)) - checks M and the kinematic Jacobians together."""
    from flexarm.engine.kinematics import end_effector_jacobians
    spec = damaren_spec(mode_kind="linear", modes=1, J_r=0.0, J_t=0.003, m_t=0.7)
    model = build_model(spec)
    data = make_data(model)
    for th2 in (0.4, np.pi / 2, 2.5):
        q = np.array([-0.2, th2, 0.0, 0.0])
        M = mass_matrix(model, data, q)
        Jt, Je = end_effector_jacobians(model, q)
        np.testing.assert_allclose(M[:2, :2] @ np.linalg.solve(Jt, Je), M[:2, 2:], rtol=1e-12)
    # with the cantilever modes and light tips the balance fails (the paper's point)
    model = build_model(damaren_spec(J_r=0.0, m_t=0.05, J_t=0.0))
    q = np.array([-0.2, 1.0, 0, 0, 0, 0])
    M = mass_matrix(model, make_data(model), q)
    Jt, Je = end_effector_jacobians(model, q)
    assert rel(M[:2, :2] @ np.linalg.solve(Jt, Je), M[:2, 2:]) > 1e-2


# ------------------------------------------------------------------------------------------
# Rigid two-link arm (modes = 0) against the textbook closed form
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("motor_model", ["complete", "approximate"])
def test_rigid_two_link_against_closed_form(motor_model):
    g0 = 9.81
    l1, l2, m1, m2 = 0.7, 0.45, 1.3, 0.8
    mt1, Jt1, mt2, Jt2 = 0.4, 0.01, 0.25, 0.004     # link tips (mt1 includes the elbow stator)
    Jr1, N1, Jr2, N2, ms2, Js2 = 2e-4, 20.0, 1e-4, 10.0, 0.3, 0.002
    spec = ArmSpec(links=(
        Link(l1, 1.0, m1, modes=0, tip=TipBody(mt1, Jt1), motor=Motor(Jr1, N1)),
        Link(l2, 1.0, m2, modes=0, tip=TipBody(mt2, Jt2), motor=Motor(Jr2, N2, ms2, Js2))),
        gravity=(0.0, -g0))
    model = build_model(spec, motor_model=motor_model)
    data = make_data(model)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 2)
        v = rng.normal(size=2)
        a = rng.normal(size=2)
        c1, c2, s2, c12 = np.cos(q[0]), np.cos(q[1]), np.sin(q[1]), np.cos(q[0] + q[1])
        ma, Ja = mt1 + ms2, Jt1 + Js2                # everything at the elbow
        alpha = (m1 * l1**2 / 3 + ma * l1**2 + Ja + m2 * (l1**2 + l2**2 / 3)
                 + mt2 * (l1**2 + l2**2) + Jt2)
        beta = m2 * l1 * l2 / 2 + mt2 * l1 * l2
        delta = m2 * l2**2 / 3 + mt2 * l2**2 + Jt2
        M = np.array([[alpha + 2 * beta * c2, delta + beta * c2], [delta + beta * c2, delta]])
        # rotors: psi_1 = N1 theta_1, psi_2 = theta_1 + N2 theta_2 (complete)
        if motor_model == "complete":
            M += Jr1 * N1**2 * np.diag([1, 0]) + Jr2 * np.array([[1, N2], [N2, N2**2]])
        else:
            M += np.diag([Jr1 * N1**2, Jr2 * N2**2])
        hc = beta * s2
        C = np.array([-hc * (2 * v[0] * v[1] + v[1] ** 2), hc * v[0] ** 2])
        g = g0 * np.array([(m1 / 2 + ma + m2 + mt2) * l1 * c1 + (m2 / 2 + mt2) * l2 * c12,
                           (m2 / 2 + mt2) * l2 * c12])
        np.testing.assert_allclose(mass_matrix(model, data, q), M, rtol=1e-14)
        np.testing.assert_allclose(bias_forces(model, data, q, v), C + g, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(gravity_forces(model, data, q), g, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(rnea(model, data, q, v, a, gravity=False), M @ a + C, rtol=1e-13,
                                   atol=1e-13)
        np.testing.assert_allclose(forward_dynamics(model, data, q, v, M @ a + C + g), a, rtol=1e-12)


# ------------------------------------------------------------------------------------------
# Geometric stiffening: the rotating cantilever with a tip mass
# ------------------------------------------------------------------------------------------
def test_centrifugal_stiffening_of_a_rotating_link():
    """One link spinning at Omega (theta'' = 0): the elastic rows linearised in q_e are
    (K + Omega^2 [G2 + m_t l S_tip - Mee - m_t phi_tip phi_tip^T]) q_e: the axial-tension
    (Southwell) stiffening of the link's own mass and of the tip mass, minus the centrifugal
    softening of the transverse motion. Without geometric stiffening only K - Omega^2 (...)."""
    m_t, Om = 0.4, 3.0
    spec = ArmSpec(links=(Link(0.8, 2.0, 0.5, modes=3, tip=TipBody(m_t, 0.0)),))
    for stiff in (True, False):
        model = build_model(spec, geometric_stiffening=stiff)
        data = make_data(model)
        mi = model.integrals[0]
        h = 1e-6
        v = np.array([Om, 0, 0, 0])
        J = np.column_stack([(rnea(model, data, h * e, v, np.zeros(4))
                              - rnea(model, data, -h * e, v, np.zeros(4)))[1:] / (2 * h)
                             for e in np.eye(4)[1:]])
        soft = mi.Mee + m_t * np.outer(mi.phi_tip, mi.phi_tip)
        stiffen = mi.G2 + m_t * 0.8 * mi.S_tip if stiff else 0.0
        expected = model.K[1:, 1:] + Om**2 * (stiffen - soft)
        np.testing.assert_allclose(J, expected, rtol=1e-7, atol=1e-7 * np.abs(expected).max())


# ------------------------------------------------------------------------------------------
# Motor models
# ------------------------------------------------------------------------------------------
def test_complete_minus_approximate_motor_model_is_the_rotor_coupling():
    """M_complete - M_approx = sum_k J_rk (g_k g_k^T - N_k^2 e_k e_k^T), g_k = d psi_k / dq:
    1 on theta_1..theta_{k-1}, N_k on theta_k, dphi_tip on the elastic coordinates of links < k."""
    spec = make_arm((2, 1, 2), seed=3)
    mc, ma = build_model(spec), build_model(spec, motor_model="approximate")
    rng = np.random.default_rng(8)
    q, _, _ = random_state(rng, mc)
    diff = mass_matrix(mc, make_data(mc), q) - mass_matrix(ma, make_data(ma), q)
    expected = np.zeros_like(diff)
    for k in range(3):
        g = np.zeros(mc.nq)
        g[:k] = 1.0
        g[k] = mc.gear_ratio[k]
        for j in range(k):
            g[mc.elastic_slice(j)] = mc.integrals[j].dphi_tip
        e = np.zeros(mc.nq)
        e[k] = mc.gear_ratio[k]
        expected += mc.rotor_inertia[k] * (np.outer(g, g) - np.outer(e, e))
    np.testing.assert_allclose(diff, expected, atol=1e-14 * np.abs(expected).max())


def test_damping_is_modal_and_dissipates():
    spec = make_arm((3, 2), damping=0.05, seed=4)
    model = build_model(spec)
    for i, mi in enumerate(model.integrals):
        sl = model.elastic_slice(i)
        np.testing.assert_allclose(np.diag(model.D[sl, sl]),
                                   2 * 0.05 * np.sqrt(np.diag(mi.Kee) * np.diag(mi.Mee)))
    assert np.count_nonzero(model.D - np.diag(np.diag(model.D))) == 0
    assert damping_power(model, np.ones(model.nq)) > 0


# ------------------------------------------------------------------------------------------
# Bad input
# ------------------------------------------------------------------------------------------
def test_non_finite_input_raises_one_line_model_errors():
    model = build_model(make_arm((2, 2)))
    data = make_data(model)
    q = np.zeros(model.nq)
    tau = np.zeros(2)
    for bad in (np.nan, np.inf, -np.inf):
        for which in ("q", "v", "tau"):
            args = {"q": q.copy(), "v": q.copy(), "tau": tau.copy()}
            args[which][1] = bad
            with pytest.raises(ModelError) as err:
                forward_dynamics(model, data, args["q"], args["v"], args["tau"])
            msg = str(err.value)
            assert "\n" not in msg and msg.startswith(f"{which}[1]") and "finite" in msg
    qb = q.copy()
    qb[3] = np.nan
    for fn in (lambda: rnea(model, data, qb, q, q), lambda: mass_matrix(model, data, qb),
               lambda: bias_forces(model, data, qb, q), lambda: gravity_forces(model, data, qb),
               lambda: energy(model, data, qb, q)):
        with pytest.raises(ModelError, match=r"q\[3\] \('q1.2'\) = nan"):
            fn()
    with pytest.raises(ModelError, match="shape"):
        forward_dynamics(model, data, q[:3], q, tau)
    with pytest.raises(ModelError, match="data"):
        mass_matrix(model, make_data(build_model(make_arm((1,)))), q)
    with pytest.raises(ModelError, match="motor_model"):
        build_model(make_arm((1,)), motor_model="exact")


@pytest.mark.parametrize("modes", [0, 2])
def test_massless_free_end_is_a_model_error_naming_the_link(modes):
    spec = make_arm((2, modes), tips=False, motors=False, payload=False)
    links = list(spec.links)
    links[1] = dataclasses.replace(links[1], mass=0.0, mode_kind="clamped-free")
    spec = dataclasses.replace(spec, links=tuple(links))
    model = build_model(spec)
    data = make_data(model)
    q = np.full(model.nq, 0.1)
    with pytest.raises(ModelError) as err:
        forward_dynamics(model, data, q, q, np.zeros(2))
    msg = str(err.value)
    assert "\n" not in msg and "not positive definite" in msg and "'theta2' (link 2)" in msg
    # a tip mass on the massless link makes the rigid arm regular again
    links[1] = dataclasses.replace(links[1], modes=0, tip=TipBody(0.2, 0.0))
    model = build_model(dataclasses.replace(spec, links=tuple(links)))
    forward_dynamics(model, make_data(model), np.zeros(model.nq), np.zeros(model.nq), np.zeros(2))


# ------------------------------------------------------------------------------------------
# Model bookkeeping
# ------------------------------------------------------------------------------------------
def test_model_layout_and_names():
    spec = make_arm((2, 0, 3))
    model = build_model(spec)
    assert model.nq == 8 and model.n_links == 3
    assert model.q_names == ("theta1", "theta2", "theta3", "q1.1", "q1.2", "q3.1", "q3.2", "q3.3")
    assert model.q_offsets == (3, 5, 5)
    assert [model.link_of(i) for i in range(8)] == [1, 2, 3, 1, 1, 3, 3, 3]
    assert model.kernel_args[0].dtype == np.int64 and model.kernel_args[2].dtype == np.float64
    with pytest.raises((AttributeError, dataclasses.FrozenInstanceError)):
        model.nq = 3
    with pytest.raises(ValueError):
        model.modal[0] = 1.0
    # tip totals: tip body + next stator + payload on the last link
    assert model.tip_mass[0] == pytest.approx(spec.links[0].tip.mass + spec.links[1].motor.stator_mass)
    assert model.tip_mass[2] == pytest.approx(spec.links[2].tip.mass + spec.payload.mass)


# ------------------------------------------------------------------------------------------
# Compiled kernels from other njit code; NUMBA_DISABLE_JIT
# ------------------------------------------------------------------------------------------
@njit(cache=True)
def _fd_many(args, work, q, v, tau, out, n):
    status = 0
    for _ in range(n):
        status = forward_dynamics_kernel(*args, work, q, v, tau, out)
    return status


@njit(cache=True)
def _id_in_njit(args, work, q, v, a, out):
    rnea_kernel(*args, work, q, v, a, True, out)


def test_kernels_callable_from_njit():
    model = build_model(make_arm((2, 2)))
    data = make_data(model)
    rng = np.random.default_rng(9)
    q, v, a = random_state(rng, model)
    tau = rng.normal(size=2)
    out = np.zeros(model.nq)
    assert _fd_many(model.kernel_args, data.work, q, v, tau, out, 3) == 0
    np.testing.assert_array_equal(out, forward_dynamics(model, data, q, v, tau))
    _id_in_njit(model.kernel_args, data.work, q, v, a, out)
    np.testing.assert_array_equal(out, rnea(model, data, q, v, a))


def test_same_results_with_numba_disabled():
    model = build_model(make_arm((2, 1), seed=5))
    data = make_data(model)
    q = np.array([0.3, -0.8, 0.02, -0.01, 0.03])
    v = np.array([1.0, -0.5, 0.3, 0.2, -0.4])
    tau = np.array([0.7, -0.2])
    expected = np.concatenate([forward_dynamics(model, data, q, v, tau),
                               rnea(model, data, q, v, v), mass_matrix(model, data, q).ravel(),
                               [energy(model, data, q, v).total]])
    script = textwrap.dedent(f"""
        import sys, numpy as np
        sys.path.insert(0, {os.path.dirname(__file__)!r})
        import numba
        assert numba.config.DISABLE_JIT
        from test_dynamics import make_arm
        from flexarm.engine.model import build_model, make_data
        from flexarm.engine.dynamics import forward_dynamics, rnea, mass_matrix, energy
        m = build_model(make_arm((2, 1), seed=5)); d = make_data(m)
        q = np.array({q.tolist()}); v = np.array({v.tolist()}); tau = np.array({tau.tolist()})
        r = np.concatenate([forward_dynamics(m, d, q, v, tau), rnea(m, d, q, v, v),
                            mass_matrix(m, d, q).ravel(), [energy(m, d, q, v).total]])
        print(repr(r.tolist()))
    """)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env,
                         timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    got = np.array(eval(res.stdout.strip().splitlines()[-1]))
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-13)
