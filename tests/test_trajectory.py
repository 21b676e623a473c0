"""Reference trajectories: boundary conditions, derivative consistency, the spin-up law, IK paths."""

import numpy as np
import pytest

from flexarm.errors import OptionError
from flexarm.sim.trajectory import JointTrajectory, cartesian_line, planar_two_link_ik


@pytest.mark.parametrize("profile", ["quintic", "step", "cycloidal"])
def test_rest_to_rest_profiles_start_and_end_at_rest(profile):
    traj = JointTrajectory(profile, np.array([0.1, -0.2]), np.array([1.0, 0.5]), 2.0)
    for t, expected in ((0.0, traj.theta0), (2.0, traj.theta1), (3.0, traj.theta1)):
        theta, rate, _ = traj(t)
        np.testing.assert_allclose(theta, expected, atol=1e-15)
        np.testing.assert_allclose(rate, 0.0, atol=1e-14)
    # symmetric profiles pass the midpoint at half time
    np.testing.assert_allclose(traj(1.0)[0], 0.5 * (traj.theta0 + traj.theta1), atol=1e-15)


@pytest.mark.parametrize("profile", ["quintic", "step", "cycloidal", "spinup"])
def test_rates_and_accelerations_are_the_derivatives_of_the_angle(profile):
    traj = JointTrajectory(profile, np.array([0.3]), np.array([2.0]), 1.5)
    h = 1e-5
    for t in np.linspace(0.05, 1.9, 17):
        if any(abs(t - b) < 2 * h for b in traj.breakpoints):
            continue
        (th_m, r_m, _), (th, r, a), (th_p, r_p, _) = traj(t - h), traj(t), traj(t + h)
        np.testing.assert_allclose((th_p - th_m) / (2 * h), r, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose((r_p - r_m) / (2 * h), a, rtol=1e-6, atol=1e-7)


def test_bascetta_step_acceleration_magnitude():
    # Bascetta et al. ST manoeuvre: acceleration +-A with A = 4 (theta_f - theta_0) / T^2
    traj = JointTrajectory("step", np.array([0.0]), np.array([np.pi / 2]), 2.0)
    assert traj(0.5)[2][0] == pytest.approx(4 * (np.pi / 2) / 4.0)
    assert traj(1.5)[2][0] == pytest.approx(-4 * (np.pi / 2) / 4.0)


def test_spinup_law_of_kane_ryan_banerjee():
    # REFERENCES.md: theta = (6/15)[t^2/2 + (15/2pi)^2 (cos(2 pi t/15) - 1)], t <= 15; 6 t - 45 after
    traj = JointTrajectory("spinup", np.array([0.0]), np.array([6.0]), 15.0)
    for t in (3.0, 7.5, 15.0):
        expected = 6 / 15 * (t ** 2 / 2 + (15 / (2 * np.pi)) ** 2 * (np.cos(2 * np.pi * t / 15) - 1))
        assert traj(t)[0][0] == pytest.approx(expected, rel=1e-13)
    assert traj(20.0)[0][0] == pytest.approx(6 * 20 - 45, rel=1e-13)
    assert traj(20.0)[1][0] == 6.0


def test_cartesian_line_tracks_the_straight_line_through_forward_kinematics():
    l1, l2 = 0.5, 0.4
    traj = cartesian_line((0.8, 0.1), (0.3, 0.5), (l1, l2), 2.0)
    for t in np.linspace(0.0, 2.0, 23):
        th, rate, _ = traj(t)
        x = l1 * np.cos(th[0]) + l2 * np.cos(th[0] + th[1])
        y = l1 * np.sin(th[0]) + l2 * np.sin(th[0] + th[1])
        # the point lies on the line between the end points (cubic interpolation between samples)
        cross = (x - 0.8) * (0.5 - 0.1) - (y - 0.1) * (0.3 - 0.8)
        assert abs(cross) < 1e-7
    np.testing.assert_allclose(traj(2.0)[1], 0.0, atol=1e-12)


def test_ik_out_of_reach_is_a_clear_error():
    with pytest.raises(OptionError, match="out of reach"):
        planar_two_link_ik(2.0, 0.0, 0.5, 0.5)


@pytest.mark.parametrize("kwargs, match", [
    (dict(profile="zigzag"), "expected one of"),
    (dict(duration=-1.0), "duration"),
    (dict(duration=float("nan")), "duration"),
])
def test_bad_trajectory_options(kwargs, match):
    args = dict(profile="quintic", theta0=np.zeros(2), theta1=np.ones(2), duration=1.0)
    args.update(kwargs)
    with pytest.raises(OptionError, match=match):
        JointTrajectory(**args)
