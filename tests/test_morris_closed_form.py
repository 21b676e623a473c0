"""Morris & Madani eq. 31-38: the printed rigid closed form, the corrected one, and the engine."""

import math
from dataclasses import replace

import numpy as np
import pytest

from flexarm.engine.dynamics import bias_forces, gravity_forces, mass_matrix
from flexarm.arm.examples import example_path
from flexarm.engine.model import build_model, make_data
from flexarm.arm.spec import Payload, TipBody, load_arm
from flexarm.studies.morris import MorrisArm, printed_rigid_terms, rigid_spec, rigid_terms

SPEC = load_arm(example_path("morris_madani"))


def _with_spheres(spec, dm=0.05, dt=0.04):
    """The arm with the actuator as link 1's spherical tip body and a spherical payload."""
    link1 = replace(spec.links[0], tip=TipBody(mass=0.2, radius=dm))
    link2 = replace(spec.links[1], motor=None)
    return replace(spec, links=(link1, link2), payload=Payload(mass=0.2, radius=dt))


def test_printed_values_at_theta2_zero_match_the_hand_calculation():
    # eq. 34-36 by hand with m1 = m2 = 0.4, mm = mt = 0.2 kg, l = 0.976 m, d = 0:
    # D11 = 1.42667 l^2, D12 = 0.45333 l^2, D22 = 0.21333 l^2 (issue 10: 1.359, 0.432, 0.203)
    D = printed_rigid_terms(MorrisArm.from_spec(SPEC), [0.0, 0.0]).D
    l2 = 0.976**2
    assert D[0, 0] == pytest.approx(1.4266667 * l2, rel=1e-6)
    assert D[0, 1] == pytest.approx(0.4533333 * l2, rel=1e-6)
    assert D[1, 1] == pytest.approx(0.2133333 * l2, rel=1e-6)
    np.testing.assert_allclose([D[0, 0], D[0, 1], D[1, 1]], [1.359, 0.432, 0.203], atol=5e-4)


def test_printed_sphere_terms_reduce_to_the_sphere_inertia():
    # the d_m, d_t terms of eq. 34-36 sum to 2/5 m d^2 exactly (checked by differencing radii)
    arm0 = MorrisArm.from_spec(SPEC)
    arm1 = replace(arm0, dm=0.05, dt=0.04)
    dD = printed_rigid_terms(arm1, [0.3, 0.7]).D - printed_rigid_terms(arm0, [0.3, 0.7]).D
    Jm, Jt = 0.4 * 0.2 * 0.05**2, 0.4 * 0.2 * 0.04**2
    np.testing.assert_allclose(dD, [[Jm + Jt, Jt], [Jt, Jt]], rtol=1e-12, atol=1e-15)


def test_printed_form_is_inconsistent_with_its_own_h():
    # For any Lagrangian two-link arm d(D11)/d(th2) = 2 d(D12)/d(th2) = -2 b sin th2 with b the
    # coefficient of eq. 37; the print has d(D11)/d(th2) = -m2 l^2 sin th2: a garbled term.
    arm = MorrisArm.from_spec(SPEC)
    eps = 1e-6
    dD = (printed_rigid_terms(arm, [0, 1 + eps]).D - printed_rigid_terms(arm, [0, 1 - eps]).D) / (2 * eps)
    b = printed_rigid_terms(arm, [0.0, 1.0], [0.0, 1.0]).h[0] / -1.0  # h1 = -b (th2'^2) at th1' = 0
    assert dD[0, 1] == pytest.approx(-b, rel=1e-6)
    assert dD[0, 0] != pytest.approx(2 * dD[0, 1], rel=0.05)
    assert dD[0, 0] == pytest.approx(-0.4 * 0.976**2 * math.sin(1.0), rel=1e-6)


@pytest.mark.parametrize("spheres", [False, True])
@pytest.mark.parametrize("theta", [(0.0, 0.0), (0.4, -1.1), (2.0, 2.5)])
def test_corrected_form_equals_the_engine_rigid_limit(spheres, theta):
    # second formulation: flexarm's recursive Newton-Euler on the arm with modes = 0
    spec = _with_spheres(SPEC) if spheres else SPEC
    arm = MorrisArm.from_spec(spec)
    model = build_model(rigid_spec(spec))
    data = make_data(model)
    rate = np.array([0.7, -1.3])
    terms = rigid_terms(arm, theta, rate)
    np.testing.assert_allclose(terms.D, mass_matrix(model, data, theta), rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(terms.c, gravity_forces(model, data, theta), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(terms.h + terms.c, bias_forces(model, data, theta, rate), rtol=1e-12,
                               atol=1e-13)


def test_corrected_gravity_term_by_hand_and_printed_c2_sign():
    # physical holding torques at theta = 0: g l (m1/2 + mm + m2 + mt + m2/2 + mt) = 1.4 g l and
    # g l (m2/2 + mt) = 0.4 g l; the print's c2 = -g l m2 (m2 + mt)/(2 m2 + mt) = -0.24 g l
    arm = MorrisArm.from_spec(SPEC)
    gl = 9.81 * 0.976
    np.testing.assert_allclose(rigid_terms(arm, [0, 0]).c, [1.4 * gl, 0.4 * gl], rtol=1e-14)
    np.testing.assert_allclose(printed_rigid_terms(arm, [0, 0]).c, [(0.24 + 0.24 + 0.6) * gl, -0.24 * gl],
                               rtol=1e-14)
