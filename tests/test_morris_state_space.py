"""Morris & Madani eq. 43-55 (per-link state space), the correction of a curve, double impulses."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexarm.link.beam import clamped_free_roots
from flexarm.control import Shaper, residual_vibration
from flexarm.arm.examples import example_path
from flexarm.arm.spec import load_arm
from flexarm.link.statics import corrected_deflection
from flexarm.studies.morris import (correct_curve, corrected_tip_history, double_impulse_sets,
                                    link_state_space)

SPEC = load_arm(example_path("morris_madani"))
L, EI, RHO = 0.976, 11.5, 0.4 / 0.976


def test_normalised_masses_and_stiffnesses_by_beam_theory():
    s1 = link_state_space(SPEC, 1)
    # with (1/l) int phi^2 = 1: rho int phi^2 = rho l; the tip term adds m_l phi(l)^2 = 4 m_l for
    # cantilever modes (|phi(l)| = 2 under this normalisation): eq. 47 = 0.4 + 0.8 * 4 = 3.6 kg
    np.testing.assert_allclose(s1.mass, 0.4 + 0.8 * 4.0, rtol=1e-10)
    # eq. 48 = EI beta^4 l for the cantilever (k = omega^2 m with the bare link's frequencies)
    beta = clamped_free_roots(3) / L
    np.testing.assert_allclose(s1.stiffness, EI * beta**4 * L, rtol=1e-10)
    # Rayleigh check of mode 1 against the classical tip-mass cantilever (Blevins):
    # omega^2 ~ 3 EI / (l^3 (m_l + 0.2357 m)) (itself within 0.5 % of the exact tip-mass root for
    # m_l/m = 2); the bare cantilever shape used as the trial function is a Rayleigh upper bound,
    # measured 1.2 % above: 2 % tolerance
    blevins = math.sqrt(3 * EI / (L**3 * (0.8 + 0.2357 * 0.4)))
    assert s1.omega[0] == pytest.approx(blevins, rel=0.02)
    assert s1.omega[0] >= blevins * 0.999


def test_static_offset_is_eq_40_at_the_tip():
    # eq. 40 / 51 at x = l: u = -(l^3 g / 2 EI)(m1/4 + 2 m_l/3), by hand
    for link, ml in ((1, 0.8), (2, 0.2)):
        s = link_state_space(SPEC, link)
        hand = -(L**3 * 9.81 / (2 * EI)) * (0.4 / 4 + 2 * ml / 3)
        assert s.static_offset([L])[0][0] == pytest.approx(hand, rel=1e-12)


def test_forcing_makes_the_modes_follow_a_rigid_rotation():
    # b_i = -int (rho + m_l delta) x phi_i / (m_i J): a torque step tau gives the static modal
    # deflection q_i = b_i tau / omega_i^2; the same from the inertial load of a rigid rotation
    # theta'' = tau / J integrated independently (quasi-static beam under -rho x theta'')
    s = link_state_space(SPEC, 2)
    tau = 1.0
    acc = tau / s.inertia
    x = np.linspace(0, L, 4001)
    phi = s.basis.shapes(x)
    load = np.trapezoid(RHO * x * phi, x, axis=1) + s.tip_mass * L * phi[:, -1]
    q_static = -load * acc / s.stiffness
    np.testing.assert_allclose(s.forcing * tau / s.omega**2, q_static, rtol=1e-6)


def test_impulse_response_against_numerical_integration_of_eq_45():
    s = link_state_space(SPEC, 1, damping_ratio=0.02)
    t = np.linspace(0, 2, 201)
    x0 = np.zeros(6)
    x0[1::2] = s.forcing * 0.5       # impulse 0.5 N m s
    sol = solve_ivp(lambda _, x: s.A @ x, (0, 2), x0, t_eval=t, rtol=1e-11, atol=1e-14)
    np.testing.assert_allclose(s.impulse_response(t, 0.5), sol.y.T, atol=1e-9)
    # and lsim (forced_response) with a short rectangular pulse of the same impulse
    dt = 1e-4
    tt = np.arange(0, 1.0 + dt / 2, dt)
    pulse = np.where(tt < 2e-3, 1.0, 0.0)
    pulse *= 0.5 / np.trapezoid(pulse, tt)       # lsim holds linearly between samples
    centre = np.trapezoid(pulse * tt, tt) / 0.5
    forced = s.forced_response(tt, pulse)
    late = tt > 0.2
    ref = s.impulse_response(tt - centre, 0.5)
    assert np.abs(forced[late, 0] - ref[late, 0]).max() < 2e-3 * np.abs(ref[late, 0]).max()


def test_correct_curve_matches_the_statics_module_and_n1_by_hand():
    # the eq. 5-8 walk on the eq. 3 curve: flexarm.statics.corrected_deflection is a second
    # implementation; n = 1 by hand: L = hypot(l, w(l)), x_e = l^2 / L
    s = link_state_space(SPEC, 1)
    states = np.zeros((1, 6))
    for n in (1, 6):
        mine = corrected_tip_history(s, states, n)
        ref = corrected_deflection(L, EI, q=RHO * 9.81, P=0.8 * 9.81, sections=n)
        np.testing.assert_allclose(mine.nodes[:, 0], ref.nodes, rtol=1e-12, atol=1e-14)
        assert mine.tip_angle[0] == pytest.approx(ref.tip_angle, rel=1e-12)
    w_tip = s.static_offset([L])[0][0]
    one = corrected_tip_history(s, states, 1)
    assert one.tip[0, 0] == pytest.approx(L**2 / math.hypot(L, w_tip), rel=1e-14)


def test_correct_curve_keeps_a_straight_chord_length():
    # a straight line w = k x has exact chords: every section keeps length h, tip at l/sqrt(1+k^2)
    k = 0.7
    c = correct_curve(lambda x: (k * x, np.full_like(x, k)), 2.0, 5, 3)
    np.testing.assert_allclose(np.hypot(*c.tip.T), 2.0, rtol=1e-14)
    with pytest.raises(Exception, match="sections"):
        correct_curve(lambda x: (x, x), 1.0, 0, 1)


def test_correction_reduces_the_impulse_response_fig_4():
    # Fig. 4: the corrected tip deflection is smaller in magnitude than the uncorrected one
    s = link_state_space(SPEC, 1, damping_ratio=0.01)
    t = np.linspace(0, 3, 601)
    states = s.impulse_response(t, 1.0)
    corrected = corrected_tip_history(s, states, 6).tip[:, 1]
    raw = s.tip_deflection(states)
    assert np.all(np.abs(corrected) <= np.abs(raw) + 1e-12)
    assert np.abs(corrected).max() < 0.9 * np.abs(raw).max()


def test_double_impulse_residual_and_cancelling_delay():
    s1 = link_state_space(SPEC, 1, damping_ratio=0.01)
    sets = double_impulse_sets(s1, impulse=0.01)
    f, z = s1.omega[0] / (2 * math.pi), s1.damping_ratios[0]
    # the mode-1 residual against the two-impulse shaper formula (flexarm.control)
    theory = [residual_vibration(Shaper([0.0, d], [0.5, 0.5]), f, z) for d in sets.delays]
    np.testing.assert_allclose(sets.residual, theory, rtol=1e-9)
    assert sets.best == 5
    # half the damped period, to the shift damping gives an equal pair (< 1 % at zeta = 0.01)
    assert sets.cancelling_delay == pytest.approx(sets.period / 2, rel=0.01)
    # undamped: exactly Td / 2
    s0 = link_state_space(SPEC, 1, damping_ratio=0.0)
    assert double_impulse_sets(s0).cancelling_delay == pytest.approx(math.pi / s0.omega[0], rel=1e-7)


def test_link2_under_link1s_torque_sets_cancels_at_sets_3_and_9():
    # Fig. 7: link 1's delays (Td1/10 steps) on link 2 (Td2/Td1 = 0.577): half and three-halves of
    # link 2's period fall at sets 2.9 and 8.7, the paper's choice #9 is the second window
    s1 = link_state_space(SPEC, 1, damping_ratio=0.01)
    s2 = link_state_space(SPEC, 2, damping_ratio=0.01)
    step = double_impulse_sets(s1).period / 10
    sets = double_impulse_sets(s2, spacing=step)
    minima = [k + 1 for k in range(1, 10) if sets.residual[k] < min(sets.residual[k - 1], sets.residual[k + 1])]
    assert minima == [3, 9]
    assert sets.period / (10 * step) == pytest.approx(0.577, abs=0.002)


def test_engine_double_impulse_cancels_at_the_free_joint_half_period():
    # the moved example logic (flexarm.studies.double_impulse) on the nonlinear engine: undamped,
    # equal impulses half a free-joint period apart leave < 2 % of mode 1 (the higher modes and
    # the small nonlinearity take the rest)
    from flexarm.linear import modes
    from flexarm.engine.model import build_model
    from flexarm.studies.double_impulse import double_impulse, morris_link

    model = build_model(morris_link(0.0, modes=2, which=2))
    res = modes(model, [0.0], joints="free", n_points=2)
    mode = (res.vectors[:, 0], float(res.omega[0]), 0.0)
    period = 2 * math.pi / float(res.omega[0])
    _, _, _, single = double_impulse(model, 0.0, 0.005, 0.2 * period, mode, dt=2e-3)
    _, _, _, pair = double_impulse(model, period / 2, 0.005, 0.2 * period, mode, dt=2e-3)
    assert pair / single < 0.02
