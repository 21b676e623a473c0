"""Tests of flexarm.link.vibration: natural frequencies (Morris & Madani eq. 16), free response by modal
projection (eq. 17-22), shear factors (eq. 23-24), eq. 29 and the exact Timoshenko cantilever.

Independent references: REFERENCES.md, the static tip-load deflection, energy balance, a
Timoshenko finite-element beam (linear elements, one-point shear, consistent mass, Richardson
extrapolated) and the first-order Rayleigh correction computed here by quadrature.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from flexarm.link.beam import clamped_free_roots, gauss_points, make_basis, modal_integrals
from flexarm.errors import ModelError
from flexarm.arm.spec import Section
from flexarm.link.vibration import (
    free_response,
    modal_initial_conditions,
    morris_numerical_factor,
    natural_frequencies,
    section_area_and_moment,
    shear_coefficient,
    shear_corrected_frequencies,
    timoshenko_cantilever_frequencies,
)

L, EI, RHO = 0.8, 3.0, 0.6


def static_tip_load_shape(x, l=L):
    """Cantilever deflection under a tip force, scaled to w(l) = 1 cm."""
    s = np.asarray(x) / l
    return 0.01 * 0.5 * s**2 * (3.0 - s)


def bump_velocity(x, l=L):
    """A smooth velocity profile vanishing with its slope at the root."""
    s = np.asarray(x) / l
    return 0.2 * s**2 * np.sin(np.pi * s)


# ---------------------------------------------------------------------------------------------
# Natural frequencies
# ---------------------------------------------------------------------------------------------
def test_natural_frequencies_follow_eq_16():
    omega = natural_frequencies(5, L, EI, RHO)
    b = np.array([1.87510407, 4.69409113, 7.85475744, 10.99554073, 14.13716839])
    np.testing.assert_allclose(omega, b**2 * np.sqrt(EI / (RHO * L**4)), rtol=1e-8)


def test_tip_mass_lowers_every_frequency():
    bare = natural_frequencies(4, L, EI, RHO)
    last = bare
    for m_t in (0.05, 0.2, 1.0):
        loaded = natural_frequencies(4, L, EI, RHO, tip_mass=m_t, tip_inertia=0.01 * m_t)
        assert np.all(loaded < last)
        last = loaded
    mu = 0.5                                                  # REFERENCES.md table
    loaded = natural_frequencies(3, L, EI, RHO, tip_mass=mu * RHO * L)
    np.testing.assert_allclose(loaded, np.array([1.41996, 4.11113, 7.19034]) ** 2
                               * np.sqrt(EI / (RHO * L**4)), rtol=1e-5)


# ---------------------------------------------------------------------------------------------
# Free response
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("n_modes, w_tol, v_tol, slope_tol", [(5, 4e-4, 0.1, 6e-3),
                                                              (10, 5e-5, 0.025, 1.5e-3),
                                                              (20, 6e-6, 0.006, 4e-4)])
def test_free_response_reproduces_initial_conditions(n_modes, w_tol, v_tol, slope_tol):
    # measured (max error / max value, 801 points): deflection 3.2e-4, 4.1e-5, 5.1e-6 for 5, 10,
    # 20 modes (rate n^-3: the static shape has w'''(l) != 0); velocity 8.4e-2, 2.1e-2, 5.1e-3
    # (rate n^-2: the bump has v''(l) != 0, so it violates the free-end condition); slope 5.1e-3,
    # 1.3e-3, 3.2e-4 (rate n^-2)
    x = np.linspace(0, L, 801)
    r = free_response(static_tip_load_shape, bump_velocity, x, [0.0], length=L, EI=EI,
                      mass_per_length=RHO, n_modes=n_modes)
    w_err = np.abs(r.deflection[0] - static_tip_load_shape(x)).max() / 0.01
    v_err = np.abs(r.velocity[0] - bump_velocity(x)).max() / np.abs(bump_velocity(x)).max()
    assert w_err < w_tol and v_err < v_tol
    slope = 0.01 * 1.5 * (2 * x / L - (x / L) ** 2) / L
    assert np.abs(r.slope[0] - slope).max() / np.abs(slope).max() < slope_tol


def test_projection_error_falls_as_n_cubed():
    x = np.linspace(0, L, 801)
    errors = [np.abs(free_response(static_tip_load_shape, None, x, [0.0], length=L, EI=EI,
                                   mass_per_length=RHO, n_modes=n).deflection[0]
                     - static_tip_load_shape(x)).max() for n in (10, 20, 40)]
    np.testing.assert_allclose(np.log2(errors[0] / errors[1]), 3.0, atol=0.1)
    np.testing.assert_allclose(np.log2(errors[1] / errors[2]), 3.0, atol=0.1)


def test_projection_onto_modes_is_exact_for_a_mode_and_for_sampled_profiles():
    basis = make_basis("clamped-tip", 6, L, 0.4, 0.02)
    m_t, J_t = 0.4 * RHO * L, 0.02 * RHO * L**3
    mode3 = lambda x: 0.003 * basis.shapes(x)[2]  # noqa: E731
    q0, qdot0 = modal_initial_conditions(basis, RHO, mode3, None, m_t, J_t)
    np.testing.assert_allclose(q0, 0.003 * np.eye(6)[2], atol=1e-12)
    np.testing.assert_allclose(qdot0, 0.0)
    xs = np.linspace(0, L, 401)
    x = np.linspace(0, L, 9)
    from_callable = free_response(static_tip_load_shape, bump_velocity, x, [0.0, 0.01], length=L,
                                  EI=EI, mass_per_length=RHO, n_modes=8)
    from_samples = free_response(static_tip_load_shape(xs), bump_velocity(xs), x, [0.0, 0.01],
                                 length=L, EI=EI, mass_per_length=RHO, n_modes=8, x_samples=xs)
    np.testing.assert_allclose(from_samples.q0, from_callable.q0, atol=1e-11)
    np.testing.assert_allclose(from_samples.qdot0, from_callable.qdot0, atol=1e-9)


def test_free_response_with_tip_body_reproduces_initial_shape():
    x = np.linspace(0, L, 41)
    r = free_response(static_tip_load_shape, None, x, [0.0], length=L, EI=EI, mass_per_length=RHO,
                      n_modes=20, tip_mass=0.3, tip_inertia=0.004)
    assert r.basis.kind == "clamped-tip"
    assert np.abs(r.deflection[0] - static_tip_load_shape(x)).max() < 2e-6 * 0.01


def modal_energy(r, mass):
    """Total energy 1/2 qdot^T M qdot + 1/2 omega^2 q^T M q for each time (exact modes)."""
    m = np.diag(mass)
    return 0.5 * (r.qdot**2 @ m + (r.omega**2 * r.q**2) @ m)


def test_undamped_energy_is_conserved_and_field_energy_matches():
    t = np.linspace(0, 0.5, 41)
    r = free_response(static_tip_load_shape, bump_velocity, [L], t, length=L, EI=EI,
                      mass_per_length=RHO, n_modes=8)
    mi = modal_integrals(r.basis, RHO, EI)
    energy = modal_energy(r, mi.Mee)
    assert np.ptp(energy) < 1e-13 * energy[0]
    # energy from the fields: int rho v^2 / 2 + int EI w''^2 / 2, by quadrature at Gauss points
    x, w = gauss_points(L, 80)
    phi, ddphi = r.basis.shapes(x), r.basis.shapes(x, 2)
    field = 0.5 * RHO * (r.qdot @ phi) ** 2 @ w + 0.5 * EI * (r.q @ ddphi) ** 2 @ w
    np.testing.assert_allclose(field, energy, rtol=1e-12)


def test_damped_energy_decays_as_modal_damping_predicts():
    zeta = np.array([0.01, 0.02, 0.05, 0.03, 0.1])
    m = RHO * L
    t = np.linspace(0, 0.5, 51)
    delta = 1e-6

    def run(times):
        return free_response(static_tip_load_shape, bump_velocity, [L], times, length=L, EI=EI,
                             mass_per_length=RHO, n_modes=5, zeta=zeta)

    r = run(t)
    energy = modal_energy(r, m * np.eye(5))
    power = -(2 * zeta * r.omega * m * r.qdot**2).sum(axis=1)      # -qdot^T D qdot
    dE = (modal_energy(run(t + delta), m * np.eye(5))
          - modal_energy(run(t - delta), m * np.eye(5))) / (2 * delta)
    assert np.abs(dE - power).max() < 1e-5 * np.abs(power).max()
    dense = modal_energy(run(np.linspace(0, 0.5, 2001)), m * np.eye(5))
    assert np.all(np.diff(dense) <= 1e-15 * dense[0])
    assert energy[-1] < energy[0]
    # one mode: after one damped period the energy has decayed by exactly exp(-2 zeta w T_d)
    basis = make_basis("clamped-free", 5, L)
    mode1 = lambda x: 0.01 * basis.shapes(x)[0]  # noqa: E731
    w1 = natural_frequencies(1, L, EI, RHO)[0]
    Td = 2 * np.pi / (w1 * np.sqrt(1 - 0.05**2))
    r1 = free_response(mode1, None, [L], [0.1, 0.1 + Td], length=L, EI=EI, mass_per_length=RHO,
                       n_modes=5, zeta=0.05)
    e1 = modal_energy(r1, m * np.eye(5))
    assert e1[1] / e1[0] == pytest.approx(np.exp(-2 * 0.05 * w1 * Td), rel=1e-10)


def test_velocity_is_the_time_derivative_of_deflection():
    t = np.array([0.1 - 1e-6, 0.1, 0.1 + 1e-6])
    x = np.linspace(0, L, 7)
    r = free_response(static_tip_load_shape, bump_velocity, x, t, length=L, EI=EI, mass_per_length=RHO,
                      n_modes=6, zeta=0.04)
    fd = (r.deflection[2] - r.deflection[0]) / 2e-6
    np.testing.assert_allclose(r.velocity[1], fd, atol=1e-7 * np.abs(r.velocity[1]).max())


def test_bad_damping_ratio_raises():
    with pytest.raises(ModelError):
        free_response(static_tip_load_shape, None, [L], [0.0], length=L, EI=EI, mass_per_length=RHO,
                      zeta=1.0)


# ---------------------------------------------------------------------------------------------
# Sections and shear factors
# ---------------------------------------------------------------------------------------------
def numerical_factor_polar(R, r):
    """A Q / (I d) at the neutral axis of a tube (r = 0: disc), integrating in polar coordinates."""
    def over_half(f):
        return scipy.integrate.dblquad(lambda rad, th: f(rad, th) * rad, 0, np.pi, r, R,
                                       epsabs=1e-16, epsrel=1e-12)[0]
    A = 2 * over_half(lambda rad, th: 1.0)
    Q = over_half(lambda rad, th: rad * np.sin(th))
    I = 2 * over_half(lambda rad, th: (rad * np.sin(th)) ** 2)
    return A * Q / (I * 2 * (R - r))


def test_morris_numerical_factor_matches_its_definition():
    R, r = 0.02, 0.015
    assert morris_numerical_factor(Section("rectangle", 0.01, 0.03)) == 1.5
    b, h = 0.01, 0.03                                         # A Q / (I d) by hand: 3/2
    assert (b * h) * (b * h / 2 * h / 4) / (b * h**3 / 12 * b) == pytest.approx(1.5, rel=1e-14)
    assert morris_numerical_factor(Section("circle", diameter=2 * R)) == pytest.approx(
        numerical_factor_polar(R, 0.0), rel=1e-10)
    assert morris_numerical_factor(Section("tube", diameter=2 * R, inner_diameter=2 * r)) == pytest.approx(
        numerical_factor_polar(R, r), rel=1e-10)
    thin = Section("tube", diameter=1.0, inner_diameter=0.999)
    assert morris_numerical_factor(thin) == pytest.approx(2.0, abs=1e-3)


def test_shear_coefficients():
    rect, circ = Section("rectangle", 0.01, 0.03), Section("circle", diameter=0.02)
    assert shear_coefficient(rect, poisson=0.0) == pytest.approx(5 / 6)
    assert shear_coefficient(rect, poisson=0.3) == pytest.approx(13 / 15.3)
    assert shear_coefficient(circ, poisson=0.3) == pytest.approx(7.8 / 8.8)
    assert shear_coefficient(Section("tube", diameter=0.02, inner_diameter=1e-9)) == pytest.approx(
        shear_coefficient(circ))
    assert shear_coefficient(Section("tube", diameter=1.0, inner_diameter=0.9999)) == pytest.approx(
        0.5306, abs=1e-3)
    assert shear_coefficient(rect, method="morris") == pytest.approx(2 / 3)
    A, I = section_area_and_moment(rect)
    assert (A, I) == pytest.approx((3e-4, 0.01 * 0.03**3 / 12))
    A, I = section_area_and_moment(Section("tube", diameter=0.02, inner_diameter=0.01))
    assert (A, I) == pytest.approx((np.pi * 3e-4 / 4, np.pi * (0.02**4 - 0.01**4) / 64))


# ---------------------------------------------------------------------------------------------
# Timoshenko cantilever
# ---------------------------------------------------------------------------------------------
E_OVER_KAPPA_G = 2 * 1.3 / (13 / 15.3)        # steel-like rectangle: nu = 0.3, Cowper kappa


def slender_parameters(h_over_l):
    """(r^2, s^2) = (I / (A l^2), EI / (kappa A G l^2)) of a rectangular section."""
    r2 = h_over_l**2 / 12
    return r2, r2 * E_OVER_KAPPA_G


def timoshenko_ratio(n, r2, s2, rotary=True):
    """omega_Timoshenko / omega_Euler-Bernoulli for l = EI = rho = 1."""
    omega = timoshenko_cantilever_frequencies(n, 1.0, 1.0, 1.0, 1.0 / s2, r2 if rotary else 0.0)
    return omega / clamped_free_roots(n) ** 2


def rayleigh_coefficients(n):
    """c_j = l^2 int phi'^2 / int phi^2 (= l^2 int phi'''^2 / int phi''^2 for cantilever modes)."""
    basis = make_basis("clamped-free", n, 1.0)
    x, w = gauss_points(1.0, 100)
    p0, p1, p2, p3 = (basis.shapes(x, k) for k in range(4))
    c_rot, c_shear = (p1**2 @ w) / (p0**2 @ w), (p3**2 @ w) / (p2**2 @ w)
    np.testing.assert_allclose(c_rot, c_shear, rtol=1e-12)
    return c_rot


def test_timoshenko_tends_to_euler_bernoulli_at_first_order_rate():
    c = rayleigh_coefficients(4)
    previous = None
    for h in (0.04, 0.02, 0.01, 0.005):
        r2, s2 = slender_parameters(h)
        ratio = timoshenko_ratio(4, r2, s2)
        first_order = 0.5 * c * (r2 + s2)                     # 1 - ratio to first order
        relative = (1 - ratio) / first_order - 1              # O(h^2)
        assert np.all(ratio < 1)
        if previous is not None:
            np.testing.assert_allclose(relative / previous, 0.25, atol=0.02)
        previous = relative
    assert np.abs(previous).max() < 2e-3
    assert np.abs(1 - ratio).max() < 2e-3


def test_timoshenko_exact_limit_without_shear_or_rotary_inertia():
    omega = timoshenko_cantilever_frequencies(8, L, EI, RHO, np.inf, 0.0)
    np.testing.assert_allclose(omega, natural_frequencies(8, L, EI, RHO), rtol=1e-13)


def fe_timoshenko_omega(n_elements, r2, s2, n):
    """Timoshenko cantilever by linear elements (one-point shear, consistent mass); l = EI = rho = 1."""
    h = 1.0 / n_elements
    k_bend = np.array([[0, 0, 0, 0], [0, 1, 0, -1], [0, 0, 0, 0], [0, -1, 0, 1.0]]) / h
    b_shear = np.array([-1 / h, -0.5, 1 / h, -0.5])
    k_elem = k_bend + h / s2 * np.outer(b_shear, b_shear)
    m_elem = np.zeros((4, 4))
    m_elem[np.ix_([0, 2], [0, 2])] = h / 6 * np.array([[2, 1], [1, 2.0]])
    m_elem[np.ix_([1, 3], [1, 3])] = r2 * h / 6 * np.array([[2, 1], [1, 2.0]])
    size = 2 * (n_elements + 1)
    K, M = np.zeros((size, size)), np.zeros((size, size))
    for e in range(n_elements):
        d = slice(2 * e, 2 * e + 4)
        K[d, d] += k_elem
        M[d, d] += m_elem
    inverse = scipy.linalg.eigh(M[2:, 2:], K[2:, 2:], eigvals_only=True,
                                subset_by_index=[size - 2 - n, size - 3])
    return 1 / np.sqrt(inverse[::-1])


@pytest.mark.parametrize("h_over_l", [0.1, 0.3, 0.6])
def test_stubby_timoshenko_frequencies_match_finite_elements_and_are_lower(h_over_l):
    r2, s2 = slender_parameters(h_over_l)
    exact = timoshenko_cantilever_frequencies(4, 1.0, 1.0, 1.0, 1.0 / s2, r2)
    coarse, fine = fe_timoshenko_omega(120, r2, s2, 4), fe_timoshenko_omega(240, r2, s2, 4)
    np.testing.assert_allclose(exact, (4 * fine - coarse) / 3, rtol=1e-6)   # Richardson, O(h^2)
    assert np.all(exact < clamped_free_roots(4) ** 2)


def test_timoshenko_ratio_falls_with_stubbiness():
    ratios = np.array([timoshenko_ratio(3, *slender_parameters(h)) for h in (0.02, 0.1, 0.3, 0.6)])
    assert np.all(np.diff(ratios, axis=0) < 0)
    assert ratios[-1, 0] < 0.9


def test_eq_29_against_exact_timoshenko():
    c = rayleigh_coefficients(3)
    b = clamped_free_roots(3)
    omega_eb = b**2
    for h in (0.01, 0.03, 0.06):
        r2, s2 = slender_parameters(h)
        eq29 = shear_corrected_frequencies(omega_eb, b, 1.0, 1.0 / s2)
        # shear only: eq. 29 differs from the exact value at first order by s^2 (c - b^2) / 2
        exact_shear = omega_eb * timoshenko_ratio(3, 0.0, s2, rotary=False)
        predicted = 0.5 * s2 * (c - b**2)
        second_order = (c * s2) ** 2
        assert np.all(np.abs((eq29 - exact_shear) / omega_eb - predicted) < second_order)
        # with rotary inertia the first-order gap is (c (r^2 + s^2) - b^2 s^2) / 2
        exact = omega_eb * timoshenko_ratio(3, r2, s2)
        predicted = 0.5 * (c * (r2 + s2) - b**2 * s2)
        second_order = (c * (r2 + s2)) ** 2
        assert np.all(np.abs((eq29 - exact) / omega_eb - predicted) < second_order)
        assert np.all(eq29 > exact)                           # eq. 29 overestimates the frequency
