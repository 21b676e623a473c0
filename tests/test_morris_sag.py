"""Issue 18's sag criterion on Morris & Madani's arm (docs/control.md, "Morris's arm and the sag
criterion"): what the arm's statics allows, and where the default joint PD's peak comes from.

The criterion asked that the largest link deflection on Damaren's cycloid (0 -> 90, 90 deg in
5 s) and on a 45 deg quintic stay within 5 points of the arm's static sag (38.3 % of link 1's
length at rest at theta = 0). These tests pin the physics that decides it: the static
equilibrium along either reference sags further than that (45.0 %, where link 2 is level), so
no motion along them can meet the criterion read against the sag at the start; read against
the static sag along the reference, the default joint PD meets it, and the dynamic excess
vanishes as the move slows down. And the residual vibration: measured from the sagged rest at
the target (the distance of a tip from its rigid position is mostly the sag on this arm), the
default PD, whose damping now reaches the first flexible mode, leaves far less of it."""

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


@pytest.mark.parametrize("move, excess, end_error_deg",
                         [("cycloid", 0.048, 0.2), ("quintic", 0.008, 1.0)])
def test_default_joint_pd_peak_is_the_path_sag_plus_a_small_dynamic_part(morris, move, excess,
                                                                         end_error_deg):
    # the peak comes where the static sag peaks, 4.6-4.8 (cycloid) and 0.8 (quintic) points
    # above it: within 5 points of the path's static sag (measured at rtol 1e-7; the integration
    # error, ~1e-6, is far below the 0.5-point tolerance). And the PD holds the arm: the default
    # gains used to sit at half the locked mode only, and the arm fell to (-42, -9) deg after
    # the cycloid and swung over on the quintic (its gravity frequency is 0.52 and 0.72 Hz
    # there). At 10 s the joints are 0.009 deg (cycloid) and 0.72 deg (quintic) off: joint 2
    # still follows link 2's first mode (0.35 Hz, 0.05 m at the tip in the last second), which
    # the gains of 2 x the gravity frequency clamped (0.12 deg off, 0.14 m left)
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
    assert np.degrees(np.abs(run.theta[-1] - target)).max() < end_error_deg


def test_the_dynamic_excess_vanishes_as_the_move_slows(morris):
    # the same cycloid in 5, 10 and 15 s: the peak approaches the path's static sag (45.0 %)
    # from above (measured 49.6, 46.4, 45.7 %): the excess is the motion's, and no duration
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


def _residuals(morris, move, **gains):
    """(summary, the largest distance of a tip from its rest in the last second (m)) of the move
    under joint PD (default gains, or the given bandwidth_hz and zeta)."""
    from flexarm.sim.summary import run_summary

    profile, target = MOVES[move]
    plan = plan_run(morris, profile=profile, to=np.radians(target), duration=5.0, t_end=10.0,
                    controller="joint-pd", rtol=1e-7, atol=1e-10, dt_out=0.01, **gains)
    run = simulate(morris, plan.trajectory, plan.controller, **plan.settings)
    last = run.t > 9.0
    away = run.tip_xy[last] - run.tip_rigid_xy[last] - plan.rest
    return run_summary(morris, run, plan.rest), np.linalg.norm(away, axis=2).max()


@pytest.mark.parametrize("move, rest_m", [("cycloid", 0.4572), ("quintic", 0.8504)])
def test_default_joint_pd_damps_the_residual_vibration(morris, move, rest_m):
    # Morris's arm reaches 1.95 m, and at rest its end effector hangs 0.46 m (at 90, 90 deg) and
    # 0.85 m (at 45, 45 deg, link 2 upright on link 1's drooping tip) off its rigid position:
    # the old "residual" (0.61 and 1.03 m under the old gains) was mostly that sag. Measured
    # from the rest (RunPlan.rest, the static equilibrium at the target), the vibration left
    # after the move: the old default (2 x the gravity frequency, zeta 0.7) left 0.27 m on the
    # cycloid and 0.20 m on the quintic, 0.013 and 0.14 m in the last second; the new one
    # (1.5 x, zeta 0.7 and 1: its linearised loop decays at 1.28 and 0.30 1/s against 0.72 and
    # 0.10) 0.073 and 0.21 m, 0.0004 and 0.055 m in the last second. The quintic's first
    # swing after the move is what the move itself leaves in the links (with the joints driven
    # exactly along the reference they are 0.15 m off their rest at 5 s and swing to 0.20 m), so
    # there the gain is in the decay. Tolerances: factors 2-3 below the measured ratios (3.7, 33 and 2.6)
    from flexarm.control.gains import GRAVITY_MARGIN, gravity_frequency

    new, new_last = _residuals(morris, move)
    falling = gravity_frequency(morris, np.radians(MOVES[move][1]))
    old, old_last = _residuals(morris, move, bandwidth_hz=GRAVITY_MARGIN * falling, zeta=0.7)
    for summary in (new, old):
        # the distance from the rigid tip is the rest's sag plus the vibration about it
        assert rest_m < summary["residual_tip_deflection_m"]
        assert summary["residual_tip_deflection_m"] < rest_m + summary["residual_vibration_m"]
    assert new["residual_tip_deflection_m"] < old["residual_tip_deflection_m"]
    assert new_last < old_last / 2
    if move == "cycloid":
        assert new["residual_vibration_m"] < old["residual_vibration_m"] / 3
        assert new_last < old_last / 10
    else:
        assert new["residual_vibration_m"] == pytest.approx(old["residual_vibration_m"], rel=0.1)


@pytest.mark.parametrize("theta_deg, zeta, old_decay, new_decay",
                         [((90.0, 90.0), 0.7, 0.715, 1.280), ((45.0, 45.0), 1.0, 0.102, 0.297)])
def test_default_joint_pd_on_morris_is_the_fastest_decaying_pair(morris, theta_deg, zeta,
                                                                 old_decay, new_decay):
    # the gravity floor's candidates: the linearised loop (flexible links, about the sagged
    # rest) decays fastest at 1.5 x the gravity frequency (the lowest candidate, still above
    # the 1.35-1.4 x at which the arm was lost); the decay rates were read off a scan of
    # bandwidth 0.6-4 Hz and zeta 0.5-5 (docs/control.md), to 3 digits
    from flexarm.control.gains import (GRAVITY_MARGIN, default_joint_pd_gains,
                                       gravity_frequency, joint_pd_decay_rate, joint_pd_gains)

    theta = np.radians(theta_deg)
    falling = gravity_frequency(morris, theta)
    gains = default_joint_pd_gains(morris, theta)
    assert gains.bandwidth_hz == pytest.approx(1.5 * falling, rel=1e-12) and gains.zeta == zeta
    assert "decays fastest" in gains.rule
    assert joint_pd_decay_rate(morris, theta, *gains) == pytest.approx(new_decay, abs=2e-3)
    old = joint_pd_gains(morris, theta, GRAVITY_MARGIN * falling, 0.7)
    assert joint_pd_decay_rate(morris, theta, *old) == pytest.approx(old_decay, abs=2e-3)


def test_joint_pd_decay_rate_of_a_rigid_pendulum(tmp_path):
    # one rigid link with a tip body under gravity, hanging (stabilising stiffness m_eff g) or
    # upright (destabilising): the closed loop J s^2 + Kd s + Kp +- m_eff g = 0 in closed form
    from flexarm.arm.spec import load_arm
    from flexarm.control.gains import joint_pd_decay_rate

    (tmp_path / "pendulum.toml").write_text(
        'gravity = [0.0, -9.81]\n[[link]]\nlength = 0.1\nEI = 50.0\nmass = 0.3\nmodes = 0\n'
        '[link.tip]\nmass = 2.0\ninertia = 0.001\n')
    model = build_model(load_arm(str(tmp_path / "pendulum.toml")))
    m, mt, l, Jt = 0.3, 2.0, 0.1, 0.001
    J, weight = m * l ** 2 / 3 + mt * l ** 2 + Jt, (m * l / 2 + mt * l) * 9.81
    for theta, sign in ((-np.pi / 2, 1.0), (np.pi / 2, -1.0)):
        for Kp, Kd in ((40.0, 0.5), (40.0, 10.0)):     # under- and overdamped
            expected = -np.roots([J, Kd, Kp + sign * weight]).real.max()
            assert joint_pd_decay_rate(model, [theta], [[Kp]], [[Kd]]) == pytest.approx(
                expected, rel=1e-6)
