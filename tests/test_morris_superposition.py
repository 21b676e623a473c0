"""Morris & Madani eq. 39-42 (workspace) and the Fig. 8 superposition, against independent values."""

import math
from dataclasses import replace

import numpy as np
import pytest

from flexarm.arm.examples import example_path
from flexarm.arm.spec import load_arm
from flexarm.link.statics import corrected_deflection
from flexarm.studies.superposition import compare_with_engine, superpose
from flexarm.studies.workspace import workspace_radii

SPEC = load_arm(example_path("morris_madani"))
# the paper's own lumped model needs l = 0.974 m, EI = 7.41 N m^2 for its (0.9, -0.34) m
# (docs/statics.md section 5)
PAPER_FIT = replace(SPEC, links=tuple(replace(link, length=0.974, EI=7.41) for link in SPEC.links))
MOVE = np.radians([30.0, -30.0])


def test_workspace_radii_ordering_and_beam_theory():
    w = workspace_radii(SPEC)
    assert w.radius["rigid"] == pytest.approx(2 * 0.976, rel=1e-15)
    # linear theory moves the tip straight down: chord sqrt(l^2 + u^2) > l (eq. 41 uncorrected)
    u1 = -(0.976**3 * 9.81 / 23.0) * (0.1 + 2 * 0.8 / 3)            # eq. 40 by hand
    assert w.reach["linear"][0] == pytest.approx(math.hypot(0.976, u1), rel=1e-12)
    # the correction (n = 6) is within 0.05 % of the exact elastica chord on the same loads
    for k in range(2):
        assert w.reach["corrected"][k] == pytest.approx(w.reach["elastica"][k], rel=5e-4)
    # link 2 carries the same loads in the engine (root frame horizontal): the engine's
    # small-deflection modes agree with the elastica chord to 1e-4 at a 9 % sag
    assert w.reach["engine"][1] == pytest.approx(w.reach["elastica"][1], rel=1e-4)
    # link 2's moment on link 1 (left out of eq. 40) shortens link 1's reach in the whole arm
    assert w.reach["engine"][0] < w.reach["elastica"][0] - 5e-3
    assert w.radius["engine"] < w.radius["corrected"] < w.radius["rigid"] < w.radius["linear"]


def test_at_rest_the_superposition_is_the_corrected_static_shape():
    r = superpose(SPEC, [0.0, 0.0], duration=0.5, t_end=1.0, dt=5e-3)
    ref1 = corrected_deflection(0.976, 11.5, q=0.4 / 0.976 * 9.81, P=0.8 * 9.81, sections=6)
    np.testing.assert_allclose(r.link1_tip_xy, np.tile(ref1.tip, (r.t.size, 1)), atol=1e-14)
    np.testing.assert_allclose(r.tau, r.holding, atol=1e-14)
    # holding torques: the rigid arm's g l (1.4, 0.4) (eq. 38 corrected)
    np.testing.assert_allclose(r.holding[0], 9.81 * 0.976 * np.array([1.4, 0.4]), rtol=1e-14)


def test_paper_numbers_link1_tip_and_rotation():
    # Fig. 11: link 1's tip from (0.9, -0.34) to (0.97, 0.16) m, 30.062 deg at 5 s. With the
    # paper's fixed static offset (eq. 50) the deflected link turns rigidly: once the vibration is
    # gone it has turned exactly 30 deg, to R(30 deg) (0.9, -0.34) = (0.949, 0.156) m
    r = superpose(PAPER_FIT, MOVE, duration=1.0, t_end=5.0, dt=5e-3)
    start = r.link1_tip_xy[0]
    np.testing.assert_allclose(start, [0.9, -0.34], atol=5e-3)
    end = r.quasi_static_link1_tip_xy[-1]
    rotation = math.atan2(end[1], end[0]) - math.atan2(start[1], start[0])
    assert math.degrees(rotation) == pytest.approx(30.0, abs=1e-9)
    np.testing.assert_allclose(end, [0.97, 0.16], atol=0.025)
    # the paper's 30.062 deg is the polar-angle change of its rounded coordinates
    paper = math.degrees(math.atan2(0.16, 0.97) - math.atan2(-0.34, 0.9))
    assert paper == pytest.approx(30.062, abs=1e-3)


def test_acceleration_drive_leaves_a_parallel_link2_unexcited():
    # theta1 = -theta2: link 2 keeps its absolute direction, so J2 (theta1'' + theta2'') = 0 and
    # its modes stay at rest; the paper's tau1 + tau2 drive excites them
    quiet = superpose(SPEC, MOVE, duration=1.0, t_end=2.0, dt=5e-3, drive="acceleration")
    loud = superpose(SPEC, MOVE, duration=1.0, t_end=2.0, dt=5e-3, drive="torque")
    u0 = quiet.tip_deflection_linear[0, 1]
    assert np.abs(quiet.tip_deflection_linear[:, 1] - u0).max() < 1e-12
    assert np.abs(loud.tip_deflection_linear[:, 1] - u0).max() > 0.1


def test_slow_small_motion_agrees_with_the_engine():
    # 5 deg / -5 deg in 5 s: the vibration about each model's quasi-static path agrees to a few
    # mm (measured 0.6 mm at link 1's tip, 1.7 mm at the end effector, for a 85 mm motion);
    # the displacements differ by 15-22 mm: the static models differ (eq. 40 lumps link 2)
    c = compare_with_engine(SPEC, np.radians([5.0, -5.0]), duration=5.0, t_end=5.0, dt=5e-3,
                            rtol=1e-7, atol=1e-9)
    s = c.summary()
    assert s["max_dynamic_error_link1_m"] < 2e-3
    assert s["max_dynamic_error_end_effector_m"] < 4e-3
    assert 0.05 < s["max_displacement_end_effector_m"] < 0.12
    # both start at rest at their own equilibria: the first sample has no error
    assert c.error_end_effector[0] == 0.0
