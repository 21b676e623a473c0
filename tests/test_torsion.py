"""A link's out-of-plane bending and torsion figures (issue 11; flexarm.link.cantilever,
flexarm.arm.spec.Section): the Saint-Venant torsion constant against the published table, the
clamped-free shaft against an independent finite-element torsion model, and the out-of-plane
frequencies against the in-plane ones scaled by the section."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from flexarm.arm.spec import loads_arm
from flexarm.link.cantilever import beam_analysis

TUBE_SHAFT = """
[[link]]
length = 0.8
E = 70e9
density = 2700.0
shear_modulus = 26e9
modes = 3
[link.section]
shape = "tube"
diameter = 0.03
inner_diameter = 0.024
"""


def strip(width: float, height: float, tip: str = "") -> str:
    return f"""
[[link]]
modes = 3
length = 0.6
E = 70e9
density = 2700.0
shear_modulus = 26e9
[link.section]
shape = "rectangle"
width = {width}
height = {height}
{tip}
"""


def fe_torsion_frequencies_hz(length, G, J, rho, I_p, elements=400):
    """Clamped-free shaft by linear elements (consistent mass): GJ theta'' = rho I_p theta_tt."""
    h = length / elements
    k = G * J / h * np.array([[1.0, -1.0], [-1.0, 1.0]])
    m = rho * I_p * h / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])
    K = np.zeros((elements + 1, elements + 1))
    M = np.zeros_like(K)
    for e in range(elements):
        K[e:e + 2, e:e + 2] += k
        M[e:e + 2, e:e + 2] += m
    w2 = scipy.linalg.eigh(K[1:, 1:], M[1:, 1:], eigvals_only=True)   # node 0 clamped
    return np.sqrt(w2) / (2 * math.pi)


def test_torsion_of_a_clamped_free_tube_against_finite_elements():
    # linear elements converge from above as (k pi h / l)^2 / 24 ~ 1e-5 for mode 3 at 400
    # elements; the tube's J = I_p = pi (d^4 - d_i^4) / 32 (exact for a circular section)
    spec = loads_arm(TUBE_SHAFT)
    link = spec.links[0]
    sec = link.section
    assert sec.torsion_constant == pytest.approx(math.pi * (0.03**4 - 0.024**4) / 32, rel=1e-14)
    f = beam_analysis(spec, 1)["torsion_frequencies_hz"]
    fe = fe_torsion_frequencies_hz(0.8, 26e9, sec.torsion_constant, 2700.0, sec.polar_moment)[:3]
    np.testing.assert_allclose(f, fe, rtol=2e-5)
    assert f[0] == pytest.approx(math.sqrt(26e9 / 2700.0) / (4 * 0.8), rel=1e-14)  # J = I_p: c / 4l


@pytest.mark.parametrize("ratio, k1", [(1.0, 0.141), (1.5, 0.196), (2.0, 0.229), (3.0, 0.263),
                                       (5.0, 0.291), (10.0, 0.312)])
def test_rectangle_torsion_constant_against_the_published_table(ratio, k1):
    # Timoshenko & Goodier, Theory of Elasticity, torsion of a rectangular bar: J = k1 a b^3
    # (a >= b), k1 tabulated to 3 digits
    spec = loads_arm(strip(0.004 * ratio, 0.004))
    assert spec.links[0].section.torsion_constant / (0.004 * ratio * 0.004**3) == pytest.approx(k1, abs=6e-4)


def test_out_of_plane_bending_scales_with_the_section():
    # bare cantilever: f ~ sqrt(E I / rho A), so out/in = sqrt(I_out / I) = width / height for a
    # rectangle; the first root is 1.87510407 (cos b cosh b = -1)
    result = beam_analysis(loads_arm(strip(0.04, 0.005)), 1)
    np.testing.assert_allclose(np.divide(result["out_of_plane_frequencies_hz"], result["frequencies_hz"]),
                               0.04 / 0.005, rtol=1e-12)
    I_out, rhoA = 0.005 * 0.04**3 / 12, 2700.0 * 0.04 * 0.005
    f1 = 1.87510407**2 / (2 * math.pi) * math.sqrt(70e9 * I_out / (rhoA * 0.6**4))
    assert result["out_of_plane_frequencies_hz"][0] == pytest.approx(f1, rel=1e-8)
    # a tip mass lowers both; without a section there is nothing to report
    loaded = beam_analysis(loads_arm(strip(0.04, 0.005, "[link.tip]\nmass = 0.2")), 1)
    assert loaded["out_of_plane_frequencies_hz"][0] < 0.7 * f1
    bare = beam_analysis(loads_arm("[[link]]\nlength = 0.4\nEI = 1.0\nmass = 0.1\n"), 1)
    assert bare["out_of_plane_frequencies_hz"] is None and bare["torsion_frequencies_hz"] is None
