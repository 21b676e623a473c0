"""Statics of one link (flexarm.link.statics) held against closed forms, Bisshopp & Drucker's table and
independent solvers written here (moment integration, elliptic-integral identities, solve_bvp)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_bvp
from scipy.optimize import brentq

from flexarm.errors import FlexarmError, ModelError, OptionError
from flexarm.link.statics import (
    corrected_deflection,
    elastica_deflection,
    gravity_in_link_frame,
    linear_deflection,
    morris_arm_statics,
    morris_eq38_holding_torque,
)

DOWN = (0.0, -1.0)


# --------------------------------------------------------------------------- linear theory


def test_linear_tip_closed_forms():
    l, EI, q, P, M = 0.8, 3.0, 2.5, 1.7, 0.4
    r = linear_deflection(l, EI, q=q)
    assert r.tip_deflection == pytest.approx(q * l**4 / (8 * EI), rel=1e-14)
    assert r.tip[1] == pytest.approx(-q * l**4 / (8 * EI), rel=1e-14)
    assert r.tip_angle == pytest.approx(-q * l**3 / (6 * EI), rel=1e-14)
    assert r.holding_torque == pytest.approx(q * l * l / 2, rel=1e-14)
    r = linear_deflection(l, EI, P=P)
    assert r.tip_deflection == pytest.approx(P * l**3 / (3 * EI), rel=1e-14)
    assert r.tip_angle == pytest.approx(-P * l**2 / (2 * EI), rel=1e-14)
    r = linear_deflection(l, EI, M=M)  # counter-clockwise tip moment bends the link up
    assert r.tip[1] == pytest.approx(M * l**2 / (2 * EI), rel=1e-14)
    assert r.tip_angle == pytest.approx(M * l / EI, rel=1e-14)
    assert r.tip_shortening == 0.0


@pytest.mark.parametrize("angle_deg", [0.0, 35.0, -60.0])
def test_linear_profile_against_moment_integration(angle_deg):
    # w(x) = int_0^x (x - xi) m(xi)/EI dxi with the bending moment of the transverse loads
    l, EI, q, P, M = 1.2, 4.0, 3.0, 2.0, -0.5
    d, _ = gravity_in_link_frame((0.0, -9.81), math.radians(angle_deg))
    qt, Pt = q * d[1], P * d[1]

    def moment(xi):
        return qt * (l - xi) ** 2 / 2 + Pt * (l - xi) + M

    xs = np.linspace(0.0, l, 7)
    r = linear_deflection(l, EI, q=q, P=P, M=M, direction=d, x=xs)
    for x, w, dw in zip(xs, r.w, r.slope):
        w_ref = quad(lambda xi: (x - xi) * moment(xi) / EI, 0.0, x)[0]
        dw_ref = quad(lambda xi: moment(xi) / EI, 0.0, x)[0]
        assert w == pytest.approx(w_ref, abs=1e-13)
        assert dw == pytest.approx(dw_ref, abs=1e-13)


def test_linear_is_paper_eq3_and_eq4():
    # Morris & Madani eq. 3 and 4 as printed: link mass m, tip mass m_t, gravity down
    l, EI, m, mt, g = 0.9, 6.0, 0.4, 0.8, 9.81
    xs = np.linspace(0.0, l, 11)
    r = linear_deflection(l, EI, q=m * g / l, P=mt * g, x=xs)
    u = -g / (2 * EI * l) * ((m + 2 * mt) * l**2 * xs**2 / 2 - (m + mt) * l * xs**3 / 3
                              + m * xs**4 / 12)
    du = -g / (2 * EI * l) * ((m + 2 * mt) * l**2 * xs - (m + mt) * l * xs**2 + m * xs**3 / 3)
    np.testing.assert_allclose(r.w, u, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(r.slope, du, rtol=1e-13, atol=1e-16)
    assert r.tip[1] == pytest.approx(-l**3 * g / (2 * EI) * (m / 4 + 2 * mt / 3), rel=1e-13)
    assert r.tip_angle == pytest.approx(-l**2 * g / (2 * EI) * (m / 3 + mt), rel=1e-13)


# --------------------------------------------------------------------------- exact elastica


@pytest.mark.parametrize("alpha, w_ref, u_ref", [(1.0, 0.30172, 0.05643), (2.0, 0.49346, 0.16064)])
def test_elastica_bisshopp_drucker(alpha, w_ref, u_ref):
    l, EI = 0.7, 2.0
    r = elastica_deflection(l, EI, P=alpha * EI / l**2)
    # the table has 5 decimals: measured errors are 1e-6 .. 3e-6
    assert abs(r.tip_deflection / l - w_ref) < 1e-5
    assert abs(r.tip_shortening / l - u_ref) < 1e-5


@pytest.mark.parametrize("alpha", [0.3, 2.0, 8.0])
def test_elastica_tip_load_elliptic_identities(alpha):
    # First integral of EI phi'' = -P cos phi (phi = -theta): phi'^2 = 2 alpha (sin phi_L - sin phi)
    # Then x_L = sqrt(2 sin phi_L / alpha), and with sin phi = sin phi_L - u^2,
    # 1 = int_0^sqrt(sin phi_L) 2 du / (sqrt(2 alpha) cos phi), y_L likewise with sin phi.
    r = elastica_deflection(1.0, 1.0, P=alpha)
    phiL = -r.tip_angle
    top = math.sqrt(math.sin(phiL))

    def phi(u):
        return math.asin(math.sin(phiL) - u * u)

    k = 2.0 / math.sqrt(2.0 * alpha)
    arc = quad(lambda u: k / math.cos(phi(u)), 0.0, top, epsabs=1e-13, epsrel=1e-13)[0]
    y = quad(lambda u: k * math.tan(phi(u)), 0.0, top, epsabs=1e-13, epsrel=1e-13)[0]
    assert arc == pytest.approx(1.0, abs=1e-9)
    assert r.tip[0] == pytest.approx(math.sqrt(2.0 * math.sin(phiL) / alpha), abs=1e-9)
    assert -r.tip[1] == pytest.approx(y, abs=1e-9)


def test_elastica_tip_moment_is_a_circular_arc():
    l, EI, M = 1.5, 2.0, 3.0  # curvature M/EI; 2.25 rad of arc
    r = elastica_deflection(l, EI, M=M)
    R = EI / M
    np.testing.assert_allclose(r.tip, [R * math.sin(l / R), R * (1 - math.cos(l / R))], atol=1e-10)
    np.testing.assert_allclose(r.angle, r.s / R, atol=1e-10)


def _bvp_elastica(beta, alpha, d):
    """Independent solver: EI theta'' = -(P + q (l - s)) (d_y cos - d_x sin), l = EI = 1."""

    def f(s, y):
        load = alpha + beta * (1 - s)
        th = y[0]
        return np.vstack([y[1], -load * (d[1] * np.cos(th) - d[0] * np.sin(th)),
                          np.cos(th), np.sin(th)])

    def bc(ya, yb):
        return np.array([ya[0], yb[1], ya[2], ya[3]])

    s = np.linspace(0, 1, 41)
    y0 = np.zeros((4, s.size))
    y0[2] = s
    sol = solve_bvp(f, bc, s, y0, tol=1e-11, max_nodes=200000)
    assert sol.success
    return sol.y[:, -1]


@pytest.mark.parametrize("beta, alpha, angle_deg",
                         [(1.0, 0.0, 0.0), (4.0, 0.0, 0.0), (2.0, 1.0, 30.0), (3.0, 0.5, -50.0)])
def test_elastica_self_weight_against_solve_bvp(beta, alpha, angle_deg):
    d, _ = gravity_in_link_frame((0.0, -9.81), math.radians(angle_deg))
    r = elastica_deflection(1.0, 1.0, q=beta, P=alpha, direction=d)
    th, _, x, y = _bvp_elastica(beta, alpha, d)
    # measured agreement 1e-14 (relative tip position) and 7e-14 rad
    assert np.hypot(*(r.tip - (x, y))) < 1e-8 * np.hypot(x, y)
    assert r.tip_angle == pytest.approx(th, abs=1e-8)


def _tip_load_and_weight(eps):
    return {"q": 1.0 * eps, "P": 1.0 * eps}


def test_elastica_small_load_tends_to_linear_quadratically():
    # Perpendicular loads: w is odd in the load, so the relative error of linear theory is O(load^2)
    # and halving the load divides it by 4 (measured 3.99..4.00).
    ratios = []
    for kind in ("tip_deflection", "tip_angle"):
        err = []
        for eps in (0.2, 0.1, 0.05):
            ex = elastica_deflection(1.0, 1.0, **_tip_load_and_weight(eps))
            li = linear_deflection(1.0, 1.0, **_tip_load_and_weight(eps))
            err.append(abs(getattr(ex, kind) / getattr(li, kind) - 1.0))
        ratios += [err[0] / err[1], err[1] / err[2]]
        assert err[-1] < 1e-3
    for ratio in ratios:
        assert 3.9 < ratio < 4.05


def test_elastica_small_load_inclined_tends_to_linear_linearly():
    # Link 40 deg above the horizontal: the axial (compressive) part of the load amplifies the
    # bending at first order (beam-column), so the relative error is O(load): ratio 2 on halving.
    d, _ = gravity_in_link_frame((0.0, -9.81), math.radians(40.0))
    err = []
    for eps in (0.1, 0.05, 0.025):
        ex = elastica_deflection(1.0, 1.0, direction=d, **_tip_load_and_weight(eps))
        li = linear_deflection(1.0, 1.0, direction=d, **_tip_load_and_weight(eps))
        err.append(abs(ex.tip[1] / li.tip[1] - 1.0))
    for ratio in (err[0] / err[1], err[1] / err[2]):
        assert 1.9 < ratio < 2.1


def test_elastica_holding_torque_is_moment_of_the_loads():
    # holding torque = -(moment of the loads about the root) on the deflected shape (Simpson)
    l, EI, q, P, M = 0.9, 1.3, 4.0, 1.5, 0.3
    d, _ = gravity_in_link_frame((0.0, -1.0), math.radians(20.0))
    r = elastica_deflection(l, EI, q=q, P=P, M=M, direction=d, samples=401)
    cross = r.x * d[1] - r.y * d[0]
    h = r.s[1] - r.s[0]
    simpson = h / 3 * (cross[0] + cross[-1] + 4 * cross[1:-1:2].sum() + 2 * cross[2:-1:2].sum())
    moment = q * simpson + P * cross[-1] + M
    assert r.holding_torque == pytest.approx(-moment, abs=1e-9)
    # arc length of the sampled shape is l (inextensible)
    assert np.hypot(np.diff(r.x), np.diff(r.y)).sum() == pytest.approx(l, rel=1e-5)


def test_elastica_column_stays_straight_then_buckles():
    crit = math.pi**2 / 4  # P l^2/EI of a clamped-free column
    r = elastica_deflection(1.0, 1.0, P=0.97 * crit, direction=(-1.0, 0.0))
    np.testing.assert_allclose(r.tip, [1.0, 0.0], atol=1e-12)
    with pytest.raises(ModelError, match="buckling"):
        elastica_deflection(1.0, 1.0, P=1.03 * crit, direction=(-1.0, 0.0))


# --------------------------------------------------------------------------- correction factor


def test_corrected_one_section_by_hand():
    # n = 1: chord (0,0)-(l, w(l)) of length L rescaled to l: x_e = l^2/L
    l, EI, P = 1.0, 1.0, 1.5
    wl = -P * l**3 / (3 * EI)
    L = math.hypot(l, wl)
    xe = l * l / L
    r = corrected_deflection(l, EI, P=P, sections=1)
    assert r.tip[0] == pytest.approx(xe, rel=1e-14)
    assert r.tip[1] == pytest.approx(-P / EI * (l * xe**2 / 2 - xe**3 / 6), rel=1e-14)
    r8 = corrected_deflection(l, EI, P=P, sections=1, tip_rule="eq8")
    assert r8.tip[1] == pytest.approx(l / L * wl, rel=1e-14)


def _arc_length_point(alpha, beta):
    """Where the arc length of the linear curve w(x) (l = EI = 1) reaches 1."""

    def dw(x):
        return -(beta * (x / 2 - x**2 / 2 + x**3 / 6) + alpha * (x - x**2 / 2))

    def w(x):
        return -(beta * (x**2 / 4 - x**3 / 6 + x**4 / 24) + alpha * (x**2 / 2 - x**3 / 6))

    X = brentq(lambda X: quad(lambda t: math.hypot(1.0, dw(t)), 0.0, X, epsabs=1e-13)[0] - 1.0,
               0.05, 1.0, xtol=1e-15)
    return X, w(X)


@pytest.mark.parametrize("alpha, beta", [(1.0, 0.0), (2.0, 0.0), (0.0, 3.0)])
def test_corrected_converges_to_arc_length_point_not_to_elastica(alpha, beta):
    X, Y = _arc_length_point(alpha, beta)
    err = []
    for n in (128, 256, 512):
        r = corrected_deflection(1.0, 1.0, P=alpha, q=beta, sections=n)
        err.append(np.hypot(r.tip[0] - X, r.tip[1] - Y))
    # first order in 1/n (measured ratios 1.97..1.99)
    assert 1.9 < err[0] / err[1] < 2.1 and 1.9 < err[1] / err[2] < 2.1
    assert err[-1] < 1e-4
    ex = elastica_deflection(1.0, 1.0, P=alpha, q=beta)
    # ... and the limit is not the elastica: w/l 0.30483 vs 0.30172 at alpha = 1, 0.50483 vs
    # 0.49346 at alpha = 2, 0.34075 vs 0.33965 at beta = 3: far above the discretisation error
    assert abs(-Y - ex.tip_deflection) > max(1e-3, 10 * err[-1])


# --------------------------------------------------------------------------- inputs and helpers


def test_gravity_in_link_frame():
    d, g = gravity_in_link_frame((0.0, -9.81), 0.0)
    np.testing.assert_allclose(d, [0.0, -1.0], atol=1e-15)
    assert g == pytest.approx(9.81)
    d, _ = gravity_in_link_frame((0.0, -9.81), math.pi / 2)  # link pointing up: compression
    np.testing.assert_allclose(d, [-1.0, 0.0], atol=1e-15)
    d, _ = gravity_in_link_frame((3.0, 4.0), math.atan2(4.0, 3.0))  # gravity along the link
    np.testing.assert_allclose(d, [1.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("call, option", [
    (lambda: linear_deflection(1.0, -2.0, P=1.0), "EI"),
    (lambda: linear_deflection(0.0, 2.0), "length"),
    (lambda: elastica_deflection(1.0, 1.0, P=float("nan")), "P"),
    (lambda: elastica_deflection(1.0, 1.0, q=float("inf")), "q"),
    (lambda: elastica_deflection(1.0, float("inf")), "EI"),
    (lambda: elastica_deflection(1.0, 1.0, direction=(0.0, 0.0)), "direction"),
    (lambda: corrected_deflection(1.0, 1.0, P=1.0, sections=0), "sections"),
    (lambda: corrected_deflection(1.0, 1.0, P=1.0, sections=2.5), "sections"),
    (lambda: corrected_deflection(1.0, 1.0, P=1.0, sections=True), "sections"),
    (lambda: corrected_deflection(1.0, 1.0, sections=2, tip_rule="x"), "tip_rule"),
    (lambda: linear_deflection(1.0, 1.0, x=[0.5, 1.5]), "x"),
    (lambda: morris_arm_statics(1.0, 8.0, method="fem"), "method"),
])
def test_bad_input_raises_one_line_option_error(call, option):
    with pytest.raises(OptionError) as info:
        call()
    assert info.value.option == option
    assert isinstance(info.value, FlexarmError) and "\n" not in str(info.value)


# ------------------------------------------------------------------------ the Morris & Madani arm


def test_morris_arm_recommended_parameters_reproduce_the_reported_tip():
    # §4.3.1 loads: m1 = 0.4 kg, tip mass m_l = mm + m2 + mt = 0.8 kg (lumped, eq. 47/51)
    r = morris_arm_statics(0.974, 7.41)
    np.testing.assert_allclose(r.tip, [0.9, -0.34], atol=1e-3)
    assert r.tip_mass == pytest.approx(0.8)
    assert r.holding_torque == pytest.approx(8.88, abs=0.01)
    assert r.holding_torque_rigid == pytest.approx(9.81 * 0.974 * (0.2 + 0.8))
    # the paper's own correction with 6 sections: the same tip needs a 1 % stiffer link
    c = morris_arm_statics(0.974, 7.41, method="corrected", sections=6)
    np.testing.assert_allclose(c.tip, [0.899, -0.344], atol=1e-3)
    c = morris_arm_statics(0.9733, 7.49, method="corrected", sections=6)
    np.testing.assert_allclose(c.tip, [0.9, -0.34], atol=1e-3)
    # the reported 4.8 N m is eq. 38 (rigid) at l ~ 0.453 m, not the torque of a 0.97 m link
    assert morris_eq38_holding_torque(0.453) == pytest.approx(4.8, abs=0.01)
    assert morris_eq38_holding_torque(0.974) == pytest.approx(10.32, abs=0.01)


def test_morris_arm_elastic_next_link_torque_is_moment_of_all_weights():
    l, EI, g = 0.976, 11.5, 9.81
    m1, mm, m2, mt = 0.4, 0.2, 0.4, 0.2
    r = morris_arm_statics(l, EI, next_link="elastic", g=g)
    np.testing.assert_allclose(r.tip, [0.9, -0.34], atol=1e-3)
    one, two = r.link1, r.link2
    c, s = math.cos(r.tip_angle), math.sin(r.tip_angle)
    x2 = r.tip[0] + c * two.x - s * two.y  # link 2 in the world frame (link 1 at theta1 = 0)
    assert np.mean(np.diff(np.arctan2(np.diff(two.y), np.diff(two.x)))) < 0  # droops further

    def mean(v):  # Simpson mean over equally spaced samples
        h = 1.0 / (v.size - 1)
        return h / 3 * (v[0] + v[-1] + 4 * v[1:-1:2].sum() + 2 * v[2:-1:2].sum())

    torque = g * (m1 * mean(one.x) + mm * r.tip[0] + m2 * mean(x2) + mt * x2[-1])
    assert r.holding_torque == pytest.approx(torque, rel=1e-6)
