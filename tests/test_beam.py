"""Tests of flexarm.link.beam: roots, mode shapes, boundary conditions, orthogonality, modal integrals.

Independent references used here: REFERENCES.md tables, the textbook cantilever formula (for low
modes, where it is still accurate), a Hermite-cubic finite-element beam with a tip body,
finite differences, scipy.integrate.quad, and closed forms (P, H, Kee of the cantilever;
Damaren 1998's ratios for mode 1; Lemma 2 for the linear shape).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import quad

from flexarm.link.beam import (
    ModalBasis,
    clamped_free_roots,
    make_basis,
    modal_integrals,
    pinned_free_roots,
    tip_body_frequency_function,
    tip_body_roots,
)
from flexarm.errors import ModelError

KINDS_WITH_MODES = ("clamped-free", "clamped-tip", "pinned-free")
TIP = dict(tip_mass_ratio=0.7, tip_inertia_ratio=0.05)


def full_mass(basis: ModalBasis, rho: float, integrals) -> np.ndarray:
    """The mass operator the modes are orthogonal in: link plus (for 'clamped-tip') tip body."""
    l = basis.length
    m_t, J_t = basis.tip_mass_ratio * rho * l, basis.tip_inertia_ratio * rho * l**3
    return (integrals.Mee + m_t * np.outer(integrals.phi_tip, integrals.phi_tip)
            + J_t * np.outer(integrals.dphi_tip, integrals.dphi_tip))


def off_diagonal(a: np.ndarray) -> float:
    """Largest off-diagonal entry of a, relative to its diagonal."""
    d = np.sqrt(np.abs(np.diag(a)))
    return float(np.abs(a / np.outer(d, d) - np.eye(len(d))).max())


# ---------------------------------------------------------------------------------------------
# Roots and frequencies
# ---------------------------------------------------------------------------------------------
def test_clamped_free_roots_match_references():
    expected = [1.87510407, 4.69409113, 7.85475744, 10.99554073, 14.13716839]
    np.testing.assert_allclose(clamped_free_roots(5), expected, atol=6e-9)


def test_clamped_free_roots_are_converged_to_1e_10():
    b = clamped_free_roots(40)
    f = np.exp(-b) + 0.5 * np.cos(b) * (1 + np.exp(-2 * b))       # e^{-b} (1 + cos b cosh b)
    df = -np.exp(-b) - 0.5 * np.sin(b) * (1 + np.exp(-2 * b)) - np.cos(b) * np.exp(-2 * b)
    assert np.abs(f / df).max() < 1e-13                             # Newton step
    j = np.arange(1, 41)
    np.testing.assert_allclose(b[10:], (2 * j[10:] - 1) * np.pi / 2, atol=1e-10)
    assert clamped_free_roots(0).shape == (0,)


def test_pinned_free_roots():
    b = pinned_free_roots(30)
    np.testing.assert_allclose(np.tan(b[:3]), np.tanh(b[:3]), atol=1e-12)
    np.testing.assert_allclose(b[:2], [3.9266023120, 7.0685827694], atol=1e-9)
    np.testing.assert_allclose(b[10:], (np.arange(11, 31) + 0.25) * np.pi, atol=1e-10)


@pytest.mark.parametrize("mu, expected", [(0.1, [1.72274, 4.39952, 7.45106]),
                                          (0.5, [1.41996, 4.11113, 7.19034]),
                                          (1.0, [1.24792, 4.03114, 7.13413])])
def test_tip_mass_roots_match_references(mu, expected):
    np.testing.assert_allclose(tip_body_roots(3, mu, 0.0), expected, atol=6e-6)


def test_frequency_function_equals_classical_determinant():
    b = np.linspace(0.3, 9.0, 37)
    for mu, iota in ((0.0, 0.0), (0.4, 0.0), (0.0, 0.3), (1.5, 0.2)):
        c, s, ch, sh = np.cos(b), np.sin(b), np.cosh(b), np.sinh(b)
        classical = (1 + c * ch + mu * b * (c * sh - s * ch) - iota * b**3 * (c * sh + s * ch)
                     + mu * iota * b**4 * (1 - c * ch))
        np.testing.assert_allclose(tip_body_frequency_function(b, mu, iota), -np.exp(-b) * classical,
                                   rtol=1e-12, atol=1e-14)


def test_clamped_free_frequencies_equal_generalized_eigenvalues_20_modes():
    l, rho, EI = 0.8, 2.5, 40.0
    basis = make_basis("clamped-free", 20, l)
    mi = modal_integrals(basis, rho, EI)
    f_closed = basis.beta_l**2 / (2 * np.pi * l**2) * np.sqrt(EI / rho)
    f_eig = np.sqrt(scipy.linalg.eigh(mi.Kee, mi.Mee, eigvals_only=True)) / (2 * np.pi)
    np.testing.assert_allclose(f_eig, f_closed, rtol=1e-8)
    np.testing.assert_allclose(mi.Kee, np.diag(EI * basis.beta_l**4 / l**3), rtol=1e-12,
                               atol=1e-12 * EI * basis.beta_l[-1] ** 4 / l**3)


def test_tip_body_frequencies_equal_generalized_eigenvalues():
    l, rho, EI = 1.2, 3.0, 10.0
    basis = make_basis("clamped-tip", 12, l, **TIP)
    mi = modal_integrals(basis, rho, EI)
    omega = np.sqrt(scipy.linalg.eigh(mi.Kee, full_mass(basis, rho, mi), eigvals_only=True))
    np.testing.assert_allclose(omega, basis.beta**2 * np.sqrt(EI / rho), rtol=1e-10)


# ---------------------------------------------------------------------------------------------
# An independent finite-element beam (Hermite cubics, consistent mass, tip body on the last node)
# ---------------------------------------------------------------------------------------------
def fe_cantilever_beta_l(n_elements: int, mass_ratio: float, inertia_ratio: float, n: int):
    l, rho, EI = 1.0, 1.0, 1.0
    h = l / n_elements
    k = EI / h**3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                              [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    m = rho * h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                  [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
    size = 2 * (n_elements + 1)
    K, M = np.zeros((size, size)), np.zeros((size, size))
    for e in range(n_elements):
        dofs = slice(2 * e, 2 * e + 4)
        K[dofs, dofs] += k
        M[dofs, dofs] += m
    M[-2, -2] += mass_ratio * rho * l
    M[-1, -1] += inertia_ratio * rho * l**3
    # flexibility form M v = (1/omega^2) K v: the lowest modes are the dominant, accurate ones
    inverse = scipy.linalg.eigh(M[2:, 2:], K[2:, 2:], eigvals_only=True,
                                subset_by_index=[size - 2 - n, size - 3])
    return (rho / (EI * inverse[::-1])) ** 0.25 * l


@pytest.mark.parametrize("mu, iota", [(0.0, 0.0), (0.5, 0.0), (0.0, 0.1), (0.3, 0.02),
                                      (1.0, 0.5), (5.0, 0.1)])
def test_tip_body_roots_match_finite_elements(mu, iota):
    exact = tip_body_roots(4, mu, iota)
    fe = fe_cantilever_beta_l(120, mu, iota, 4)
    np.testing.assert_allclose(exact, fe, rtol=1e-6)


# ---------------------------------------------------------------------------------------------
# Mode shapes: stability, textbook agreement, derivatives, boundary conditions
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", KINDS_WITH_MODES)
def test_modes_are_mass_orthogonal_and_normalised(kind):
    rho = 1.7
    basis = make_basis(kind, 30, 0.9, **TIP)
    mi = modal_integrals(basis, rho, 2.0)
    np.testing.assert_allclose(np.diag(mi.Mee), rho * basis.length, rtol=1e-12)
    assert off_diagonal(full_mass(basis, rho, mi)) < 1e-10
    assert off_diagonal(mi.Kee) < 1e-10
    assert np.all(mi.phi_tip > 0)
    if kind != "clamped-tip":
        assert off_diagonal(mi.Mee) < 1e-10


def test_high_cantilever_modes_match_asymptotic_form():
    l = 1.0
    basis = make_basis("clamped-free", 40, l)
    x = np.linspace(0, l, 401)
    for j in range(20, 40):
        b = basis.beta_l[j]
        xi = b * x / l
        sign = (-1) ** j          # textbook W_j(l) = 2 (-1)^(j+1), j counted from 1
        asymptotic = sign * (np.exp(-xi) - np.cos(xi) + np.sin(xi) + (-1) ** j * np.exp(xi - b))
        np.testing.assert_allclose(basis.shapes(x)[j], asymptotic, atol=1e-10)
    np.testing.assert_allclose(basis.shapes([l])[:, 0], 2.0, rtol=1e-12)


def test_low_cantilever_modes_match_textbook_formula_and_its_derivatives():
    # the textbook form loses about e^b eps (3e-10 at mode 5) by cancellation: it is the reference
    # only for low modes
    l = 1.3
    basis = make_basis("clamped-free", 5, l)
    x = np.linspace(0, l, 57)
    for j, b in enumerate(basis.beta_l):
        beta, bx = b / l, b * x / l
        sigma = (np.sinh(b) - np.sin(b)) / (np.cosh(b) + np.cos(b))
        textbook = [np.cosh(bx) - np.cos(bx) - sigma * (np.sinh(bx) - np.sin(bx)),
                    np.sinh(bx) + np.sin(bx) - sigma * (np.cosh(bx) - np.cos(bx)),
                    np.cosh(bx) + np.cos(bx) - sigma * (np.sinh(bx) + np.sin(bx)),
                    np.sinh(bx) - np.sin(bx) - sigma * (np.cosh(bx) + np.cos(bx))]
        sign = np.sign(textbook[0][-1])
        for k in range(4):
            np.testing.assert_allclose(basis.shapes(x, k)[j], sign * beta**k * textbook[k],
                                       atol=5e-10 * beta**k)


@pytest.mark.parametrize("kind", KINDS_WITH_MODES)
def test_derivatives_match_finite_differences(kind):
    l = 0.7
    basis = make_basis(kind, 12, l, **TIP)
    x = np.linspace(0.05, 0.65, 13)
    h = 1e-4 * l
    for k in range(1, 4):
        lower = [basis.shapes(x + i * h, k - 1) for i in (-2, -1, 1, 2)]
        fd = (lower[0] - 8 * lower[1] + 8 * lower[2] - lower[3]) / (12 * h)
        scale = basis.beta[:, None] ** k
        np.testing.assert_allclose(basis.shapes(x, k) / scale, fd / scale, atol=2e-8)


def test_clamped_and_free_boundary_conditions():
    l = 1.1
    for kind in ("clamped-free", "clamped-tip"):
        basis = make_basis(kind, 25, l, **TIP)
        beta = basis.beta
        for k in (0, 1):
            np.testing.assert_allclose(basis.shapes([0.0], k)[:, 0] / beta**k, 0, atol=1e-12)
    free = make_basis("clamped-free", 25, l)
    for k in (2, 3):
        np.testing.assert_allclose(free.shapes([l], k)[:, 0] / free.beta**k, 0, atol=1e-12)


def test_tip_body_boundary_conditions():
    # EI phi'''(l) = -m_t omega^2 phi(l), EI phi''(l) = J_t omega^2 phi'(l), omega^2 = EI beta^4 / rho
    l, mu, iota = 0.9, 0.7, 0.05
    basis = make_basis("clamped-tip", 25, l, mu, iota)
    beta = basis.beta
    phi, dphi, ddphi, dddphi = (basis.shapes([l], k)[:, 0] for k in range(4))
    np.testing.assert_allclose(dddphi / beta**3, -mu * l * beta * phi, atol=1e-11)
    np.testing.assert_allclose(ddphi / beta**2, iota * l**3 * beta**2 * dphi, atol=1e-11)


def test_pinned_free_boundary_conditions_and_no_rigid_mode():
    l = 1.4
    basis = make_basis("pinned-free", 25, l)
    beta = basis.beta
    for k, at in ((0, 0.0), (2, 0.0), (2, l), (3, l)):
        np.testing.assert_allclose(basis.shapes([at], k)[:, 0] / beta**k, 0, atol=1e-12)
    assert np.all(np.abs(basis.shapes([0.0], 1)[:, 0]) > 0.1 * beta)
    mi = modal_integrals(basis, 2.0, 1.0)
    np.testing.assert_allclose(mi.H, 0, atol=1e-13 * 2.0 * l**2)   # orthogonal to phi = x


# ---------------------------------------------------------------------------------------------
# Modal integrals
# ---------------------------------------------------------------------------------------------
def quad_integral(f, l, scale=1.0):
    """Adaptive Gauss-Kronrod (QUADPACK) integral of a scalar function over [0, l]."""
    return quad(f, 0.0, l, epsabs=1e-15 * scale, epsrel=1e-13, limit=100)[0]


def shape(basis, j, k=0):
    return lambda x: basis.shapes([x], k)[j, 0]


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")  # entries near 0
@pytest.mark.parametrize("kind", ("clamped-free", "clamped-tip", "pinned-free"))
def test_modal_integrals_match_quad(kind):
    l, rho, EI, n = 0.9, 1.3, 2.1, 4
    basis = make_basis(kind, n, l, **TIP)
    mi = modal_integrals(basis, rho, EI)
    beta = basis.beta
    P = [rho * quad_integral(shape(basis, j), l) for j in range(n)]
    H = [rho * quad_integral(lambda x, j=j: x * shape(basis, j)(x), l) for j in range(n)]
    np.testing.assert_allclose(mi.P, P, rtol=1e-12, atol=1e-14 * rho * l)
    np.testing.assert_allclose(mi.H, H, rtol=1e-12, atol=1e-14 * rho * l**2)
    scale_S = abs(mi.S_tip).max()
    for j, k in ((0, 0), (0, 1), (1, 3), (3, 3)):
        Mjk = rho * quad_integral(lambda x: shape(basis, j)(x) * shape(basis, k)(x), l)
        Kjk = EI * quad_integral(lambda x: shape(basis, j, 2)(x) * shape(basis, k, 2)(x), l,
                                 abs(mi.Kee).max())
        assert abs(mi.Mee[j, k] - Mjk) < 1e-12 * rho * l
        assert abs(mi.Kee[j, k] - Kjk) < 1e-12 * abs(mi.Kee).max()
        dd = lambda s: shape(basis, j, 1)(s) * shape(basis, k, 1)(s)  # noqa: E731
        assert abs(mi.S_tip[j, k] - quad_integral(dd, l, scale_S)) < 1e-12 * scale_S
        # swap the order of integration: G1 = int rho (l - s) phi_j' phi_k' ds,
        # G2 = int rho (l^2 - s^2)/2 phi_j' phi_k' ds, G3 = int phi_j' phi_k' (int_s^l rho phi_m) ds,
        # where int_s^l phi_m = (phi_m'''(l) - phi_m'''(s)) / beta_m^4 because phi'''' = beta^4 phi
        G1 = rho * quad_integral(lambda s: (l - s) * dd(s), l, scale_S)
        G2 = rho * quad_integral(lambda s: 0.5 * (l * l - s * s) * dd(s), l, scale_S)
        assert abs(mi.G1[j, k] - G1) < 1e-12 * rho * l * scale_S
        assert abs(mi.G2[j, k] - G2) < 1e-12 * rho * l**2 * scale_S
        for m in range(n):
            tip3 = shape(basis, m, 3)(l)
            tail = lambda s: (tip3 - shape(basis, m, 3)(s)) / beta[m] ** 4  # noqa: E731
            G3 = rho * quad_integral(lambda s: dd(s) * tail(s), l, scale_S)
            assert abs(mi.G3[j, k, m] - G3) < 1e-12 * rho * l * scale_S


def textbook_cantilever_derivative(b, l, x):
    """phi'(x) of the textbook cantilever mode (accurate for low modes), normalised phi(l) > 0."""
    beta, bx = b / l, b * x / l
    sigma = (math.sinh(b) - math.sin(b)) / (math.cosh(b) + math.cos(b))
    sign = 1.0 if math.cosh(b) - math.cos(b) - sigma * (math.sinh(b) - math.sin(b)) > 0 else -1.0
    return sign * beta * (math.sinh(bx) + math.sin(bx) - sigma * (math.cosh(bx) - math.cos(bx)))


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
def test_G4_matches_nested_quad_of_textbook_modes():
    l, rho = 1.2, 0.8
    basis = make_basis("clamped-free", 3, l)
    mi = modal_integrals(basis, rho, 1.0)
    b = basis.beta_l

    def S(j, k, x):
        return quad(lambda s: textbook_cantilever_derivative(b[j], l, s)
                    * textbook_cantilever_derivative(b[k], l, s), 0.0, x, epsabs=1e-14, epsrel=1e-13)[0]

    scale = abs(mi.S_tip).max() ** 2 * rho * l
    for j, k, p, q in ((0, 0, 0, 0), (0, 1, 1, 2), (2, 2, 0, 1), (2, 2, 2, 2)):
        G4 = rho * quad(lambda x: S(j, k, x) * S(p, q, x), 0.0, l, epsabs=1e-15 * scale,
                        epsrel=1e-13)[0]
        assert abs(mi.G4[j, k, p, q] - G4) < 1e-12 * scale


def test_cantilever_closed_forms_and_damaren_ratios():
    l, rho, EI = 0.5, 0.2, 1.0
    basis = make_basis("clamped-free", 20, l)
    mi = modal_integrals(basis, rho, EI)
    b = basis.beta_l
    sigma = (np.sinh(b[:8]) - np.sin(b[:8])) / (np.cosh(b[:8]) + np.cos(b[:8]))
    sign = (-1.0) ** np.arange(20)
    np.testing.assert_allclose(mi.P[:8], sign[:8] * 2 * sigma * rho * l / b[:8], rtol=1e-12)
    np.testing.assert_allclose(mi.H, sign * 2 * rho * l**2 / b**2, rtol=1e-12,
                               atol=1e-14 * rho * l**2)
    np.testing.assert_allclose(mi.phi_tip, 2.0, rtol=1e-13)
    # Damaren 1998 §3: Psi = 0.726 l Phi, 2.56 P = m Psi, 3.52 H = m l Psi for mode 1
    m = rho * l
    assert mi.phi_tip[0] / (l * mi.dphi_tip[0]) == pytest.approx(0.726, abs=5e-4)
    assert m * mi.phi_tip[0] / mi.P[0] == pytest.approx(2.56, abs=6e-3)
    assert m * l * mi.phi_tip[0] / mi.H[0] == pytest.approx(3.52, abs=5e-3)
    assert (mi.mass, mi.first_moment, mi.second_moment) == pytest.approx(
        (rho * l, rho * l**2 / 2, rho * l**3 / 3), rel=1e-15)


def test_symmetries_of_modal_integrals():
    mi = modal_integrals(make_basis("clamped-tip", 6, 1.0, **TIP), 1.0, 1.0)
    for a in (mi.Mee, mi.Kee, mi.S_tip, mi.G1, mi.G2):
        np.testing.assert_allclose(a, a.T, atol=1e-13 * abs(a).max())
    np.testing.assert_allclose(mi.G3, mi.G3.transpose(1, 0, 2), atol=1e-13)
    np.testing.assert_allclose(mi.G4, mi.G4.transpose(2, 3, 0, 1), atol=1e-12)
    np.testing.assert_allclose(mi.G4, mi.G4.transpose(1, 0, 3, 2), atol=1e-12)


def test_linear_shape_function_satisfies_damaren_lemma_2():
    l, rho, EI = 0.5, 0.2, 1.0
    basis = make_basis("linear", 1, l)
    mi = modal_integrals(basis, rho, EI)
    x = np.linspace(0, l, 5)
    np.testing.assert_allclose(basis.shapes(x)[0], x)
    np.testing.assert_allclose(basis.shapes(x, 1)[0], 1.0)
    np.testing.assert_allclose(basis.shapes(x, 2)[0], 0.0)
    m = rho * l
    psi, phi = mi.phi_tip[0], mi.dphi_tip[0]
    assert psi == pytest.approx(l * phi, rel=1e-14)               # Psi = l Phi
    assert mi.P[0] == pytest.approx(m / 2 * psi, rel=1e-14)       # P = (m/2) Psi
    assert mi.H[0] == pytest.approx(m * l / 3 * psi, rel=1e-14)   # 3 H = m l Psi
    assert mi.S_tip[0, 0] == pytest.approx(l, rel=1e-14)          # u = -q^2 x / 2: rigid rotation
    assert mi.Kee[0, 0] == pytest.approx(3 * EI / l, rel=1e-14)   # lumped root spring
    with pytest.raises(ModelError):
        make_basis("linear", 2, l)


@pytest.mark.parametrize("kind", ("clamped-free", "clamped-tip", "pinned-free", "linear"))
def test_zero_modes_give_empty_arrays(kind):
    basis = make_basis(kind, 0, 1.0, **TIP)
    assert basis.beta_l.shape == (0,)
    assert basis.shapes([0.1, 0.5, 1.0], 3).shape == (0, 3)
    mi = modal_integrals(basis, 1.0, 1.0)
    assert mi.P.shape == mi.H.shape == mi.phi_tip.shape == mi.dphi_tip.shape == (0,)
    assert mi.Mee.shape == mi.Kee.shape == mi.S_tip.shape == mi.G1.shape == mi.G2.shape == (0, 0)
    assert mi.G3.shape == (0, 0, 0) and mi.G4.shape == (0, 0, 0, 0)


def test_bad_requests_raise_model_error():
    for args in (("beam", 2, 1.0), ("clamped-free", -1, 1.0), ("clamped-free", 2, 0.0)):
        with pytest.raises(ModelError):
            make_basis(*args)
    with pytest.raises(ModelError):
        tip_body_roots(2, -0.1, 0.0)


def test_modal_integrals_are_fast():
    basis = make_basis("clamped-tip", 10, 1.0, **TIP)
    modal_integrals(basis, 1.0, 1.0)
    start = time.perf_counter()
    modal_integrals(basis, 1.0, 1.0)
    assert time.perf_counter() - start < 0.1
