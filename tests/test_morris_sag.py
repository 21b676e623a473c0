"""Issue 18's sag criterion on Morris & Madani's arm (docs/control.md, "Morris's arm and the sag
criterion"): what the arm's statics allows, and where the default joint PD's peak comes from.

The criterion asked that the largest link deflection on Damaren's cycloid (0 -> 90, 90 deg in
5 s) and on a 45 deg quintic stay within 5 points of the arm's static sag (38.3 % of link 1's
length at rest at theta = 0). These tests pin the physics that decides it: the static
equilibrium along either reference sags further than that (45.0 %, where link 2 is level), so
no motion along them can meet the criterion read against the sag at the start; read against
the static sag along the reference, the default joint PD meets it, and the dynamic excess
vanishes as the move slows down."""

from __future__ import annotations

import numpy as np
import pytest

from flexarm.arm.examples import load_example
from flexarm.control.plan import plan_run
from flexarm.engine.model import build_model, make_data
from flexarm.linear import static_equilibrium
from flexarm.sim.simulate import simulate
from flexarm.sim.summary import deflection_ratios

MOVES = {"cycloid": ("cycloidal", (90.0, 90.0)), "quintic": ("quintic", (45.0, 45.0))}


@pytest.fixture(scope="module")
def morris():
    return build_model(load_example("morris_madani"))


def _static_sag(model, thetas):
    """|w1(l1)| / l1 of the static equilibrium under gravity at each joint configuration."""
    data = make_data(model)
    return np.array([abs(deflection_ratios(model, static_equilibrium(model, th, data))[0, 0])
                     for th in thetas])


def _link2_world_angle(model, theta):
    """Link 2's root direction (rad, world) in the static equilibrium at theta: theta1 + theta2 +
    link 1's tip slope (joint 2 sits along link 1's tip tangent)."""
    q = static_equilibrium(model, theta)
    tip = model.bases[0].shapes([model.spec.links[0].length], 1)[:, 0]
    return theta[0] + theta[1] + q[model.elastic_slice(0)] @ tip


def _reference(model, move, duration=5.0):
    profile, target = MOVES[move]
    return plan_run(model, profile=profile, to=np.radians(target), duration=duration,
                    t_end=2 * duration, controller="joint-pd", rtol=1e-7, atol=1e-10,
                    dt_out=0.01)


@pytest.mark.parametrize("move", sorted(MOVES))
def test_the_static_sag_along_the_reference_exceeds_the_start_sag_by_more_than_5_points(
        morris, move):
    # statics alone (Newton on the elastic equations, held against the exact elastica in
    # test_equilibrium): at theta = 0 link 1 sags 38.3 %; along either reference the sag grows
    # to 45.0 % near where link 2 is level in the world (it hangs along link 1's drooping tip
    # tangent at the start, 35-40 deg down, so lifting joint 2 first lengthens its lever arm on
    # link 1; measured 8 deg above level at the peak, where link 1 itself has risen 24 deg)
    plan = _reference(morris, move)
    times = np.linspace(0.0, 5.0, 201)
    sag = _static_sag(morris, [plan.trajectory(t)[0] for t in times])
    start, peak = sag[0], sag.max()
    assert start == pytest.approx(0.383, abs=5e-4)
    assert peak == pytest.approx(0.450, abs=1e-3)
    assert peak > start + 0.05        # a quasi-static traversal already breaks "start + 5 points"
    level = [_link2_world_angle(morris, plan.trajectory(t)[0]) for t in (0.0, times[np.argmax(sag)])]
    assert level[0] < -0.5 and abs(level[1]) < 0.15      # rad


@pytest.mark.parametrize("move, excess", [("cycloid", 0.048), ("quintic", 0.008)])
def test_default_joint_pd_peak_is_the_path_sag_plus_a_small_dynamic_part(morris, move, excess):
    # the peak comes where the static sag peaks, 4.8 (cycloid) and 0.8 (quintic) points above
    # it: within 5 points of the path's static sag (measured at rtol 1e-7; the integration
    # error, ~1e-6, is far below the 0.5-point tolerance). And the PD holds the arm: the default
    # gains used to sit at half the locked mode only, and the arm fell to (-42, -9) deg after
    # the cycloid and swung over on the quintic (its gravity frequency is 0.52 and 0.72 Hz there)
    plan = _reference(morris, move)
    run = simulate(morris, plan.trajectory, plan.controller, **plan.settings)
    ratios = np.abs(deflection_ratios(morris, run.q)[:, 0])
    k = np.argmax(ratios[run.t <= 5.0])
    sag_there = _static_sag(morris, [plan.trajectory(run.t[k])[0]])[0]
    path_sag = _static_sag(morris, [plan.trajectory(t)[0] for t in np.linspace(0, 5, 201)]).max()
    assert ratios.max() == ratios[k]                    # the largest of the whole run
    assert ratios[k] - path_sag == pytest.approx(excess, abs=0.005)
    assert ratios[k] - sag_there == pytest.approx(excess, abs=0.005)
    assert ratios[k] < path_sag + 0.05
    target = plan.trajectory(10.0)[0]
    assert np.degrees(np.abs(run.theta[-1] - target)).max() < 0.2     # measured 0.08, 0.12 deg


def test_the_dynamic_excess_vanishes_as_the_move_slows(morris):
    # the same cycloid in 5, 10 and 15 s: the peak approaches the path's static sag (45.0 %)
    # from above (measured 49.8, 46.5, 45.7 %): the excess is the motion's, and no duration
    # brings the peak under the start sag + 5 points (43.3 %)
    peaks = []
    for duration in (5.0, 10.0, 15.0):
        plan = _reference(morris, "cycloid", duration)
        run = simulate(morris, plan.trajectory, plan.controller, **plan.settings)
        ratios = np.abs(deflection_ratios(morris, run.q)[:, 0])
        peaks.append(ratios[run.t <= duration].max())
    assert peaks[0] > peaks[1] > peaks[2] > 0.450
    assert peaks[2] - 0.450 < 0.01 and peaks[0] - 0.450 == pytest.approx(0.048, abs=0.005)


def test_gravity_frequency_of_an_inverted_pendulum_and_the_default_bandwidth(tmp_path):
    # one rigid link with a tip body in a vertical plane: upright (theta = 90 deg) it falls at
    # sqrt(m_eff g / J) with m_eff = m l / 2 + m_t l and J = m l^2 / 3 + m_t l^2 + J_t (a
    # closed form, not the engine's finite-difference Hessian of the potential); hanging it
    # does not fall (0)
    from flexarm.arm.spec import load_arm
    from flexarm.control.gains import GRAVITY_MARGIN, default_joint_pd_gains, gravity_frequency

    (tmp_path / "pendulum.toml").write_text(
        'gravity = [0.0, -9.81]\n[[link]]\nlength = 0.1\nEI = 50.0\nmass = 0.3\nmodes = 0\n'
        '[link.tip]\nmass = 2.0\ninertia = 0.001\n')
    model = build_model(load_arm(str(tmp_path / "pendulum.toml")))
    m, mt, l, Jt = 0.3, 2.0, 0.1, 0.001
    expected = np.sqrt((m * l / 2 + mt * l) * 9.81 / (m * l ** 2 / 3 + mt * l ** 2 + Jt)) / (2 * np.pi)
    assert gravity_frequency(model, [np.pi / 2]) == pytest.approx(expected, rel=1e-8)
    assert gravity_frequency(model, [-np.pi / 2]) == 0.0
    # upright, 2 x 1.56 Hz exceeds the 2 Hz a rigid arm gets: the default rises to it
    upright = default_joint_pd_gains(model, [np.pi / 2])
    assert GRAVITY_MARGIN * expected > 2.0
    assert upright.bandwidth_hz == pytest.approx(GRAVITY_MARGIN * expected, rel=1e-8)
    assert "gravity frequency" in upright.rule
    assert default_joint_pd_gains(model, [-np.pi / 2]).bandwidth_hz == 2.0
