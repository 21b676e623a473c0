"""flexarm.linear: linearisation, modes, Damaren's J_alpha / Lemmas / transfer matrix, export.

Reference values: Damaren (1998) §5 and the large-tip-mass limit of REFERENCES.md (pinned-pinned
links, 14.0496 / 56.1985 Hz), the independent finite-element frame of tests/reference/fe_frame.py, the
nonlinear forward dynamics (small-amplitude agreement), a rigid pendulum and cantilever statics.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import replace

import numpy as np
import pytest
import scipy.io
from scipy.integrate import solve_ivp

from flexarm import linear as fl
from flexarm.engine.dynamics import forward_dynamics
from flexarm.errors import FlexarmError, ModelError, OptionError
from flexarm.arm.examples import load_example
from flexarm.engine.kinematics import end_effector, end_effector_jacobians
from flexarm.engine.model import build_model, make_data
from flexarm.arm.spec import ArmSpec, Link, Motor, TipBody, dump_arm, loads_arm

sys.path.insert(0, os.path.dirname(__file__))
from reference.fe_frame import arm_frequencies_hz  # noqa: E402

PINNED_PINNED_HZ = np.array([1, 1, 4, 4]) * np.pi / (2 * 0.5**2) * np.sqrt(1.0 / 0.2)  # 14.0496, 56.1985


def with_modes(spec: ArmSpec, modes: int, kind: str | None = None) -> ArmSpec:
    return replace(spec, links=tuple(replace(l, modes=modes, mode_kind=kind or l.mode_kind) for l in spec.links))


def fe_links(spec: ArmSpec) -> list[dict]:
    """The FE description of an arm (tip bodies + the next motor's stator at each tip)."""
    out = []
    for i, l in enumerate(spec.links):
        nxt = spec.links[i + 1].motor if i + 1 < spec.n_links else None
        tip_m = (l.tip.mass if l.tip else 0.0) + (nxt.stator_mass if nxt else 0.0)
        tip_J = (l.tip.inertia if l.tip else 0.0) + (nxt.stator_inertia if nxt else 0.0)
        if i == spec.n_links - 1:
            tip_m += spec.payload.mass
            tip_J += spec.payload.inertia
        out.append(dict(length=l.length, EI=l.EI, mass=l.mass, tip_mass=tip_m, tip_inertia=tip_J,
                        rotor_inertia=l.motor.rotor_inertia if l.motor else 0.0,
                        gear_ratio=l.motor.gear_ratio if l.motor else 1.0))
    return out


# --------------------------------------------------------------------------------------------
# Linearisation
# --------------------------------------------------------------------------------------------
def test_linearize_structure_and_poles():
    spec = replace(load_example("damaren1998"), links=tuple(replace(l, damping_ratio=0.01)
                                                              for l in load_example("damaren1998").links))
    m = build_model(spec)
    lin = fl.linearize(m, (0.3, np.pi / 2), outputs=("theta", "theta_dot", "ee", "ee_dot", "mu_tip_rate",
                                                     "tip_deflection", "q"), mu=0.5)
    nq, n = m.nq, m.n_links
    assert lin.A.shape == (2 * nq, 2 * nq) and lin.B.shape == (2 * nq, n)
    assert lin.state_names[:nq] == m.q_names and lin.state_names[nq] == "theta1_dot"
    assert lin.input_names == ("tau1", "tau2")
    assert lin.output_names[:6] == ("theta1", "theta2", "theta1_dot", "theta2_dot", "x_ee", "y_ee")
    assert lin.C.shape == (len(lin.output_names), 2 * nq) and np.all(lin.D == 0)
    # the damping is the engine's modal damping (checked against d rnea / dv)
    np.testing.assert_allclose(fl.damping_matrix(m, lin.q_bar, check=True), m.D)
    np.testing.assert_allclose(lin.damping, m.D)
    assert np.all(lin.K_gravity == 0) and np.all(lin.tau_bar == 0) and np.abs(lin.residual).max() == 0
    # poles: the vibration modes (light classical damping) and 2 rigid double poles at 0
    r = fl.modes(m, (0.3, np.pi / 2))
    p = lin.poles()
    wn = np.sort(np.abs(p))[2 * n:]
    np.testing.assert_allclose(wn[::2], r.omega, rtol=5e-4)   # |lambda| = omega + O(zeta^2) (non-classical D)
    # outputs: end-effector rows are the kinematic Jacobians; mu-tip rate = J_th, mu J_e
    Jt, Je = end_effector_jacobians(m, lin.q_bar)
    i = lin.output_names.index("x_mu_dot")
    np.testing.assert_allclose(lin.C[i:i + 2, nq:], np.hstack([Jt, 0.5 * Je]), atol=1e-15)
    np.testing.assert_allclose(lin.y_bar[4:6], end_effector(m, lin.q_bar), atol=1e-15)


def test_gravity_equilibrium_and_stiffness():
    # rigid pendulum hanging down: the free "rigid" mode is the pendulum, omega^2 = 3 g / (2 l)
    link = Link(length=0.8, EI=50.0, mass=1.2, modes=0)
    m = build_model(ArmSpec(links=(link,), gravity=(0.0, -9.81)))
    r = fl.modes(m, (-np.pi / 2,))
    np.testing.assert_allclose(r.rigid_frequencies_hz[0], np.sqrt(1.5 * 9.81 / 0.8) / (2 * np.pi), rtol=1e-8)
    # horizontal cantilever (joint held) under its weight + a tip mass: linear statics
    rho, l, EI, P = 0.5, 0.6, 400.0, 0.3
    link = Link(length=l, EI=EI, mass=rho * l, modes=6, tip=TipBody(P, 0.0))
    m = build_model(ArmSpec(links=(link,), gravity=(0.0, -9.81)))
    q = fl.static_equilibrium(m, (0.0,))
    tip = float(m.integrals[0].phi_tip @ q[1:])
    expected = -9.81 * (rho * l**4 / (8 * EI) + P * l**3 / (3 * EI))
    assert abs(tip / expected - 1) < 2e-3
    lin = fl.linearize(m, (0.0,), "gravity")
    assert np.abs(lin.residual).max() < 1e-9
    np.testing.assert_allclose(lin.tau_bar[0], 9.81 * (rho * l**2 / 2 + P * l), rtol=1e-3)  # holding torque
    np.testing.assert_allclose(lin.K, lin.K.T)
    assert np.abs(lin.K_gravity).max() > 0
    # undeformed under gravity: q_e = 0 is not at rest, the residual says so
    assert np.abs(fl.linearize(m, (0.0,), "undeformed").residual).max() > 1e-3


@pytest.mark.parametrize("eps", [1e-3, 1e-4])
def test_state_space_matches_nonlinear_dynamics(eps):
    """x' = A x + B u against forward_dynamics from a small deflection and a small torque step
    about the static equilibrium under gravity: relative difference O(amplitude)."""
    base = load_example("damaren1998")
    spec = replace(base, gravity=(0.0, -2.0), links=tuple(replace(l, damping_ratio=0.02) for l in base.links))
    m, d = build_model(spec), None
    d = make_data(m)
    lin = fl.linearize(m, (0.3, 1.2), "gravity", outputs=("ee",))
    nq = m.nq
    x0 = np.zeros(2 * nq)
    x0[0], x0[2], x0[nq - 1] = 0.05 * eps, 0.01 * eps, 0.02 * eps
    u = np.array([0.5, -0.2]) * eps
    t = np.linspace(0.0, 0.3, 31)
    x_lin, y_lin = lin.response(t, x0, u)
    xb = np.concatenate([lin.q_bar, np.zeros(nq)])
    sol = solve_ivp(lambda _, x: np.concatenate([x[nq:], forward_dynamics(m, d, x[:nq], x[nq:], lin.tau_bar + u)]),
                    (0.0, t[-1]), xb + x0, t_eval=t, rtol=1e-10, atol=1e-14, method="DOP853")
    dx = sol.y.T - xb
    err = np.abs(dx - x_lin).max() / np.abs(x_lin).max()
    print(f"eps = {eps:g}: relative difference linear vs nonlinear {err:.3g}")
    assert err < 3 * eps
    assert np.abs(y_lin - x_lin @ lin.C.T).max() == 0


# --------------------------------------------------------------------------------------------
# Modes
# --------------------------------------------------------------------------------------------
def test_mode_shapes_of_a_flexible_base():
    # mast_arm's mast: joint_angle pi/2, 1.5 m, straight up from the clamp at rest
    from flexarm.engine.kinematics import base_point_position

    m = build_model(load_example("mast_arm"))
    r = fl.modes(m, (0.0, 0.0), n_points=11)
    np.testing.assert_allclose(r.base_points, np.column_stack([np.zeros(11), np.linspace(0, 1.5, 11)]),
                               atol=1e-15)
    assert r.base_x[-1] == 1.5 and r.base_shapes.shape == (3, 11, 2)
    assert np.all(r.base_shapes[:, 0] == 0)                  # the clamp holds
    # the mast's tip carries link 1's root, and the shapes are the derivative of the positions
    np.testing.assert_allclose(r.base_shapes[:, -1], r.shapes[:, 0, 0], atol=1e-12)
    h = 1e-6
    for a in range(3):
        plus, minus = (base_point_position(m, r.q_bar + sign * h * r.vectors[:, a], r.base_x)
                       for sign in (1, -1))
        np.testing.assert_allclose((plus - minus) / (2 * h), r.base_shapes[a], atol=1e-7)
    assert np.abs(r.base_shapes[:2, -1, 0]).min() > 0.1     # the first two modes sway the mast
    exported = json.loads(json.dumps(r.to_dict()))["base"]
    np.testing.assert_allclose(exported["shapes"], r.base_shapes, rtol=0, atol=0)
    assert fl.modes(build_model(load_example("damaren1998"))).to_dict()["base"] is None
    with pytest.raises(ModelError, match="no flexible"):
        base_point_position(build_model(load_example("damaren1998")), np.zeros(6), [0.0])


def test_modes_orthonormality_shapes_and_fields():
    m = build_model(load_example("damaren1998"))
    th = (0.3, np.pi / 2)
    r = fl.modes(m, th, n_points=11)
    M = fl.linearize(m, th).M
    V = r.vectors
    np.testing.assert_allclose(V.T @ M @ V, np.eye(V.shape[1]), atol=1e-10)          # eq. 6
    np.testing.assert_allclose(V.T @ m.K @ V, np.diag(r.omega**2), atol=1e-8 * r.omega.max()**2)  # eq. 7
    np.testing.assert_allclose(V.T @ M @ np.eye(m.nq, 2), 0, atol=1e-10)                # q_a^T M Q_r = 0
    assert np.all(np.diff(r.frequencies_hz) >= 0) and np.all(r.rigid_frequencies_hz == 0)
    # the physical shape at the end effector is rho_a = J_th theta_a + J_e q_ea
    Jt, Je = end_effector_jacobians(m, r.q_bar)
    np.testing.assert_allclose(r.shapes[:, 1, -1], (Jt @ V[:2] + Je @ V[2:]).T, atol=1e-12)
    np.testing.assert_allclose(r.j_alpha, fl.endpoint_node_measure(m, th), rtol=1e-9)
    json.dumps(r.to_dict())
    assert r.points.shape == (2, 11, 2) and r.shapes.shape == (4, 2, 11, 2)
    # default theta: spec.initial_theta; locked joints: zero joint rows, no J_alpha
    assert np.all(fl.modes(m).theta_rad == 0)
    lk = fl.modes(m, th, "locked")
    assert np.all(lk.vectors[:2] == 0) and np.all(np.isnan(lk.j_alpha)) and lk.rigid_frequencies_hz.size == 0
    # damping ratios: one link with modal damping, locked joint -> exactly zeta
    link = Link(length=0.5, EI=2.0, mass=0.3, modes=3, damping_ratio=0.03)
    np.testing.assert_allclose(fl.modes(build_model(ArmSpec(links=(link,))), (0.0,), "locked").damping_ratios, 0.03)


def test_large_tip_mass_limit_pinned_pinned():
    """REFERENCES.md: theta2 = 90 deg, J_t = J_r = 0: the unconstrained frequencies tend to
    14.05 Hz (twice) and 56.20 Hz (twice) as m_t/m_l grows, with enough modes per link."""
    errors = {}
    for ratio in (10.0, 100.0, 1e4):
        for modes in (2, 8, 20):
            f = fl.modes(build_model(fl.damaren_arm(ratio, modes=modes)), (0.0, np.pi / 2)).frequencies_hz[:4]
            errors[ratio, modes] = np.abs(f / PINNED_PINNED_HZ - 1).max()
    for (ratio, modes), e in sorted(errors.items()):
        print(f"m_t/m_l = {ratio:g}, {modes} clamped-free modes/link: max error {100 * e:.3f} %")
    assert errors[1e4, 20] < 2e-4                        # 14.0500, 14.0500, 56.2019, 56.2019
    assert errors[1e4, 2] > errors[1e4, 8] > errors[1e4, 20]
    assert errors[10.0, 20] > errors[100.0, 20] > errors[1e4, 20]
    f = fl.modes(build_model(fl.damaren_arm(1e4, modes=20)), (0.0, np.pi / 2)).frequencies_hz[:4]
    np.testing.assert_allclose(f, [14.05, 14.05, 56.20, 56.20], atol=5e-3)


def _fe_errors(spec, theta, joints, kind, modes_list):
    fe = arm_frequencies_hz(fe_links(spec), theta, joints, elements=24)[:4]
    out = []
    for nm in modes_list:
        f = fl.modes(build_model(with_modes(spec, nm, kind)), theta, joints).frequencies_hz[:4]
        out.append(np.abs(f / fe - 1).max())
    return fe, out


@pytest.mark.parametrize("joints", ["free", "locked"])
def test_frequencies_agree_with_finite_elements(joints):
    """Damaren Table 1 (tip inertias, rotors) and the Bascetta prototype (stator masses and
    inertias, geared rotors N = 200, 100), against the FE frame: the first four frequencies
    converge as modes are added, to < 0.5 % (clamped-tip bases)."""
    for name, theta in (("damaren1998", (0.3, np.pi / 2)), ("bascetta_prototype", (0.0, 0.7))):
        spec = load_example(name)
        fe, err = _fe_errors(spec, theta, joints, "clamped-tip", (2, 4, 8))
        print(f"{name} {joints}: FE {np.round(fe, 4)} Hz; clamped-tip 2/4/8 modes max error "
              + ", ".join(f"{100 * e:.4f} %" for e in err))
        assert err[0] > err[1] > err[2] and err[1] < 5e-3 and err[2] < 1e-4
    # clamped-free modes converge too, from above (Rayleigh-Ritz), but slowly with heavy tips
    _, err = _fe_errors(load_example("bascetta_prototype"), (0.0, 0.7), joints, "clamped-free", (2, 8, 20))
    print("bascetta clamped-free 2/8/20 modes: " + ", ".join(f"{100 * e:.3f} %" for e in err))
    assert err[0] > err[1] > err[2]


@pytest.mark.parametrize("joints", ["free", "locked"])
def test_mode_frequencies_alone_are_those_of_the_modes(joints):
    """mode_frequencies_hz (what the default joint-PD gains call) solves the eigenproblem of
    modes() without its shapes and J_alpha: the same numbers, bit for bit; and they meet the FE
    frame as modes() does (8 clamped-tip modes per link: < 1e-4, the test above)."""
    from flexarm.linear.modal import mode_frequencies_hz

    spec, theta = load_example("damaren1998"), (0.3, np.pi / 2)
    model = build_model(with_modes(spec, 8, "clamped-tip"))
    alone = mode_frequencies_hz(model, theta, joints)
    assert np.array_equal(alone, fl.modes(model, theta, joints).frequencies_hz)
    fe = arm_frequencies_hz(fe_links(spec), theta, joints, elements=24)[:4]
    np.testing.assert_allclose(alone[:4], fe, rtol=1e-4)
    with pytest.raises(OptionError, match="joints"):
        mode_frequencies_hz(model, theta, "clamped")


# --------------------------------------------------------------------------------------------
# J_alpha, Lemma 1, Lemma 2, sweeps
# --------------------------------------------------------------------------------------------
def test_jalpha_figure_2_and_3_claims():
    arm = fl.damaren_arm(10.0)
    ratios = np.geomspace(10.0, 1e4, 400)
    sw = fl.jalpha_sweep(arm, "mass_ratio", ratios)
    assert sw.method == "affine" and sw.j_alpha.shape == (400, 4)
    print("J_alpha at m_t/m_l = 10:", np.round(sw.j_alpha[0], 5))
    assert sw.j_alpha.max() < 0.01                                          # Fig. 2
    # Theorem 1: J_alpha = O(m_l / m_t)
    scaled = sw.j_alpha * ratios[:, None]
    assert scaled[-1].max() < 1.2 * scaled[0].max() and scaled[-1].min() > 0.5 * scaled[0].min()
    # the vectorised sweep equals the one-at-a-time computation (to round-off: rho_a is a
    # difference of O(1) terms, so its absolute accuracy is ~1e-10)
    for k in (0, 200, 399):
        np.testing.assert_allclose(sw.j_alpha[k], fl.endpoint_node_measure(
            build_model(fl.damaren_arm(ratios[k])), (0.0, np.pi / 2)), rtol=1e-6, atol=1e-9)
    th = fl.jalpha_sweep(arm, "theta2", np.radians(np.linspace(1, 179, 357)))
    assert th.method == "kernel" and th.j_alpha.max() < 0.03                  # Fig. 3
    np.testing.assert_allclose(th.j_alpha[100], fl.endpoint_node_measure(
        build_model(arm), (0.0, th.values[100])), rtol=1e-6)


def test_jalpha_figures_4_and_5_claims():
    arm = fl.damaren_arm(10.0)
    jt = fl.jalpha_sweep(arm, "tip_inertia_ratio", np.geomspace(1e-4, 1.0, 2000))
    # Fig. 4: critical tip inertias where J_alpha dips to (nearly) zero
    j = jt.j_alpha[:, 0]
    k = int(np.argmin(j))
    assert 0 < k < j.size - 1 and j[k] < 1e-2 * j[0]
    jr = fl.jalpha_sweep(arm, "rotor_inertia_ratio", np.concatenate([[0.0, 1e-7], np.geomspace(1e-4, 1.0, 400)]))
    j0, j_small, j_01, j_1 = jr.j_alpha[0], jr.j_alpha[1], jr.j_alpha[-101], jr.j_alpha[-1]
    print("J_alpha at J_r/(m_t l^2) = 0.1 and 1:", np.round(j_01, 4), np.round(j_1, 4))
    np.testing.assert_allclose(j_small, j0, rtol=1e-3)               # continuous as J_r -> 0
    # Fig. 5: large rotors destroy the balance, J_alpha ~ J_r for modes 1, 2, 4, while mode 3
    # tends to a constant below 0.004 (Damaren's text: alpha = 3, 5, 7, 9)
    np.testing.assert_allclose((j_1 / j_01)[[0, 1, 3]], 10.0, rtol=0.3)
    assert abs(j_1[2] / j_01[2] - 1) < 0.05 and j_1[2] < 0.004
    np.testing.assert_allclose(jr.j_alpha[200], fl.endpoint_node_measure(build_model(
        fl.damaren_arm(10.0, rotor_inertia_ratio=jr.values[200])), (0.0, np.pi / 2)), rtol=1e-6, atol=1e-9)


def test_lemma1_identity_and_lemma2_linear_shapes():
    # Lemma 1's identity: rho_a = J_th M_thth^-1 (M_thth J_th^-1 J_e - M_the) q_ea
    m = build_model(load_example("damaren1998"))
    th = (0.2, 1.1)
    r = fl.modes(m, th)
    R = fl.lemma1_residual(m, th)
    M = fl.linearize(m, th).M
    Jt, Je = fl.task_jacobians(m, r.q_bar)
    rho = Jt @ np.linalg.solve(M[:2, :2], R @ r.vectors[2:])
    np.testing.assert_allclose(rho, Jt @ r.vectors[:2] + Je @ r.vectors[2:], atol=1e-12)
    assert np.abs(fl.lemma1_residual(m, th, normalized=True)).max() > 1e-3
    # Lemma 2: one linear shape function per link, J_r = 0: the balance holds exactly
    for ratio, jt, th2 in ((10.0, 0.1, 1.0), (0.5, 0.7, 2.5), (3.0, 0.0, 0.3)):
        arm = fl.damaren_arm(ratio, tip_inertia_ratio=jt, modes=1, mode_kind="linear")
        res = fl.lemma1_residual(build_model(arm), (0.4, th2))
        assert np.abs(res).max() < 1e-15
        # the modes themselves exist only for J_r > 0 (else M is singular): J_alpha -> 0 with J_r
        with pytest.raises(ModelError, match="not positive definite"):
            fl.modes(build_model(arm), (0.4, th2))
        eps = 1e-10
        ja = fl.endpoint_node_measure(build_model(fl.damaren_arm(ratio, jt, eps, 1, "linear")), (0.4, th2))
        print(f"Lemma 2 arm m_t/m_l = {ratio}: J_alpha at J_r = 1e-10 m_t l^2: {ja}")
        assert ja.max() < 1e-8


def test_sweep_of_10000_configurations_runs():
    sw = fl.jalpha_sweep(fl.damaren_arm(10.0), "theta2", np.linspace(0.01, np.pi - 0.01, 10_000))
    print(f"10,000 configurations: {sw.elapsed_s:.3f} s ({sw.method})")
    assert sw.j_alpha.shape == (10_000, 4) and np.all(np.isfinite(sw.j_alpha))


def test_rigid_jacobians_match_kinematics():
    spec = ArmSpec(links=tuple(Link(length=0.3 + 0.1 * i, EI=2.0, mass=0.2, modes=2 + i % 2) for i in range(3)))
    m = build_model(spec)
    rng = np.random.default_rng(1)
    th = rng.uniform(-3, 3, (5, 3))
    Jt, Je = fl._rigid_jacobians(m, th, angle=True)
    for b in range(5):
        q = np.zeros(m.nq)
        q[:3] = th[b]
        et, ee = end_effector_jacobians(m, q, angle=True)
        np.testing.assert_allclose(Jt[b], et, atol=1e-12)
        np.testing.assert_allclose(Je[b], ee, atol=1e-12)


# --------------------------------------------------------------------------------------------
# Transfer matrix and positive realness
# --------------------------------------------------------------------------------------------
def test_transfer_matrix_forms_agree():
    m = build_model(load_example("damaren1998"))
    th, mu = (0.2, np.pi / 2), 0.7
    tf = fl.transfer_matrix(m, th, mu)
    s = np.array([0.5 + 3j, 40j + 1, 0.1 + 900j])
    G = tf(s)
    np.testing.assert_allclose(G, tf.direct(s), rtol=1e-9, atol=1e-12 * np.abs(G).max())
    # = the state-space model from torque to mu-tip rate, with tau = J_th^T u
    lin = fl.linearize(m, th, outputs=("mu_tip_rate",), mu=mu)
    np.testing.assert_allclose(lin.transfer(s) @ tf.J_theta.T, G, rtol=1e-9, atol=1e-12 * np.abs(G).max())
    # Bode data of both
    bd = fl.bode(tf)
    assert bd.response.shape[1:] == (2, 2) and np.all(np.isfinite(bd.magnitude_db))
    assert fl.bode(lin, omega=[1.0, 10.0]).response.shape == (2, 2, 2)


def test_positive_realness_threshold():
    # SISO (one link): c_a b_a > 0 only needs equal signs; the threshold is min(-1/k_a)
    link = Link(length=0.5, EI=1.0, mass=0.1, modes=4, tip=TipBody(0.1, 0.0), motor=Motor(1e-3))
    siso = build_model(ArmSpec(links=(link,)))
    mu_star = fl.mu_threshold(siso, (0.3,))
    print(f"single link mu* = {mu_star:.6f}")
    assert 0 < mu_star < 1
    for factor, expect in ((0.0, True), (0.9, True), (1.1, False), (2.0, False)):
        pr = fl.positive_real(fl.transfer_matrix(siso, (0.3,), factor * mu_star))
        assert pr.coefficient_ok is expect and pr.sweep_ok is expect and pr.ok is expect
    # two links with the endpoint node (Lemma 2 limit; Theorem 1 at m_t/m_l = 1e6): PR iff mu <= 1
    tol = 1e-6
    for arm, th in ((fl.damaren_arm(10.0, 0.1, 1e-9, 1, "linear"), (0.0, 1.0)),
                    (fl.damaren_arm(1e6), (0.2, np.pi / 2))):
        model = build_model(arm)
        assert abs(fl.mu_threshold(model, th, tol=tol) - 1) < 1e-5
        for mu in (0.0, 0.5, 0.96):
            assert fl.positive_real(fl.transfer_matrix(model, th, mu), tol=tol).ok
        for mu in (1.05, 1.5):
            pr = fl.positive_real(fl.transfer_matrix(model, th, mu), tol=tol)
            assert not pr.coefficient_ok and not pr.sweep_ok
    # Damaren's m_t/m_l = 10: collocated mu = 0 is PR; mu = 0.96 only approximately (J_alpha ~ 0.01)
    model = build_model(fl.damaren_arm(10.0))
    assert fl.positive_real(fl.transfer_matrix(model, (0.2, np.pi / 2), 0.0)).ok
    pr = fl.positive_real(fl.transfer_matrix(model, (0.2, np.pi / 2), 0.96))
    assert not pr.ok and -1e-4 < pr.coefficient_margin.min() < 0
    assert 0.95 < fl.mu_threshold(model, (0.2, np.pi / 2), tol=1e-4) < 1.0


# --------------------------------------------------------------------------------------------
# Bascetta Table 2
# --------------------------------------------------------------------------------------------
PAPER_COMPLETE = np.array([6.77, 32.44, 114.87, 176.40])
PAPER_APPROX = np.array([10.77, 44.87, 116.96, 240.71])


def _no_stator(spec: ArmSpec, inertia: bool = True) -> ArmSpec:
    def motor(m):
        return replace(m, stator_mass=0.0, stator_inertia=0.0 if inertia else m.stator_inertia)
    return replace(spec, links=tuple(replace(l, motor=motor(l.motor)) for l in spec.links))


def test_bascetta_table2_readings():
    spec = load_example("bascetta_prototype")
    rows = {}
    for th2 in (0.0, 90.0):
        th = (0.0, np.radians(th2))
        rows["complete", th2] = fl.modes(build_model(spec), th).frequencies_hz[:4]
        rows["approx, stators kept", th2] = fl.modes(build_model(spec, motor_model="approximate"),
                                                      th).frequencies_hz[:4]
        rows["approx, no stator mass", th2] = fl.modes(build_model(_no_stator(spec, False), motor_model="approximate"),
                                                        th).frequencies_hz[:4]
        rows["approx, no stator", th2] = fl.modes(build_model(_no_stator(spec), motor_model="approximate"),
                                                   th).frequencies_hz[:4]
    print("paper complete", PAPER_COMPLETE, "paper approx", PAPER_APPROX)
    for (name, th2), f in rows.items():
        print(f"theta2 = {th2:4.0f} deg  {name:24s} {np.round(f, 2)}")
    np.testing.assert_allclose(rows["complete", 0.0], [6.2686, 30.5505, 111.6652, 193.4328], rtol=1e-4)
    # keeping the stator masses, the approximate model cannot differ by the paper's 59 %
    for th2 in (0.0, 90.0):
        assert np.abs(rows["approx, stators kept", th2] / rows["complete", th2] - 1).max() < 0.01
        ratio = rows["approx, no stator", th2][0] / rows["complete", th2][0]
        assert 1.3 < ratio < 1.7                               # paper: 10.77 / 6.77 = 1.59
    # theta2 = 90 deg, stators dropped: mode 3 within 0.1 % of the paper's 116.96 Hz
    assert abs(rows["approx, no stator", 90.0][2] / PAPER_APPROX[2] - 1) < 1e-3


# --------------------------------------------------------------------------------------------
# Export, plots, errors
# --------------------------------------------------------------------------------------------
def test_export_npz_mat_and_control(tmp_path):
    m = build_model(load_example("bascetta_prototype"))
    lin = fl.linearize(m, (0.1, 0.5), outputs=("theta", "ee", "root_strain"))
    assert lin.output_names[-2:] == ("strain1", "strain2")
    p = tmp_path / "lin.npz"
    fl.save_npz(lin, p)
    back = fl.load_npz(p)
    for k in ("A", "B", "C", "D", "M", "K", "q_bar"):
        np.testing.assert_array_equal(getattr(back, k), getattr(lin, k))
    assert back.state_names == lin.state_names and back.output_names == lin.output_names
    pm = tmp_path / "lin.mat"
    lin.save_mat(pm)
    mat = scipy.io.loadmat(pm)
    np.testing.assert_allclose(mat["A"], lin.A)
    assert [str(c[0][0]) for c in mat["output_names"]] == list(lin.output_names)
    assert sorted(os.listdir(tmp_path)) == ["lin.mat", "lin.npz"]          # no temporary files left
    with pytest.raises(OptionError):
        fl.save_npz(lin, tmp_path / "lin.txt")
    try:
        import control  # noqa: F401
    except ImportError:
        with pytest.raises(fl.MissingDependencyError, match="python-control is not installed"):
            lin.to_control()
        assert issubclass(fl.MissingDependencyError, FlexarmError)
    else:
        sys_ = lin.to_control()
        np.testing.assert_allclose(sys_.A, lin.A)


def test_plots(tmp_path):
    m = build_model(load_example("damaren1998"))
    r = fl.modes(m, (0.0, np.pi / 2))
    fl.plot_mode_shapes(r, tmp_path / "modes.png")
    fl.plot_bode(fl.bode(fl.transfer_matrix(m, (0.0, np.pi / 2), 0.96), points=200), tmp_path / "bode.png")
    assert sorted(os.listdir(tmp_path)) == ["bode.png", "modes.png"]
    assert (tmp_path / "modes.png").stat().st_size > 1000
    with pytest.raises(OptionError):
        fl.plot_mode_shapes(r, tmp_path / "modes.txt")


def test_bad_input():
    m = build_model(load_example("damaren1998"))
    with pytest.raises(OptionError):
        fl.modes(m, (0, 1), joints="pinned")
    with pytest.raises(OptionError):
        fl.linearize(m, (0, 1), equilibrium="sag")
    with pytest.raises(OptionError):
        fl.linearize(m, (0, 1), outputs=("speed",))
    with pytest.raises(ModelError):
        fl.linearize(m, (0, 1, 2))
    with pytest.raises(ModelError):
        fl.modes(m, (0, np.nan))
    with pytest.raises(ModelError, match="root strain"):
        fl.linearize(m, (0, 1), outputs=("root_strain",))          # no section
    with pytest.raises(ModelError, match="J_theta"):
        fl.transfer_matrix(m, (0.0, 0.0))                          # extended: J_theta singular
    with pytest.raises(OptionError):
        fl.jalpha_sweep(fl.damaren_arm(), "stiffness", [1.0])


def test_default_basis_agrees_with_finite_elements():
    """An arm file without mode_kind gets the 'clamped-tip' basis: Damaren Table 1 with 4 modes
    per link, first three unconstrained frequencies against the FE frame (24 elements per link;
    48 elements move them by < 3e-8, so the FE side is converged). Measured: 1.9e-5 for the
    default, 2.7 % / 2.7 % / 13.5 % for clamped-free; 1e-4 (0.01 %) is the bound asked of the
    default, and 2 % the gap that shows the check would catch the old default."""
    theta = (0.3, np.pi / 2)
    text = "\n".join(line for line in dump_arm(load_example("damaren1998")).splitlines()
                     if not line.startswith("mode_kind")).replace("modes = 2", "modes = 4")
    spec = loads_arm(text)
    assert [(l.mode_kind, l.modes) for l in spec.links] == [("clamped-tip", 4)] * 2
    fe = arm_frequencies_hz(fe_links(spec), theta, "free", elements=24)[:3]
    default = fl.modes(build_model(spec), theta).frequencies_hz[:3]
    np.testing.assert_allclose(default, fe, rtol=1e-4)
    free = fl.modes(build_model(with_modes(spec, 4, "clamped-free")), theta).frequencies_hz[:3]
    assert np.all(free / fe - 1 > 0.02)
