"""The dynamics engine's static equilibrium against the exact elastica of the statics module.

Two formulations that share nothing but the arm: the engine (assumed modes, foreshortening to
second order, gravity and stiffness through rnea, Newton on the elastic rows) and an elastica
shooting solution of both links of the Morris & Madani arm (docs/statics.md, section 5).
"""

from dataclasses import replace

import pytest

from flexarm.arm.examples import load_example
from flexarm.engine.kinematics import tip_positions
from flexarm.linear import static_equilibrium
from flexarm.engine.model import build_model
from flexarm.link.statics import morris_arm_statics


def _engine_link1_tip(gravity, modes):
    spec = load_example("morris_madani")
    spec = replace(spec, gravity=(0.0, -gravity),
                   links=tuple(replace(link, modes=modes) for link in spec.links))
    model = build_model(spec)
    return tip_positions(model, static_equilibrium(model, [0.0, 0.0]))[0], spec.links[0]


@pytest.mark.parametrize("gravity", [0.0981, 0.981])
def test_small_sag_agrees_with_the_elastica(gravity):
    # deflections of 0.4 % and 4 % of the length: the small-deflection model must agree with
    # the exact solution up to its modal truncation (tip loads converge slowly in clamped-free
    # modes: 8e-4 with 8 modes) and the O(deflection^2) geometry it leaves out
    tip, link = _engine_link1_tip(gravity, modes=8)
    exact = morris_arm_statics(link.length, link.EI, g=gravity, next_link="elastic").tip
    assert tip[1] == pytest.approx(exact[1], rel=1.5e-3)
    assert tip[0] == pytest.approx(exact[0], abs=1e-4 * link.length)


def test_truncation_error_falls_as_modes_are_added():
    exact = morris_arm_statics(0.976, 11.5, g=0.0981, next_link="elastic").tip
    errors = [abs(_engine_link1_tip(0.0981, n)[0][1] / exact[1] - 1) for n in (4, 8, 12)]
    assert errors[0] > errors[1] > errors[2]


def test_the_paper_sized_sag_is_beyond_the_small_deflection_model():
    # at the paper's full gravity link 1 sags 0.34 m (35 % of its length, 34 deg at the tip):
    # the engine's quadratic foreshortening over-predicts the sag by about 10 %
    tip, link = _engine_link1_tip(9.81, modes=8)
    exact = morris_arm_statics(link.length, link.EI, g=9.81, next_link="elastic").tip
    assert exact == pytest.approx((0.8997, -0.3396), abs=5e-4)
    assert 1.05 < tip[1] / exact[1] < 1.15
